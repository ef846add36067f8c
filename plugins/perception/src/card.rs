//! Model cards: what a trained model set is made of, how it was trained, and where its weights
//! are (`model_card.ron` beside the safetensors files).

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::model_sets::{Class, ModelSet, Target};
use crate::net::NetConfig;
use crate::train::{Objective, TrainOptions};

/// File name of a model card.
pub const CARD_FILE: &str = "model_card.ron";

/// One trained network in a model card.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NetworkCard {
    /// `classifier` or the class name.
    pub name: String,
    /// Weights file, relative to the card.
    pub file: String,
    /// Architecture.
    pub config: NetConfig,
    /// What it learns.
    pub objective: Objective,
    /// Output names, in order (classes, or targets).
    pub outputs: Vec<String>,
    /// Samples it saw (training + validation).
    pub samples: usize,
    /// Most epochs it was allowed (`None` in cards written before 2026-12-17's third session).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_epochs: Option<usize>,
    /// Epochs run.
    pub epochs_run: usize,
    /// The epoch whose weights were kept.
    pub best_epoch: usize,
    /// Validation loss of the kept weights.
    pub best_val_loss: f64,
    /// Wall time of its training, seconds (0 in cards written before this was recorded).
    #[serde(default)]
    pub train_seconds: f64,
    /// A classifier taken from a finer model set (`train --classifier-from`): the class of
    /// this set that each of its outputs counts towards (their probabilities are summed).
    /// Empty: output `i` is class `i`.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub merged_into: Vec<usize>,
    /// The model set folder it was trained in, if not this one (as given to
    /// `--classifier-from`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub trained_in: Option<String>,
    /// The palm mirrors its mini-batches were seen through (`train --mirror-augment`:
    /// `None`, `X`, `Y`, `Both`); empty: the frames as they are only.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub mirrors: Vec<String>,
    /// A yaw-signed class's regressor that also learned from the other sign's frames within
    /// this many degrees of its range's ends (`train --sign-margin`); `None`: its own only.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sign_margin_deg: Option<f64>,
    /// A head of a network whose trunk several classes share (`train --shared-trunk`): the
    /// class's outputs are the network's from this one on (`config.outputs` counts every
    /// head's; the other fields but `outputs` and `samples` are the shared network's). `None`:
    /// the network is the class's own.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub head_offset: Option<usize>,
    /// The targets of a one-shape set's network ([`ModelSet::Single`]), each with its
    /// training range, in output order (its `outputs` name them). Empty: its class's.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub targets: Vec<Target>,
}

/// The model card of a trained model set.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelCard {
    /// Which model set.
    pub model_set: ModelSet,
    /// Pose columns learned.
    pub targets: Vec<String>,
    /// The networks, the classifier first.
    pub networks: Vec<NetworkCard>,
    /// Dataset folder as given.
    pub dataset: String,
    /// FNV-1a hash of the training targets table, hex.
    pub dataset_fingerprint: String,
    /// Training samples (before the 80/20 split).
    pub dataset_samples: usize,
    /// Training settings.
    pub options: TrainOptions,
    /// The command line.
    pub command: String,
}

/// Why a model card could not be used.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CardError {
    /// The card is missing or unreadable.
    #[error("cannot read model card {path}: {reason}; train a model set with `tacpalm train`")]
    Read {
        /// The file.
        path: String,
        /// Why.
        reason: String,
    },
    /// The card is not valid RON for a model card.
    #[error("{path}:{line}:{column}: {message}")]
    Parse {
        /// The file.
        path: String,
        /// 1-based line.
        line: usize,
        /// 1-based column.
        column: usize,
        /// What is wrong.
        message: String,
    },
    /// The card does not describe a usable model set.
    #[error("model card {path}: {reason}")]
    Invalid {
        /// The file.
        path: String,
        /// What is wrong.
        reason: String,
    },
    /// A weights file is missing or does not fit its network.
    #[error("model card {path}: weights {file}: {reason}")]
    Weights {
        /// The card.
        path: String,
        /// The weights file.
        file: String,
        /// Why.
        reason: String,
    },
}

