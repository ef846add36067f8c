//! Model cards: what a trained model set is made of, how it was trained, and where its weights
//! are (`model_card.ron` beside the safetensors files).

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::model_sets::ModelSet;
use crate::net::NetConfig;
use crate::train::{Objective, TrainOptions};

/// File name of a model card.
pub const CARD_FILE: &str = "model_card.ron";

/// One trained network in a model card.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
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
}

/// The model card of a trained model set.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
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
    /// Reads `dir/model_card.ron`.
    pub fn load(dir: &Path) -> Result<Self, CardError> {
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
}
