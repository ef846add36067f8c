//! `train --shared-trunk`: the regressors of a kind's classes (the surfaces', the edges') as one
//! network, each class a head (its outputs side by side in the last layer), so that every
//! frame of the kind trains the convolutions and dense layer while a frame's loss counts only
//! its own class's outputs —
//! and, with a sign margin, those of the other yaw sign's class when its yaw lies within the
//! margin of that class's range. Every mirror of `--mirror-augment` is used: a mirror that
//! moves a frame into another class (M3's yaw signs) moves its loss to that class's head.

use std::path::Path;

use anyhow::{Context, Result};
use candle_core::{Device, Tensor};
use tacpalm_perception::card::NetworkCard;
use tacpalm_perception::dataset::{PoseAxis, Sample};
use tacpalm_perception::mirror::{Mirror, mirrored_sample};
use tacpalm_perception::model_sets::{
    Class, Shape, Target, continued_magnitude_deg, continued_sample, encode_for_sign,
};
use tacpalm_perception::net::NetConfig;
use tacpalm_perception::train::{Objective, TrainOptions, View};

/// One class's head on the shared network.
pub(super) struct Head<'a> {
    /// Index of the class in its model set.
    pub ci: usize,
    /// The class.
    pub class: &'a Class,
    /// The targets it learns, as encoded.
    pub targets: Vec<Target>,
    /// The other yaw sign's margin it also learns from, degrees (0: none).
    pub margin_deg: f64,
}

impl Head<'_> {
    /// Network outputs the head takes.
    pub fn width(&self) -> usize {
        width_of(&self.targets)
    }
}

/// The training frames of the whole dataset as the shared network sees them.
pub(super) struct Frames<'a> {
    /// Every training sample.
    pub samples: &'a [Sample],
    /// Each sample's shape.
    pub shapes: &'a [Shape],
    /// The mirrors the batches are seen through, the frames as they are first.
    pub mirrors: &'a [Mirror],
    /// Each sample's class under each of `mirrors`.
    pub mirrored_classes: &'a [Vec<usize>],
}

/// What a shared network learns from: its frames (indices into [`Frames::samples`]), their
/// targets under each mirror, and how many of its own frames each head has.
pub(super) struct SharedPlan {
    /// The samples of its heads' classes.
    pub members: Vec<usize>,
    /// Targets and loss masks of `members` under each mirror.
    pub views: Vec<View>,
    /// Frames each head learns from (seen as they are).
    counts: Vec<usize>,
    /// Every head's outputs, `class:target`.
    pub outputs: Vec<String>,
}

/// The frames and targets of one network for `heads`, from the frames of their classes.
pub(super) fn plan_shared(heads: &[Head], frames: &Frames) -> Result<SharedPlan> {
    let members: Vec<usize> = (0..frames.samples.len())
        .filter(|&i| heads.iter().any(|h| h.ci == frames.mirrored_classes[0][i]))
        .collect();
    let width: usize = heads.iter().map(|h| h.width()).sum();
    let mut views = Vec::with_capacity(frames.mirrors.len());
    let mut counts = vec![0; heads.len()];
    for (k, (&m, seen_as)) in frames
        .mirrors
        .iter()
        .zip(frames.mirrored_classes)
        .enumerate()
    {
        let (mut rows, mut marks) = (Vec::new(), Vec::new());
        for &i in &members {
            let edge = frames.shapes[i] == Shape::Edge;
            let sample = mirrored_sample(m, &frames.samples[i], edge);
            for (h, head) in heads.iter().enumerate() {
                let n = head.width();
                match head_row(head, frames.shapes[i], seen_as[i], &sample) {
                    Some(row) => {
                        let row = row.with_context(|| {
                            format!(
                                "{} lacks a target of class {}",
                                frames.samples[i].image.display(),
                                head.class.name
                            )
                        })?;
                        rows.extend(row);
                        marks.extend(std::iter::repeat_n(1f32, n));
                        counts[h] += usize::from(k == 0);
                    }
                    None => {
                        rows.extend(std::iter::repeat_n(0f32, n));
                        marks.extend(std::iter::repeat_n(0f32, n));
                    }
                }
            }
        }
        let shape = (members.len(), width);
        views.push(View {
            mirror: m,
            targets: Tensor::from_vec(rows, shape, &Device::Cpu)?,
            weights: Some(Tensor::from_vec(marks, shape, &Device::Cpu)?),
        });
    }
    let outputs: Vec<String> = heads
        .iter()
        .flat_map(|h| {
            h.targets
                .iter()
                .map(move |t| format!("{}:{t:?}", h.class.name))
        })
        .collect();
    Ok(SharedPlan {
        members,
        views,
        counts,
        outputs,
    })
}