impl ModelCard {
    /// Reads `dir/model_card.ron` and checks it describes networks of its model set
    /// ([`Self::validate`]; the weights are checked when a set is loaded,
    /// [`crate::PoseModel::load`]).
    pub fn load(dir: &Path) -> Result<Self, CardError> {
        let path = dir.join(CARD_FILE);
        let card = Self::parse_file(dir)?;
        card.validate().map_err(|reason| CardError::Invalid {
            path: path.display().to_string(),
            reason,
        })?;
        Ok(card)
    }

    /// Reads `dir/model_card.ron` without checking what it says.
    fn parse_file(dir: &Path) -> Result<Self, CardError> {
        let path = dir.join(CARD_FILE);
        let text = std::fs::read_to_string(&path).map_err(|e| CardError::Read {
            path: path.display().to_string(),
            reason: e.to_string(),
        })?;
        ron::from_str(&text).map_err(|e| CardError::Parse {
            path: path.display().to_string(),
            line: e.span.start.line,
            column: e.span.start.col,
            message: e.code.to_string(),
        })
    }

    /// Checks that every network is the classifier or a class of the card's model set (each
    /// at most once), that its shape is one [`NetConfig::validate`] accepts, and that its
    /// output names are what such a network writes: the classifier's the set's class names
    /// (or, taken from a finer set, class names of that set, one per `merged_into` entry), a
    /// regressor's its class's targets, within its network's outputs (`head_offset`
    /// included). The message names the network and what was expected.
    pub fn validate(&self) -> Result<(), String> {
        if self.model_set == ModelSet::Single {
            return check_single(&self.networks);
        }
        let classes = self.model_set.classes();
        let mut seen: Vec<&str> = Vec::new();
        for n in &self.networks {
            if seen.contains(&n.name.as_str()) {
                return Err(format!("network {:?} appears twice", n.name));
            }
            seen.push(&n.name);
            n.config
                .validate()
                .map_err(|e| format!("network {:?}: {e}", n.name))?;
            check_training_record(n)?;
            if !n.targets.is_empty() {
                return Err(format!(
                    "network {:?} lists targets, which only a Single set's network has",
                    n.name
                ));
            }
            if n.name == "classifier" {
                check_classifier(n, self.model_set)?;
                continue;
            }
            let Some(class) = classes.iter().find(|c| c.name == n.name) else {
                return Err(format!(
                    "network {:?} is neither `classifier` nor a class of {:?} ({})",
                    n.name,
                    self.model_set,
                    class_names(self.model_set).join(", ")
                ));
            };
            check_regressor(n, class)?;
        }
        Ok(())
    }
}

/// Checks what a network's card says of its training: a finite validation loss (NaN:
/// training diverged, the weights are no use), mirror names among `None`, `X`, `Y`, `Both`
/// (each once), and a sign margin within [0, 180]°.
fn check_training_record(n: &NetworkCard) -> Result<(), String> {
    let name = &n.name;
    if !n.best_val_loss.is_finite() {
        return Err(format!(
            "{name}'s best_val_loss is {}: its training diverged; train it again",
            n.best_val_loss
        ));
    }
    let known = ["None", "X", "Y", "Both"];
    for (i, m) in n.mirrors.iter().enumerate() {
        if !known.contains(&m.as_str()) || n.mirrors[..i].contains(m) {
            return Err(format!(
                "{name}'s mirrors {:?} must each be one of {known:?}, once",
                n.mirrors
            ));
        }
    }
    if let Some(margin) = n.sign_margin_deg
        && !(0.0..=180.0).contains(&margin)
    {
        return Err(format!(
            "{name}'s sign_margin_deg is {margin}; it must lie in [0, 180] degrees"
        ));
    }
    Ok(())
}

/// Checks a one-shape set: one network, `pose`, a regressor whose `targets` are named by its
/// outputs in order and fill them, each linear target over a range `low < high`.
fn check_single(networks: &[NetworkCard]) -> Result<(), String> {
    let [n] = networks else {
        return Err(format!(
            "a Single set has one network, `pose`; this card has {}",
            networks.len()
        ));
    };
    if n.name != "pose" {
        return Err(format!(
            "a Single set's network is `pose`, not {:?}",
            n.name
        ));
    }
    n.config.validate().map_err(|e| format!("pose: {e}"))?;
    check_training_record(n)?;
    if n.objective != Objective::Regression {
        return Err("pose's objective must be Regression".into());
    }
    if n.targets.is_empty() {
        return Err("pose lists no targets".into());
    }
    for t in &n.targets {
        let ok = match *t {
            Target::Linear { low, high, .. } => low.is_finite() && high.is_finite() && low < high,
            Target::Turn { axis } => axis.is_rotation(),
            _ => false,
        };
        if !ok {
            return Err(format!(
                "pose's target {t:?} is not a one-shape target (Linear with low < high, or \
                 Turn of a rotation)"
            ));
        }
    }
    let names: Vec<String> = n.targets.iter().map(|t| format!("{t:?}")).collect();
    if n.outputs != names {
        return Err(format!(
            "pose's outputs {:?} must name its targets {names:?}",
            n.outputs
        ));
    }
    let width: usize = n.targets.iter().map(|t| t.width()).sum();
    if width != n.config.outputs || n.head_offset.is_some() {
        return Err(format!(
            "pose's targets take {width} outputs; its network has {}",
            n.config.outputs
        ));
    }
    Ok(())
}

