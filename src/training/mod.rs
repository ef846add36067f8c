//! Training a model set (`tacpalm train --model-set m1|m2|m3`, §IV.C) on a Bristol-layout
//! dataset — a shape classifier plus one regressor per class, or for a dataset of one shape a
//! single network (`--model-set single`, [`single`]) — and writes each network as safetensors
//! with a model card (`model_card.ron`: architecture, dataset fingerprint, split, options,
//! validation losses).
//!
//! Only the dataset's training table is used (`train/`, or the single table); it is split 80/20
//! into training and validation samples. A held-out `test/` table is left for evaluation.

use std::path::Path;

use anyhow::{Context, Result, bail};
use tacpalm_perception::card::ModelCard;
use tacpalm_perception::dataset::{PoseAxis, Sample};
use tacpalm_perception::model_sets::{Class, ModelSet, Shape};

mod args;
mod borrow;
mod fit;
mod frames;
mod network;
mod plan;
mod shared;
mod single;
pub use args::{ModelSetName, TrainArgs};
pub use frames::{load_frames, load_inputs};
use plan::{Plan, validate};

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

/// Trains the model set and writes its weights and card; returns the card. `command` is the
/// command line recorded in the card.
pub fn train_model_set(args: &TrainArgs, command: String) -> Result<ModelCard> {
    if model_set_of(args)? == ModelSet::Single {
        let axes = plan::parse_axes(&args.targets)?;
        return single::train_single(args, &axes, command);
    }
    let checked = validate(args)?;
    let plan = Plan::new(args, checked)?;
    let networks = plan.fit()?;
    plan.write_card(networks, command)
}

/// The model set `--model-set` names; left out, a one-shape set for a dataset with no object
/// column, and a refusal for one with objects (which set of classes is the user's choice).
fn model_set_of(args: &TrainArgs) -> Result<ModelSet> {
    if let Some(name) = args.model_set {
        return Ok(name.set());
    }
    let table = plan::training_table(args)?;
    if let Some(labelled) = table.samples.iter().find(|s| !s.label.is_empty()) {
        bail!(
            "{} names objects (e.g. '{}' for {}): choose --model-set m1, m2 or m3 for a shape \
             classifier and a regressor per class, or --model-set single for one network over \
             every frame",
            table.source.display(),
            labelled.label,
            labelled.image.display()
        );
    }
    Ok(ModelSet::Single)
}

/// Writes `card` as `model_card.ron` into its set's folder `dir` (atomically).
fn write_card(dir: &Path, card: &ModelCard) -> Result<()> {
    let text = ron::ser::to_string_pretty(card, ron::ser::PrettyConfig::default())?;
    let path = dir.join(tacpalm_perception::card::CARD_FILE);
    crate::output::write_atomic(&path, text.as_bytes())
        .with_context(|| format!("writing {}", path.display()))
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
