//! `tacpalm train --model-set m1|m2|m3`: trains a model set (§IV.C) on a Bristol-layout
//! dataset — a shape classifier plus one regressor per class — and writes each network as
//! safetensors with a model card (`model_card.ron`: architecture, dataset fingerprint, split,
//! options, validation losses).
//!
//! Only the dataset's training table is used (`train/`, or the single table); it is split 80/20
//! into training and validation samples. A held-out `test/` table is left for evaluation.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use candle_core::{Device, Tensor};
use tacpalm_perception::card::{ModelCard, NetworkCard};
use tacpalm_perception::dataset::{Dataset, PoseAxis, Sample};
use tacpalm_perception::mirror::{Mirror, mirrored_sample};
use tacpalm_perception::model_sets::{
    Class, MagnitudeEncoding, Shape, Target, YawEncoding, continued_sample, encode_for_sign,
};
use tacpalm_perception::net::{Activation, NetConfig};
use tacpalm_perception::train::{Objective, TrainOptions, View};

use crate::output::write_atomic;

mod args;
mod borrow;
mod frames;
mod network;
mod shared;
pub use args::{ModelSetName, TrainArgs};
use borrow::{
    RegressorPlan, SharedNetworkPlan, borrowed_classifier, copy_weights, regressor_source,
    reuse_regressor, reuse_shared,
};
use frames::LazyInputs;
pub use frames::{load_frames, load_inputs};
use network::{fit, mirror_names, weights_file};

/// A trained card and where its set was written, as the console shows it.
#[derive(Debug, Clone, Copy)]
pub struct TrainSummary<'a> {
    /// The card.
    pub card: &'a ModelCard,
    /// The model set's folder.
    pub out: &'a Path,
}

impl<'a> TrainSummary<'a> {
    /// `card`, written into `out`.
    pub fn new(card: &'a ModelCard, out: &'a Path) -> Self {
        Self { card, out }
    }
}

impl std::fmt::Display for TrainSummary<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        for n in &self.card.networks {
            writeln!(
                f,
                "  {:<12} {:>6} samples  best epoch {:>3}/{:<3}  validation loss {:.4}",
                n.name, n.samples, n.best_epoch, n.epochs_run, n.best_val_loss
            )?;
        }
        write!(f, "wrote {}", self.out.display())
    }
}