/// The class names of `set`, in classifier output order.
fn class_names(set: ModelSet) -> Vec<&'static str> {
    set.classes().iter().map(|c| c.name).collect()
}

/// Checks a classifier's objective and output names against `set` (see
/// [`ModelCard::validate`]).
fn check_classifier(n: &NetworkCard, set: ModelSet) -> Result<(), String> {
    if n.objective != Objective::Classification {
        return Err("the classifier's objective must be Classification".into());
    }
    if n.outputs.len() != n.config.outputs {
        return Err(format!(
            "the classifier names {} outputs; its network has {}",
            n.outputs.len(),
            n.config.outputs
        ));
    }
    if n.merged_into.is_empty() {
        let want = class_names(set);
        if n.outputs != want {
            return Err(format!(
                "the classifier's outputs {:?} must be {set:?}'s classes {want:?}",
                n.outputs
            ));
        }
        return Ok(());
    }
    // Taken from a finer set: its outputs are all the classes of one set, in order.
    let finer = [ModelSet::M1, ModelSet::M2, ModelSet::M3]
        .into_iter()
        .find(|s| n.outputs == class_names(*s));
    if finer.is_none() {
        return Err(format!(
            "the classifier's outputs {:?} are not the classes of a model set (M1, M2 or M3)",
            n.outputs
        ));
    }
    Ok(())
}

