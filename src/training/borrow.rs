//! Networks taken from another trained model set instead of trained: a finer set's shape
//! classifier (`--classifier-from`, its classes merged), and regressors that training would
//! reproduce bit for bit (`--regressors-from`: the same class, network, samples and options —
//! M1's and M2's `edge` regressors are one network; or a set's own networks trained side by
//! side, `--networks`).

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use tacpalm_perception::card::{ModelCard, NetworkCard};
use tacpalm_perception::dataset::Table;
use tacpalm_perception::model_sets::{Class, ModelSet};
use tacpalm_perception::net::{NetConfig, TactileNet};
use tacpalm_perception::train::{Objective, TrainOptions};

use crate::output::write_atomic;

/// The classifier of the trained model set in `from`, checked against `set` and this
/// training table, with its card rewritten for `set` (outputs merged into `set`'s classes);
/// and the path of its weights.
pub(super) fn borrowed_classifier(
    from: &Path,
    set: ModelSet,
    table: &Table,
    fingerprint: &str,
    px: usize,
) -> Result<(NetworkCard, PathBuf)> {
    let card = ModelCard::load(from)?;
    let Some(classifier) = card.networks.first().filter(|n| n.name == "classifier") else {
        bail!(
            "{}: its model card lists no classifier first",
            from.display()
        );
    };
    let map = set.merge_map(card.model_set).with_context(|| {
        format!(
            "{}: a {:?} classifier cannot serve {set:?}: not every one of its classes falls \
             inside one of {set:?}'s (M3 serves M2 and M1, M2 serves M1)",
            from.display(),
            card.model_set
        )
    })?;
    if card.dataset_fingerprint != fingerprint || card.dataset_samples != table.samples.len() {
        bail!(
            "{}: its classifier was trained on other data ({} samples, targets fingerprint {}) \
             than {} ({} samples, fingerprint {fingerprint}); train both on the same dataset \
             and --per-object, or drop --classifier-from",
            from.display(),
            card.dataset_samples,
            card.dataset_fingerprint,
            table.source.display(),
            table.samples.len()
        );
    }
    if classifier.config.input_px != px {
        bail!(
            "{}: its classifier takes {} px frames, this set's {px} px; use the same \
             --classifier-input (or --input)",
            from.display(),
            classifier.config.input_px
        );
    }
    let weights = checked_weights(from, classifier)?;
    // A classifier that was itself borrowed maps its outputs through its own classes first.
    let merged_into: Vec<usize> = (0..classifier.config.outputs)
        .map(|o| map[classifier.merged_into.get(o).copied().unwrap_or(o)])
        .collect();
    let identity = merged_into.iter().enumerate().all(|(i, &c)| i == c)
        && merged_into.len() == set.classes().len();
    Ok((
        NetworkCard {
            merged_into: if identity { Vec::new() } else { merged_into },
            trained_in: Some(origin(from, classifier)),
            ..classifier.clone()
        },
        weights,
    ))
}

/// The trained set in `from` whose regressors this training may reuse, checked to have been
/// trained on the same data (`fingerprint`, `samples`) with the same `options` and `targets`
/// (else the reason to drop `--regressors-from`). The set's epoch limit is left out: each
/// network's own limit is part of its [`RegressorPlan`].
pub(super) fn regressor_source(
    from: &Path,
    options: &TrainOptions,
    targets: &[String],
    fingerprint: &str,
    samples: usize,
) -> Result<ModelCard> {
    let source = ModelCard::load(from)?;
    let differs = if source.dataset_fingerprint != fingerprint || source.dataset_samples != samples
    {
        Some("another dataset or --per-object")
    } else if !same_but_epochs(&source.options, options) {
        Some("other training options (rate, schedule, batch, seed, patience, mirrors …)")
    } else if source.targets != targets {
        Some("other --targets")
    } else {
        None
    };
    if let Some(what) = differs {
        bail!(
            "{}: its regressors were trained on {what} than this set; train both the same way \
             or drop --regressors-from",
            from.display()
        );
    }
    Ok(source)
}

/// Whether `a` and `b` differ at most in their epoch limit.
fn same_but_epochs(a: &TrainOptions, b: &TrainOptions) -> bool {
    TrainOptions { epochs: 0, ..*a } == TrainOptions { epochs: 0, ..*b }
}

/// What fixes a regressor's weights besides the set's data and options: training a network
/// with the same plan reproduces it bit for bit.
pub(super) struct RegressorPlan<'a> {
    /// The class it regresses.
    pub class: &'a Class,
    /// Its weights file in the new set.
    pub file: &'a str,
    /// Its network.
    pub config: &'a NetConfig,
    /// Its outputs (targets), in order.
    pub outputs: &'a [String],
    /// The class's samples.
    pub samples: usize,
    /// The mirrors its mini-batches are seen through (as the card writes them).
    pub mirrors: &'a [String],
    /// The other yaw sign's margin it also learns from, degrees (`--sign-margin`).
    pub sign_margin_deg: Option<f64>,
    /// Most epochs it may run.
    pub max_epochs: usize,
}