impl SharedPlan {
    /// Trains the network `name` of shape `config` (its outputs every head's together) on
    /// `inputs` (every sample's frame at its input size) and returns its card.
    pub fn fit(
        &self,
        dir: &Path,
        name: &str,
        config: &NetConfig,
        options: &TrainOptions,
        inputs: &Tensor,
    ) -> Result<NetworkCard> {
        let ids: Vec<u32> = self.members.iter().map(|&i| i as u32).collect();
        let ids = Tensor::from_vec(ids, self.members.len(), &Device::Cpu)?;
        let x = inputs.index_select(&ids, 0)?;
        super::network::fit(
            dir,
            name,
            config,
            Objective::Regression,
            &x,
            &self.views,
            options,
            self.outputs.clone(),
            self.members.len(),
        )
    }

    /// Each head's card (class index, card) on the trained shared `network`, every card naming
    /// its one weights file.
    pub fn head_cards(
        &self,
        heads: &[Head],
        frames: &Frames,
        network: &NetworkCard,
    ) -> Vec<(usize, NetworkCard)> {
        let mut offset = 0;
        let mut cards = Vec::with_capacity(heads.len());
        for (head, &samples) in heads.iter().zip(&self.counts) {
            let own = frames.mirrored_classes[0]
                .iter()
                .filter(|&&c| c == head.ci)
                .count();
            cards.push((
                head.ci,
                NetworkCard {
                    name: head.class.name.to_string(),
                    outputs: head.targets.iter().map(|t| format!("{t:?}")).collect(),
                    samples,
                    sign_margin_deg: (samples > own).then_some(head.margin_deg),
                    head_offset: Some(offset),
                    ..network.clone()
                },
            ));
            offset += head.width();
        }
        cards
    }
}

/// The targets `head` learns from a frame of `shape` seen as class `seen_as` (the sample
/// `sample`, already mirrored): its own class's encoding, the continued |yaw| of a frame of
/// the other sign within the head's margin, or `None` (the head learns nothing from it).
fn head_row(
    head: &Head,
    shape: Shape,
    seen_as: usize,
    sample: &Sample,
) -> Option<Option<Vec<f32>>> {
    if seen_as == head.ci {
        return Some(encode_for_sign(&head.targets, None, sample));
    }
    let sign = head.class.yaw_sign?;
    let yaw = sample.get(PoseAxis::Rz)?;
    let near = head.margin_deg > 0.0
        && head.class.shapes.contains(&shape)
        && within_sign_margin(head.class, sign, head.margin_deg, yaw);
    near.then(|| {
        encode_for_sign(
            &head.targets,
            Some(sign),
            &continued_sample(shape, sample, sign),
        )
    })
}

/// Whether `yaw_deg` (of a frame of `class`'s shapes) lies within `margin_deg` of the range
/// of `class`, of yaw sign `sign`: its |yaw| continued past the range
/// ([`continued_magnitude_deg`]) is above 0 and below the half period by less than that.
pub(super) fn within_sign_margin(class: &Class, sign: i8, margin_deg: f64, yaw_deg: f64) -> bool {
    let period = class.yaw_period_deg();
    let m = continued_magnitude_deg(yaw_deg, period, sign);
    m > -margin_deg && m < period / 2.0 + margin_deg
}

/// Network outputs `targets` take.
fn width_of(targets: &[Target]) -> usize {
    targets.iter().map(|t| t.width()).sum()
}