/// Trains the model set and writes its weights and card; returns the card.
pub fn train_model_set(args: &TrainArgs, command: String) -> Result<ModelCard> {
    let axes: Vec<PoseAxis> = args
        .targets
        .iter()
        .map(|t| PoseAxis::parse(t))
        .collect::<Result<_, _>>()?;
    if args.mirror_augment
        && let Some(axis) = axes
            .iter()
            .find(|a| matches!(a, PoseAxis::Rx | PoseAxis::Ry))
    {
        bail!(
            "--mirror-augment maps x, y, z and Rz only, not {}; drop it or the target",
            axis.column()
        );
    }
    if args.yaw_encoding != YawEncoding::SinCos && args.model_set == ModelSetName::M3 {
        bail!(
            "--yaw-encoding applies to M1 and M2: M3's regressors learn |yaw|, its sign from \
             the class; drop it (or see --magnitude-encoding)"
        );
    }
    if args.magnitude_encoding != MagnitudeEncoding::Number && args.model_set != ModelSetName::M3 {
        bail!(
            "--magnitude-encoding applies to M3, whose classes learn |yaw|: M1's and M2's learn \
             a signed yaw (see --yaw-encoding); drop it"
        );
    }
    // Whether `--networks` asks for network `name` (none named: every one).
    let wanted = |name: &str| args.networks.is_empty() || args.networks.iter().any(|n| n == name);
    if args.classifier_from.is_some() && !wanted("classifier") {
        bail!(
            "--classifier-from takes the classifier, which --networks leaves out; add \
             `classifier` to --networks or drop --classifier-from"
        );
    }
    if !args.regressors_from.is_empty() && !wanted_regressors(args) {
        bail!(
            "--regressors-from takes regressors, which --networks leaves out (it names only \
             the classifier); drop --regressors-from or name a regressor in --networks"
        );
    }
    let edge_sign_margin = args.edge_sign_margin.unwrap_or(args.sign_margin);
    for (flag, margin) in [
        ("--sign-margin", args.sign_margin),
        ("--edge-sign-margin", edge_sign_margin),
    ] {
        if !(0.0..=45.0).contains(&margin) {
            bail!("{flag} must be between 0 and 45 degrees, got {margin}");
        }
    }
    let mut table = match Dataset::open(&args.data)? {
        Dataset::Single(t) => t,
        Dataset::Split { train, .. } => train,
    };
    if let Some(limit) = args.per_object {
        let mut seen: std::collections::HashMap<String, usize> = Default::default();
        table.samples.retain(|s| {
            let n = seen.entry(s.label.clone()).or_default();
            *n += 1;
            *n <= limit
        });
    }
    if table.samples.is_empty() {
        bail!("{} has no samples", table.source.display());
    }
    let set = args.model_set.set();
    let fingerprint = fingerprint(&table.source)?;
    let classifier_px = args.classifier_input.unwrap_or(args.input);
    let edge_px = args.edge_input.unwrap_or(args.input);
    let borrowed = match &args.classifier_from {
        Some(from) => Some(borrowed_classifier(
            from,
            set,
            &table,
            &fingerprint,
            classifier_px,
        )?),
        None => None,
    };
    let scene_pre = crate::scene::Scene::load(&args.scene)?.sensor.preprocessing;
    let mut sizes = match wanted_regressors(args) {
        true => vec![args.input, edge_px],
        false => Vec::new(),
    };
    if borrowed.is_none() && wanted("classifier") {
        sizes.push(classifier_px);
    }
    sizes.sort_unstable();
    sizes.dedup();
    let frames = LazyInputs::new(&table, &scene_pre, sizes);
    let shapes: Vec<Shape> = table
        .samples
        .iter()
        .map(|s| {
            Shape::from_label(&s.label).with_context(|| {
                format!("{}: label '{}' names no known shape (hemisphere, ellipsoid, lateral-cylinder, curved-edge, cuboid)", table.source.display(), s.label)
            })
        })
        .collect::<Result<_>>()?;
    let classes: Vec<usize> = table
        .samples
        .iter()
        .zip(&shapes)
        .map(|(s, &shape)| set.class_of(shape, s.get(PoseAxis::Rz).unwrap_or(0.0)))
        .collect();
    let options = TrainOptions {
        epochs: args.epochs,
        patience: args.patience,
        batch: args.batch,
        learning_rate: args.learning_rate,
        val_fraction: 0.2,
        seed: args.seed,
        lr_decay: args.lr_decay,
        lr_patience: args.lr_patience,
        lr_schedule: args.lr_schedule,
        mirror_augment: args.mirror_augment,
    };
    // The mirrors a network sees its batches through (the frames as they are first).
    let mirrors: &[Mirror] = if args.mirror_augment {
        &Mirror::ALL
    } else {
        &[Mirror::None]
    };
    let mirrored = |m: Mirror, i: usize| {
        let sample = &table.samples[i];
        mirrored_sample(m, sample, shapes[i] == Shape::Edge)
    };
    // Each sample's class with its frame seen through each of `mirrors` (a mirror may move a
    // frame into another class: M3's yaw signs).
    let mirrored_classes: Vec<Vec<usize>> = mirrors
        .iter()
        .map(|&m| {
            (0..classes.len())
                .map(|i| {
                    let yaw = mirrored(m, i).get(PoseAxis::Rz).unwrap_or(0.0);
                    set.class_of(shapes[i], yaw)
                })
                .collect()
        })
        .collect();
    let classifier_options = TrainOptions {
        epochs: args.classifier_epochs.unwrap_or(args.epochs),
        ..options
    };
    let channels = five_channels(&args.channels, "--channels")?;
    let edge_channels = match &args.edge_channels {
        Some(c) => five_channels(c, "--edge-channels")?,
        None => channels,
    };
    let classifier_channels = match &args.classifier_channels {
        Some(c) => five_channels(c, "--classifier-channels")?,
        None => channels,
    };
    let dir = args
        .out
        .join(format!("{:?}", args.model_set).to_lowercase());
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    let targets_learned: Vec<String> = axes.iter().map(|a| a.column().to_string()).collect();
    let sources: Vec<(PathBuf, ModelCard)> = args
        .regressors_from
        .iter()
        .map(|from| {
            let samples = table.samples.len();
            let source = regressor_source(from, &options, &targets_learned, &fingerprint, samples)?;
            Ok((from.clone(), source))
        })
        .collect::<Result<_>>()?;
    // The card of the set's networks, written beside their weights.
    let write_card = |networks: Vec<NetworkCard>| -> Result<ModelCard> {
        let card = ModelCard {
            model_set: args.model_set.set(),
            targets: targets_learned.clone(),
            networks,
            dataset: args.data.display().to_string(),
            dataset_fingerprint: fingerprint.clone(),
            dataset_samples: table.samples.len(),
            options,
            command: command.clone(),
        };
        let text = ron::ser::to_string_pretty(&card, ron::ser::PrettyConfig::default())?;
        write_atomic(&dir.join("model_card.ron"), text.as_bytes())?;
        Ok(card)
    };
    let mut networks = Vec::new();

    // The targets asked for of each class, encoded; `None`: too few samples or no target.
    let class_targets: Vec<Option<Vec<Target>>> = set
        .classes()
        .iter()
        .enumerate()
        .map(|(ci, class)| {
            let members = classes.iter().filter(|&&c| c == ci).count();
            let targets: Vec<Target> = class
                .targets
                .iter()
                .filter(|t| axes.contains(&t.axis()))
                .map(|t| {
                    t.encoded(args.yaw_encoding)
                        .with_magnitude(args.magnitude_encoding)
                })
                .collect();
            if members < 4 || targets.is_empty() {
                tracing::warn!(
                    class = class.name,
                    samples = members,
                    "not enough samples or no targets; no regressor trained"
                );
                return None;
            }
            Some(targets)
        })
        .collect();
    let margin_of = |class: &Class| match class.is_edge() {
        true => edge_sign_margin,
        false => args.sign_margin,
    };
    // A regressor's network shape and epoch limit: the edges' or the surfaces'.
    let kind_of = |edge: bool| match edge {
        true => (Activation::Relu, edge_px, edge_channels, args.edge_epochs),
        false => (Activation::Elu, args.input, channels, None),
    };
    // With `--shared-trunk`, the surface classes' heads on one network and the edge classes'
    // on another, trained first (a kind with one class keeps its own network).
    let shared_kinds: Vec<(bool, Vec<shared::Head>)> = [false, true]
        .into_iter()
        .filter(|_| args.shared_trunk)
        .map(|edge| {
            let heads: Vec<shared::Head> = set
                .classes()
                .iter()
                .enumerate()
                .filter(|(_, class)| class.is_edge() == edge)
                .filter_map(|(ci, class)| {
                    Some(shared::Head {
                        ci,
                        class,
                        targets: class_targets[ci].clone()?,
                        margin_deg: margin_of(class),
                    })
                })
                .collect();
            (edge, heads)
        })
        .filter(|(_, heads)| heads.len() >= 2)
        .collect();
    let in_shared = |ci: usize| {
        let mut heads = shared_kinds.iter().flat_map(|(_, heads)| heads);
        heads.any(|h| h.ci == ci)
    };
    let shared_name = |edge: bool| if edge { "edges" } else { "surfaces" };
    let trains: Vec<&str> = std::iter::once("classifier")
        .chain(shared_kinds.iter().map(|(edge, _)| shared_name(*edge)))
        .chain(
            (0..set.classes().len())
                .filter(|&ci| class_targets[ci].is_some() && !in_shared(ci))
                .map(|ci| set.classes()[ci].name),
        )
        .collect();
    if let Some(unknown) = args.networks.iter().find(|n| !trains.contains(&n.as_str())) {
        bail!(
            "--networks names '{unknown}', which is none of the networks {:?} trains here: {}",
            args.model_set,
            trains.join(", ")
        );
    }
    if wanted("classifier") {
        let classifier = match borrowed {
            Some((card, weights)) => {
                copy_weights(&weights, &dir.join(&card.file))?;
                card
            }
            // The classifier sees every sample.
            None => {
                refuse_training(args, "classifier", "--classifier-from")?;
                let class_names: Vec<String> =
                    set.classes().iter().map(|c| c.name.to_string()).collect();
                let views = mirrors
                    .iter()
                    .zip(&mirrored_classes)
                    .map(|(&m, labels)| {
                        let labels: Vec<u32> = labels.iter().map(|&c| c as u32).collect();
                        let targets = Tensor::from_vec(labels, classes.len(), &Device::Cpu)?;
                        Ok(View {
                            mirror: m,
                            targets,
                            weights: None,
                        })
                    })
                    .collect::<Result<Vec<_>>>()?;
                let config = NetConfig {
                    channels: classifier_channels,
                    ..NetConfig::paper(classifier_px, Activation::Elu, class_names.len())
                };
                fit(
                    &dir,
                    "classifier",
                    &config,
                    Objective::Classification,
                    frames.at(classifier_px)?,
                    &views,
                    &classifier_options,
                    class_names,
                    table.samples.len(),
                )?
            }
        };
        networks.push(classifier);
    }

    let mut shared_cards = Vec::new();
    for (edge, heads) in shared_kinds.iter().filter(|(e, _)| wanted(shared_name(*e))) {
        let (activation, px, channels, epochs) = kind_of(*edge);
        let width = heads.iter().map(|h| h.width()).sum();
        let config = NetConfig {
            channels,
            ..NetConfig::paper(px, activation, width)
        };
        let kind_frames = shared::Frames {
            samples: &table.samples,
            shapes: &shapes,
            mirrors,
            mirrored_classes: &mirrored_classes,
        };
        let options = TrainOptions {
            epochs: epochs.unwrap_or(options.epochs),
            ..options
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
        let cards = match reuse_shared(&sources, &network, head_cards, &dir)? {
            Some(cards) => {
                tracing::info!(network = name, from = ?cards[0].1.trained_in, "network reused");
                cards
            }
            None => {
                refuse_training(args, name, "--regressors-from")?;
                let card = plan.fit(&dir, name, &config, &options, frames.at(px)?)?;
                head_cards(&card)
            }
        };
        shared_cards.extend(cards);
    }

    // One regressor per class, on that class's samples and the targets asked for.
    for (ci, class) in set.classes().iter().enumerate() {
        if in_shared(ci) {
            networks.extend(
                shared_cards
                    .iter()
                    .filter(|(c, _)| *c == ci)
                    .map(|(_, card)| card.clone()),
            );
            continue;
        }
        if !wanted(class.name) {
            continue;
        }
        let Some(targets) = &class_targets[ci] else {
            continue;
        };
        let members: Vec<usize> = (0..classes.len()).filter(|&i| classes[i] == ci).collect();
        // With a sign margin, also the other sign's frames near the class's range's ends,
        // their |yaw| continued past it.
        let margin = margin_of(class);
        let beyond = match class.yaw_sign {
            Some(sign) if margin > 0.0 => {
                within_margin(class, sign, margin, &shapes, &table.samples, &classes, ci)
            }
            _ => Vec::new(),
        };
        let rows_of = |m: Mirror, i: usize, sign: Option<i8>| {
            let sample = match sign {
                Some(sign) => continued_sample(shapes[i], &mirrored(m, i), sign),
                None => mirrored(m, i),
            };
            encode_for_sign(targets, sign, &sample).with_context(|| {
                format!(
                    "{} lacks a target of class {}",
                    table.samples[i].image.display(),
                    class.name
                )
            })
        };
        // A regressor sees its frames through the mirrors that keep most of its class's in
        // the class (M3's signed classes: those that keep the yaw's sign).
        let mut views = Vec::new();
        for (&m, seen_as) in mirrors.iter().zip(&mirrored_classes) {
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
        let width = views[0].targets.dim(1)?;
        let rows: Vec<u32> = members.iter().chain(&beyond).map(|&i| i as u32).collect();
        let samples = rows.len();
        let ids = Tensor::from_vec(rows, samples, &Device::Cpu)?;
        let (activation, px, channels, epochs) = kind_of(class.is_edge());
        let config = NetConfig {
            channels,
            ..NetConfig::paper(px, activation, width)
        };
        let outputs: Vec<String> = targets.iter().map(|t| format!("{t:?}")).collect();
        let class_options = TrainOptions {
            epochs: epochs.unwrap_or(options.epochs),
            ..options
        };
        let plan = RegressorPlan {
            class,
            file: &weights_file(class.name),
            config: &config,
            outputs: &outputs,
            samples,
            mirrors: &mirror_names(&views, &options),
            sign_margin_deg: (!beyond.is_empty()).then_some(margin),
            max_epochs: class_options.epochs,
        };
        networks.push(match reuse_regressor(&sources, &plan, &dir)? {
            Some(card) => {
                tracing::info!(class = class.name, from = ?card.trained_in, "regressor reused");
                card
            }
            None => {
                refuse_training(args, class.name, "--regressors-from")?;
                let x = frames.at(px)?.index_select(&ids, 0)?;
                let trained = fit(
                    &dir,
                    class.name,
                    &config,
                    Objective::Regression,
                    &x,
                    &views,
                    &class_options,
                    outputs.clone(),
                    samples,
                )?;
                NetworkCard {
                    sign_margin_deg: plan.sign_margin_deg,
                    ..trained
                }
            }
        });
    }

    write_card(networks)
}

/// Whether `--networks` asks for some regressor (none named: every network).
fn wanted_regressors(args: &TrainArgs) -> bool {
    args.networks.is_empty() || args.networks.iter().any(|n| n != "classifier")
}

/// With `--assemble`, the error that network `name` would have to be trained (no folder of
/// `flag` has it as this training gives it).
fn refuse_training(args: &TrainArgs, name: &str, flag: &str) -> Result<()> {
    if args.assemble {
        bail!(
            "--assemble: no {flag} folder has the network '{name}' as this training would give \
             it (other data, options or network); train it with --networks {name} and the \
             same options, or drop --assemble"
        );
    }
    Ok(())
}

/// The samples of `class`'s shapes but the other yaw sign (not class `ci`, of sign `sign`)
/// whose yaw lies within `margin_deg` of the class's range ([`shared::within_sign_margin`]).
fn within_margin(
    class: &Class,
    sign: i8,
    margin_deg: f64,
    shapes: &[Shape],
    samples: &[Sample],
    classes: &[usize],
    ci: usize,
) -> Vec<usize> {
    (0..samples.len())
        .filter(|&i| classes[i] != ci && class.shapes.contains(&shapes[i]))
        .filter(|&i| {
            let yaw = samples[i].get(PoseAxis::Rz).unwrap_or(0.0);
            shared::within_sign_margin(class, sign, margin_deg, yaw)
        })
        .collect()
}

/// The five convolution widths given to `flag`.
fn five_channels(channels: &[usize], flag: &str) -> Result<[usize; 5]> {
    channels
        .try_into()
        .with_context(|| format!("{flag} needs five numbers, got {}", channels.len()))
}

/// FNV-1a 64 of a file's bytes, hex.
fn fingerprint(path: &Path) -> Result<String> {
    let bytes = std::fs::read(path).with_context(|| format!("reading {}", path.display()))?;
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in bytes {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    Ok(format!("{h:016x}"))
}
