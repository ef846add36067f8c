//! A trained model set ready for inference: the classifier picks the class, that class's
//! regressor estimates the pose (palm frame: mm, degrees). A classifier taken from a finer
//! set (its card's `merged_into`) picks the class whose outputs' probabilities sum highest.

use std::path::Path;

use candle_core::{Device, Tensor};
use image::GrayImage;
use tacpalm_sensor::preprocess::{Preprocessing, Preprocessor, Resize};

use crate::card::{CardError, ModelCard, NetworkCard};
use crate::model_sets::{
    Class, Estimate, Shape, Target, decode_targets, is_flat_top, merged_class,
};
use crate::net::TactileNet;
use crate::train::predicted_classes;

/// What the model set says about one frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PoseGuess {
    /// Index of the predicted class.
    pub class: usize,
    /// Its name (`sphere`, `edge+`, …).
    pub class_name: &'static str,
    /// The pose, where the class estimates it.
    pub estimate: Estimate,
    /// An edge class whose edge lies outside the perceptual field: a flat top.
    pub flat_top: bool,
}

/// A loaded model set.
pub struct PoseModel {
    card: ModelCard,
    classifier: TactileNet,
    regressors: Vec<Option<(TactileNet, Vec<Target>)>>,
    to_input: Preprocessor,
    resized: GrayImage,
}

impl PoseModel {
    /// Loads the model set in `dir` (its `model_card.ron` and weights), checking that every
    /// weights file is there and fits its network.
    pub fn load(dir: &Path) -> Result<Self, CardError> {
        let card = ModelCard::load(dir)?;
        let path = dir.join(crate::card::CARD_FILE).display().to_string();
        let invalid = |reason: String| CardError::Invalid {
            path: path.clone(),
            reason,
        };
        let load = |n: &NetworkCard| {
            TactileNet::load(&n.config, &dir.join(&n.file)).map_err(|e| CardError::Weights {
                path: path.clone(),
                file: n.file.clone(),
                reason: e.to_string(),
            })
        };
        let Some(first) = card.networks.first().filter(|n| n.name == "classifier") else {
            return Err(invalid("the first network must be the classifier".into()));
        };
        let classes = card.model_set.classes();
        if first.merged_into.is_empty() && first.config.outputs != classes.len() {
            return Err(invalid(format!(
                "the classifier has {} outputs; {:?} has {} classes",
                first.config.outputs,
                card.model_set,
                classes.len()
            )));
        }
        if !first.merged_into.is_empty()
            && (first.merged_into.len() != first.config.outputs
                || first.merged_into.iter().any(|&c| c >= classes.len()))
        {
            return Err(invalid(format!(
                "the classifier's merged_into ({:?}) must name one of {:?}'s {} classes for \
                 each of its {} outputs",
                first.merged_into,
                card.model_set,
                classes.len(),
                first.config.outputs
            )));
        }
        let classifier = load(first)?;
        let mut regressors: Vec<Option<(TactileNet, Vec<Target>)>> =
            classes.iter().map(|_| None).collect();
        for n in &card.networks[1..] {
            let Some(ci) = classes.iter().position(|c| c.name == n.name) else {
                return Err(invalid(format!(
                    "{} is not a class of {:?}",
                    n.name, card.model_set
                )));
            };
            let targets: Vec<Target> = classes[ci]
                .targets
                .iter()
                .copied()
                .filter(|t| n.outputs.contains(&format!("{t:?}")))
                .collect();
            regressors[ci] = Some((load(n)?, targets));
        }
        let side = first.config.input_px as u32;
        let to_input = Preprocessor::new(Preprocessing {
            resize: Some(Resize {
                width: side,
                height: side,
            }),
            ..Preprocessing::default()
        })
        .map_err(|e| invalid(e.to_string()))?;
        Ok(Self {
            card,
            classifier,
            regressors,
            to_input,
            resized: GrayImage::new(1, 1),
        })
    }

    /// The card it was loaded from.
    pub fn card(&self) -> &ModelCard {
        &self.card
    }

    /// Side of the network input, pixels.
    pub fn input_px(&self) -> usize {
        self.card.networks[0].config.input_px
    }

    /// Guesses for a batch `[n, 1, px, px]` of frames (f32 in [0, 1]).
    pub fn estimate_batch(&self, frames: &Tensor) -> candle_core::Result<Vec<PoseGuess>> {
        let n = frames.dim(0)?;
        let mut classes = Vec::with_capacity(n);
        let set = self.card.model_set.classes();
        let merged_into = &self.card.networks[0].merged_into;
        for start in (0..n).step_by(256) {
            let len = 256.min(n - start);
            let out = self
                .classifier
                .forward_t(&frames.narrow(0, start, len)?, false)?;
            if merged_into.is_empty() {
                classes.extend(predicted_classes(&out)?);
            } else {
                classes.extend(
                    out.to_vec2::<f32>()?
                        .iter()
                        .map(|row| merged_class(row, merged_into, set.len()) as u32),
                );
            }
        }
        let mut guesses: Vec<PoseGuess> = classes
            .iter()
            .map(|&c| PoseGuess {
                class: c as usize,
                class_name: set[c as usize].name,
                estimate: Estimate::default(),
                flat_top: false,
            })
            .collect();
        for (ci, regressor) in self.regressors.iter().enumerate() {
            let Some((net, targets)) = regressor else {
                continue;
            };
            let members: Vec<usize> = (0..n).filter(|&i| classes[i] as usize == ci).collect();
            if members.is_empty() {
                continue;
            }
            let ids = Tensor::from_vec(
                members.iter().map(|&i| i as u32).collect::<Vec<_>>(),
                members.len(),
                frames.device(),
            )?;
            let picked = frames.index_select(&ids, 0)?;
            let mut outputs = Vec::new();
            for start in (0..members.len()).step_by(256) {
                let len = 256.min(members.len() - start);
                outputs.extend(
                    net.forward_t(&picked.narrow(0, start, len)?, false)?
                        .to_vec2::<f32>()?,
                );
            }
            for (&i, out) in members.iter().zip(&outputs) {
                guesses[i].estimate = decode_targets(targets, set[ci].yaw_sign, out);
                guesses[i].flat_top =
                    is_edge(&set[ci]) && guesses[i].estimate.x_mm.is_some_and(is_flat_top);
            }
        }
        Ok(guesses)
    }

    /// The guess for one processed frame (any size; resized to the network's input).
    pub fn estimate(&mut self, frame: &GrayImage) -> candle_core::Result<PoseGuess> {
        let px = self.input_px();
        let input = if frame.dimensions() == (px as u32, px as u32) {
            frame
        } else {
            self.to_input
                .process(frame, &mut self.resized)
                .map_err(|e| candle_core::Error::Msg(e.to_string()))?;
            &self.resized
        };
        let data: Vec<f32> = input
            .as_raw()
            .iter()
            .map(|&v| f32::from(v) / 255.0)
            .collect();
        let x = Tensor::from_vec(data, (1, 1, px, px), &Device::Cpu)?;
        self.estimate_batch(&x)?
            .pop()
            .ok_or_else(|| candle_core::Error::Msg("no guess for the frame".into()))
    }
}

fn is_edge(class: &Class) -> bool {
    class.shapes.contains(&Shape::Edge)
}