/// Trained sets whose regressors a training may take, each with the folder it is in
/// (`--regressors-from`, in the order given).
pub(super) type Sources = [(PathBuf, ModelCard)];

/// The regressor of the first of `sources` that training `plan` would reproduce, copied into
/// `dir` as `plan.file`; `None` if none has it.
pub(super) fn reuse_regressor(
    sources: &Sources,
    plan: &RegressorPlan,
    dir: &Path,
) -> Result<Option<NetworkCard>> {
    let class = plan.class;
    for (from, source) in sources {
        if !has_class(source, class) {
            continue;
        }
        let Some(found) = source.networks.iter().find(|n| {
            n.name == class.name
                && n.objective == Objective::Regression
                && n.config == *plan.config
                && n.outputs == plan.outputs
                && n.samples == plan.samples
                && n.mirrors == plan.mirrors
                && n.sign_margin_deg == plan.sign_margin_deg
                && n.max_epochs == Some(plan.max_epochs)
                && n.head_offset.is_none()
        }) else {
            continue;
        };
        copy_weights(&checked_weights(from, found)?, &dir.join(plan.file))?;
        return Ok(Some(NetworkCard {
            file: plan.file.to_string(),
            trained_in: Some(origin(from, found)),
            ..found.clone()
        }));
    }
    Ok(None)
}

/// What fixes a network shared by several classes' heads (`--shared-trunk`) besides the
/// set's data and options; its heads' cards fix the rest.
pub(super) struct SharedNetworkPlan<'a> {
    /// The classes of its heads, in order.
    pub classes: Vec<&'a Class>,
    /// Its weights file.
    pub file: &'a str,
    /// Its network.
    pub config: &'a NetConfig,
    /// The mirrors its mini-batches are seen through (as the card writes them).
    pub mirrors: &'a [String],
    /// Most epochs it may run.
    pub max_epochs: usize,
}

/// The shared network of the first of `sources` whose cards are those training `plan` would
/// write — `head_cards` gives them from the network's card: every head's class, outputs,
/// samples, margin and offset —, copied into `dir`; each head's card, or `None`.
pub(super) fn reuse_shared(
    sources: &Sources,
    plan: &SharedNetworkPlan,
    head_cards: impl Fn(&NetworkCard) -> Vec<(usize, NetworkCard)>,
    dir: &Path,
) -> Result<Option<Vec<(usize, NetworkCard)>>> {
    let untraced = |n: &NetworkCard| NetworkCard {
        trained_in: None,
        ..n.clone()
    };
    for (from, source) in sources {
        let Some(found) = source.networks.iter().find(|n| {
            n.file == plan.file
                && n.head_offset == Some(0)
                && n.objective == Objective::Regression
                && n.config == *plan.config
                && n.mirrors == plan.mirrors
                && n.max_epochs == Some(plan.max_epochs)
        }) else {
            continue;
        };
        let expected = head_cards(&untraced(found));
        let same = plan.classes.iter().all(|c| has_class(source, c))
            && expected
                .iter()
                .all(|(_, card)| source.networks.iter().any(|n| untraced(n) == *card));
        if !same {
            continue;
        }
        copy_weights(&checked_weights(from, found)?, &dir.join(plan.file))?;
        let trained_in = Some(origin(from, found));
        return Ok(Some(
            expected
                .into_iter()
                .map(|(ci, card)| {
                    let trained_in = trained_in.clone();
                    (ci, NetworkCard { trained_in, ..card })
                })
                .collect(),
        ));
    }
    Ok(None)
}

/// Whether `source`'s model set has `class` (the same name, shapes and targets).
fn has_class(source: &ModelCard, class: &Class) -> bool {
    source
        .model_set
        .classes()
        .iter()
        .any(|c| c.name == class.name && c.shapes == class.shapes && c.targets == class.targets)
}

/// The weights file of `network` in the set folder `from`, checked to fit its card.
fn checked_weights(from: &Path, network: &NetworkCard) -> Result<PathBuf> {
    let weights = from.join(&network.file);
    TactileNet::load(&network.config, &weights)
        .with_context(|| format!("{}: weights do not fit its card", weights.display()))?;
    Ok(weights)
}

/// Where `network` of the set in `from` was trained: its own record if it was itself taken
/// from another set, else `from`.
fn origin(from: &Path, network: &NetworkCard) -> String {
    network
        .trained_in
        .clone()
        .unwrap_or_else(|| from.display().to_string())
}

/// Copies a taken network's weights file to `to`, atomically.
pub(super) fn copy_weights(weights: &Path, to: &Path) -> Result<()> {
    let bytes = std::fs::read(weights).with_context(|| format!("reading {}", weights.display()))?;
    write_atomic(to, &bytes)?;
    Ok(())
}
