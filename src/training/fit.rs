//! The last two steps of training a model set: fit (or reuse) each planned network — the
//! classifier, the shared networks, one regressor per class — and write the model card.

use anyhow::{Context, Result};
use candle_core::{Device, Tensor};
use tacpalm_perception::card::{ModelCard, NetworkCard};
use tacpalm_perception::mirror::Mirror;
use tacpalm_perception::model_sets::{Class, continued_sample, encode_for_sign};
use tacpalm_perception::net::{Activation, NetConfig};
use tacpalm_perception::train::{Objective, TrainOptions, View};

use super::borrow::{
    RegressorPlan, SharedNetworkPlan, copy_weights, reuse_regressor, reuse_shared,
};
use super::frames::LazyInputs;
use super::network::{fit, mirror_names, weights_file};
use super::plan::{Plan, shared_name, wanted};
use super::{refuse_training, shared, within_margin};

/// A regressor's network: activation, input side (px), convolution widths and epoch limit.
type Kind = (Activation, usize, [usize; 5], Option<usize>);

impl Plan<'_> {
    /// Step 3: fits (or reuses) every network `--networks` asks for; their cards in the
    /// model set's order (classifier first).
    pub fn fit(&self) -> Result<Vec<NetworkCard>> {
        let frames = LazyInputs::new(&self.table, &self.scene_pre, self.sizes.clone());
        let mut networks = Vec::new();
        if wanted(self.args, "classifier") {
            networks.push(self.fit_classifier(&frames)?);
        }
        let shared_cards = self.fit_shared(&frames)?;
        for (ci, class) in self.set.classes().iter().enumerate() {
            if self.in_shared(ci) {
                networks.extend(
                    shared_cards
                        .iter()
                        .filter(|(c, _)| *c == ci)
                        .map(|(_, card)| card.clone()),
                );
                continue;
            }
            if !wanted(self.args, class.name) {
                continue;
            }
            if let Some(card) = self.fit_regressor(ci, class, &frames)? {
                networks.push(card);
            }
        }
        Ok(networks)
    }

    /// Step 4: writes the card of the set's networks beside their weights.
    pub fn write_card(&self, networks: Vec<NetworkCard>, command: String) -> Result<ModelCard> {
        let card = ModelCard {
            model_set: self.set,
            targets: self.targets_learned.clone(),
            networks,
            dataset: self.args.data.display().to_string(),
            dataset_fingerprint: self.fingerprint.clone(),
            dataset_samples: self.table.samples.len(),
            options: self.options,
            command,
        };
        super::write_card(&self.dir, &card)?;
        Ok(card)
    }

    /// A regressor's network shape and epoch limit: the edges' or the surfaces'.
    fn kind_of(&self, edge: bool) -> Kind {
        match edge {
            true => (
                Activation::Relu,
                self.edge_px,
                self.edge_channels,
                self.args.edge_epochs,
            ),
            false => (Activation::Elu, self.args.input, self.channels, None),
        }
    }

    /// The classifier: borrowed, or trained on every sample.
    fn fit_classifier(&self, frames: &LazyInputs) -> Result<NetworkCard> {
        if let Some((card, weights)) = &self.borrowed {
            copy_weights(weights, &self.dir.join(&card.file))?;
            return Ok(card.clone());
        }
        refuse_training(self.args, "classifier", "--classifier-from")?;
        let class_names: Vec<String> = self
            .set
            .classes()
            .iter()
            .map(|c| c.name.to_string())
            .collect();
        let views = self
            .mirrors
            .iter()
            .zip(&self.mirrored_classes)
            .map(|(&m, labels)| {
                let labels: Vec<u32> = labels.iter().map(|&c| c as u32).collect();
                let targets = Tensor::from_vec(labels, self.classes.len(), &Device::Cpu)?;
                Ok(View {
                    mirror: m,
                    targets,
                    weights: None,
                })
            })
            .collect::<Result<Vec<_>>>()?;
        let config = NetConfig {
            channels: self.classifier_channels,
            ..NetConfig::paper(self.classifier_px, Activation::Elu, class_names.len())
        };
        fit(
            &self.dir,
            "classifier",
            &config,
            Objective::Classification,
            frames.at(self.classifier_px)?,
            &views,
            &self.classifier_options,
            class_names,
            self.table.samples.len(),
        )
    }

    /// The shared networks asked for, reused or trained; each head's card with its class.
    fn fit_shared(&self, frames: &LazyInputs) -> Result<Vec<(usize, NetworkCard)>> {
        let mut shared_cards = Vec::new();
        let asked = |(edge, _): &&super::plan::SharedKind| wanted(self.args, shared_name(*edge));
        for (edge, heads) in self.shared_kinds.iter().filter(asked) {
            let (activation, px, channels, epochs) = self.kind_of(*edge);
            let width = heads.iter().map(|h| h.width()).sum();
            let config = NetConfig {
                channels,
                ..NetConfig::paper(px, activation, width)
            };
            let kind_frames = shared::Frames {
                samples: &self.table.samples,
                shapes: &self.shapes,
                mirrors: self.mirrors,
                mirrored_classes: &self.mirrored_classes,
            };
            let options = TrainOptions {
                epochs: epochs.unwrap_or(self.options.epochs),
                ..self.options
            };
            let name = shared_name(*edge);
            let plan = shared::plan_shared(heads, &kind_frames)?;
            let network = SharedNetworkPlan {
                classes: heads.iter().map(|h| h.class).collect(),
                file: &weights_file(name),
                config: &config,
                mirrors: &mirror_names(&plan.views, &options),
                max_epochs: options.epochs,
            };
            let head_cards = |card: &NetworkCard| plan.head_cards(heads, &kind_frames, card);
            let cards = match reuse_shared(&self.sources, &network, head_cards, &self.dir)? {
                Some(cards) => {
                    tracing::info!(network = name, from = ?cards[0].1.trained_in, "network reused");
                    cards
                }
                None => {
                    refuse_training(self.args, name, "--regressors-from")?;
                    let card = plan.fit(&self.dir, name, &config, &options, frames.at(px)?)?;
                    head_cards(&card)
                }
            };
            shared_cards.extend(cards);
        }
        Ok(shared_cards)
    }

    /// Class `ci`'s regressor on its samples and the targets asked for, reused or trained;
    /// `None` when the class has no targets to learn.
    fn fit_regressor(
        &self,
        ci: usize,
        class: &Class,
        frames: &LazyInputs,
    ) -> Result<Option<NetworkCard>> {
        let Some(targets) = &self.class_targets[ci] else {
            return Ok(None);
        };
        let classes = &self.classes;
        let members: Vec<usize> = (0..classes.len()).filter(|&i| classes[i] == ci).collect();
        // With a sign margin, also the other sign's frames near the class's range's ends,
        // their |yaw| continued past it.
        let margin = self.margin_of(class);
        let beyond = match class.yaw_sign {
            Some(sign) if margin > 0.0 => within_margin(
                class,
                sign,
                margin,
                &self.shapes,
                &self.table.samples,
                classes,
                ci,
            ),
            _ => Vec::new(),
        };
        let views = self.regressor_views(ci, class, targets, &members, &beyond)?;
        let width = views[0].targets.dim(1)?;
        let rows: Vec<u32> = members.iter().chain(&beyond).map(|&i| i as u32).collect();
        let samples = rows.len();
        let ids = Tensor::from_vec(rows, samples, &Device::Cpu)?;
        let (activation, px, channels, epochs) = self.kind_of(class.is_edge());
        let config = NetConfig {
            channels,
            ..NetConfig::paper(px, activation, width)
        };
        let outputs: Vec<String> = targets.iter().map(|t| format!("{t:?}")).collect();
        let class_options = TrainOptions {
            epochs: epochs.unwrap_or(self.options.epochs),
            ..self.options
        };
        let plan = RegressorPlan {
            class,
            file: &weights_file(class.name),
            config: &config,
            outputs: &outputs,
            samples,
            mirrors: &mirror_names(&views, &self.options),
            sign_margin_deg: (!beyond.is_empty()).then_some(margin),
            max_epochs: class_options.epochs,
        };
        if let Some(card) = reuse_regressor(&self.sources, &plan, &self.dir)? {
            tracing::info!(class = class.name, from = ?card.trained_in, "regressor reused");
            return Ok(Some(card));
        }
        refuse_training(self.args, class.name, "--regressors-from")?;
        let x = frames.at(px)?.index_select(&ids, 0)?;
        let trained = fit(
            &self.dir,
            class.name,
            &config,
            Objective::Regression,
            &x,
            &views,
            &class_options,
            outputs.clone(),
            samples,
        )?;
        Ok(Some(NetworkCard {
            sign_margin_deg: plan.sign_margin_deg,
            ..trained
        }))
    }

    /// A regressor's targets under each mirror that keeps most of its class's frames in the
    /// class (M3's signed classes: those that keep the yaw's sign): its `members`, then the
    /// other sign's frames `beyond` the range's ends with their |yaw| continued.
    fn regressor_views(
        &self,
        ci: usize,
        class: &Class,
        targets: &[tacpalm_perception::model_sets::Target],
        members: &[usize],
        beyond: &[usize],
    ) -> Result<Vec<View>> {
        let rows_of = |m: Mirror, i: usize, sign: Option<i8>| {
            let sample = match sign {
                Some(sign) => continued_sample(self.shapes[i], &self.mirrored(m, i), sign),
                None => self.mirrored(m, i),
            };
            encode_for_sign(targets, sign, &sample).with_context(|| {
                format!(
                    "{} lacks a target of class {}",
                    self.table.samples[i].image.display(),
                    class.name
                )
            })
        };
        let mut views = Vec::new();
        for (&m, seen_as) in self.mirrors.iter().zip(&self.mirrored_classes) {
            let kept = members.iter().filter(|&&i| seen_as[i] == ci).count();
            if kept * 10 < members.len() * 9 {
                continue;
            }
            let own = members.iter().map(|&i| rows_of(m, i, None));
            let other = beyond.iter().map(|&i| rows_of(m, i, class.yaw_sign));
            let rows: Vec<Vec<f32>> = own.chain(other).collect::<Result<_>>()?;
            let (n, width) = (rows.len(), rows[0].len());
            let y = Tensor::from_vec(rows.concat(), (n, width), &Device::Cpu)?;
            views.push(View {
                mirror: m,
                targets: y,
                weights: None,
            });
        }
        Ok(views)
    }
}