/// Checks a class's regressor: objective, output names (each a form of one of the class's
/// targets, once) and where they lie among the network's outputs (see
/// [`ModelCard::validate`]).
fn check_regressor(n: &NetworkCard, class: &Class) -> Result<(), String> {
    let name = &n.name;
    if n.objective != Objective::Regression {
        return Err(format!("{name}'s objective must be Regression"));
    }
    if n.outputs.is_empty() {
        return Err(format!("{name} names no outputs"));
    }
    let forms = |t: &Target| t.written_forms().map(|f| format!("{f:?}"));
    let mut width = 0usize;
    // Index in the class's targets of the last output named: they come in that order, once.
    let mut last: Option<usize> = None;
    for output in &n.outputs {
        let found = class.targets.iter().enumerate().find_map(|(i, t)| {
            t.written_forms()
                .into_iter()
                .find(|f| format!("{f:?}") == *output)
                .map(|f| (i, f))
        });
        let Some((i, target)) = found else {
            let allowed: Vec<String> = class.targets.iter().flat_map(forms).collect();
            return Err(format!(
                "{name}'s output {output:?} is not one of its class's targets ({})",
                allowed.join(", ")
            ));
        };
        if last.is_some_and(|l| i <= l) {
            return Err(format!(
                "{name}'s outputs {:?} must name each of its class's targets at most once, \
                 in the class's order",
                n.outputs
            ));
        }
        last = Some(i);
        width += target.width();
    }
    let offset = n.head_offset.unwrap_or(0);
    let end = offset.checked_add(width).filter(|&e| e <= n.config.outputs);
    let Some(end) = end else {
        return Err(format!(
            "{name}'s outputs start at {offset} and take {width}, beyond its network's {}",
            n.config.outputs
        ));
    };
    if n.head_offset.is_none() && end != n.config.outputs {
        return Err(format!(
            "{name}'s outputs take {width} of its own network's {} (a shared network's head \
             says where it starts with `head_offset`)",
            n.config.outputs
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The shipped card of `set`.
    fn shipped(set: &str) -> ModelCard {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../assets/models")
            .join(set);
        ModelCard::load(&dir).expect("the shipped card is valid")
    }

    /// `card` with its network `name` changed by `change`.
    fn with(mut card: ModelCard, name: &str, change: impl FnOnce(&mut NetworkCard)) -> ModelCard {
        let n = card
            .networks
            .iter_mut()
            .find(|n| n.name == name)
            .expect("the card has that network");
        change(n);
        card
    }

    #[test]
    fn the_shipped_cards_are_valid() {
        for set in ["m1", "m2", "m3"] {
            shipped(set).validate().expect("valid");
        }
    }

    #[test]
    fn a_head_offset_past_the_network_is_refused_without_overflow() {
        let card = with(shipped("m3"), "sphere", |n| {
            n.head_offset = Some(usize::MAX)
        });
        let e = card.validate().unwrap_err();
        assert!(e.contains("sphere") && e.contains("beyond"), "{e}");
        let card = with(shipped("m3"), "sphere", |n| n.head_offset = Some(15));
        assert!(card.validate().unwrap_err().contains("beyond"));
        let card = with(shipped("m2"), "sphere", |n| n.config.outputs = 3);
        let e = card.validate().unwrap_err();
        assert!(e.contains("take 2 of its own network's 3"), "{e}");
    }

    #[test]
    fn garbage_output_names_are_refused() {
        let card = with(shipped("m2"), "ellipsoid", |n| n.outputs[1] = "Why".into());
        let e = card.validate().unwrap_err();
        assert!(e.contains("\"Why\"") && e.contains("ellipsoid"), "{e}");
        let card = with(shipped("m2"), "ellipsoid", |n| n.outputs.swap(0, 1));
        assert!(card.validate().unwrap_err().contains("class's order"));
        let card = with(shipped("m2"), "edge", |n| n.outputs.clear());
        assert!(card.validate().unwrap_err().contains("no outputs"));
        let card = with(shipped("m2"), "classifier", |n| {
            n.outputs[0] = "teapot".into()
        });
        assert!(card.validate().unwrap_err().contains("not the classes"));
        let card = with(shipped("m2"), "classifier", |n| {
            n.outputs.pop();
        });
        assert!(card.validate().unwrap_err().contains("names 6 outputs"));
        let card = with(shipped("m2"), "edge", |n| n.name = "teapot".into());
        assert!(card.validate().unwrap_err().contains("\"teapot\""));
        let card = with(shipped("m2"), "edge", |n| n.name = "sphere".into());
        assert!(card.validate().unwrap_err().contains("twice"));
        let card = with(shipped("m2"), "edge", |n| n.config.channels[2] = 1 << 40);
        assert!(card.validate().unwrap_err().contains("channels"));
        let card = with(shipped("m2"), "edge", |n| {
            n.objective = Objective::Classification
        });
        assert!(card.validate().unwrap_err().contains("Regression"));
        let card = with(shipped("m2"), "edge", |n| n.mirrors[1] = "Z".into());
        assert!(card.validate().unwrap_err().contains("mirrors"));
        let card = with(shipped("m2"), "edge", |n| n.best_val_loss = f64::NAN);
        assert!(card.validate().unwrap_err().contains("diverged"));
        let card = with(shipped("m3"), "sphere", |n| {
            n.sign_margin_deg = Some(f64::INFINITY)
        });
        assert!(card.validate().unwrap_err().contains("sign_margin_deg"));
    }

    #[test]
    fn unknown_fields_are_refused_where_they_are() {
        let dir = tempfile::tempdir().expect("a temporary folder");
        let shipped = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/models/m2");
        let text = std::fs::read_to_string(shipped.join(CARD_FILE)).expect("read");
        for (from, to) in [
            ("    dataset:", "    datset: \"x\",\n    dataset:"),
            (
                "            objective:",
                "            objectiv: Regression,\n            objective:",
            ),
            (
                "        patience:",
                "        patiense: 3,\n        patience:",
            ),
            (
                "                dense:",
                "                dens: 3,\n                dense:",
            ),
        ] {
            std::fs::write(dir.path().join(CARD_FILE), text.replacen(from, to, 1))
                .expect("written");
            let e = ModelCard::load(dir.path()).unwrap_err();
            let typo = to.split(':').next().unwrap_or_default().trim();
            assert!(
                matches!(e, CardError::Parse { .. }) && e.to_string().contains(typo),
                "{e}"
            );
        }
    }
}
