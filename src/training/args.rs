//! `train`'s command line: the model set to train and every option of its networks.

use std::path::PathBuf;

use serde::{Deserialize, Serialize};
use tacpalm_perception::model_sets::{MagnitudeEncoding, ModelSet, YawEncoding};
use tacpalm_perception::train::LrSchedule;

/// Model set names on the command line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, Serialize, Deserialize)]
pub enum ModelSetName {
    /// 2 classes.
    M1,
    /// 4 classes.
    M2,
    /// 7 classes.
    M3,
    /// No classifier: one network for a dataset of one shape.
    Single,
}

impl TrainArgs {
    /// The training options of its networks (an 80/20 split of the training table).
    pub fn train_options(&self) -> tacpalm_perception::train::TrainOptions {
        tacpalm_perception::train::TrainOptions {
            epochs: self.epochs,
            patience: self.patience,
            batch: self.batch,
            learning_rate: self.learning_rate,
            val_fraction: 0.2,
            seed: self.seed,
            lr_decay: self.lr_decay,
            lr_patience: self.lr_patience,
            lr_schedule: self.lr_schedule,
            mirror_augment: self.mirror_augment,
        }
    }

    /// The model set's name, `single` when left out (`train` refuses that for a dataset
    /// with objects before any work).
    pub fn set_name(&self) -> ModelSetName {
        self.model_set.unwrap_or(ModelSetName::Single)
    }
}

impl ModelSetName {
    /// The model set.
    pub fn set(self) -> ModelSet {
        match self {
            ModelSetName::M1 => ModelSet::M1,
            ModelSetName::M2 => ModelSet::M2,
            ModelSetName::M3 => ModelSet::M3,
            ModelSetName::Single => ModelSet::Single,
        }
    }
}

/// Options of `train`.
#[derive(Debug, Clone, clap::Args)]
pub struct TrainArgs {
    /// Which model set: m1, m2 or m3 (the paper's: a shape classifier and a regressor per
    /// class; the dataset names each frame's object), or single (one network, no classifier:
    /// a dataset of one shape, such as a real TacTip's published edge or surface set). Left
    /// out: single for a dataset with no object column; a dataset with objects must choose.
    #[arg(long, value_enum)]
    pub model_set: Option<ModelSetName>,
    /// Dataset folder (Bristol layout), e.g. from `tacpalm collect`.
    #[arg(long, default_value = "data/synthetic")]
    pub data: PathBuf,
    /// Pose columns to learn, comma-separated (x, y, z, Rx, Ry, Rz; or pose_x …, pose_1 …).
    /// Each must be one the model set's classes learn (M1–M3: x, y, Rz; single: any), a
    /// column of the dataset, and not the same in every row; training refuses any other,
    /// naming it. A single set scales each over its training range to [−1, 1] and learns a
    /// rotation spanning 180° or more as its sin and cos.
    #[arg(long, value_delimiter = ',', default_value = "x,y,Rz")]
    pub targets: Vec<String>,
    /// Network input side, pixels (a multiple of 32).
    #[arg(long, default_value_t = 64)]
    pub input: usize,
    /// Input side of the edge regressors, pixels, if not `--input` (a curved edge shows its
    /// curvature in a finer frame than a surface needs: `results/table2.md`).
    #[arg(long)]
    pub edge_input: Option<usize>,
    /// Input side of the shape classifier, pixels, if not `--input`.
    #[arg(long)]
    pub classifier_input: Option<usize>,
    /// Most epochs per network.
    #[arg(long, default_value_t = 100)]
    pub epochs: usize,
    /// Most epochs for the shape classifier, if fewer than `--epochs` (it sees every sample
    /// and converges long before the regressors).
    #[arg(long)]
    pub classifier_epochs: Option<usize>,
    /// Most epochs for the edge regressors, if other than `--epochs` (their distance to a
    /// curved edge keeps improving long after the surfaces' regressors slow down:
    /// results/model-cost.md).
    #[arg(long)]
    pub edge_epochs: Option<usize>,
    /// Early-stopping patience, epochs.
    #[arg(long, default_value_t = 10)]
    pub patience: usize,
    /// Mini-batch size.
    #[arg(long, default_value_t = 32)]
    pub batch: usize,
    /// Adam learning rate.
    #[arg(long, default_value_t = 1e-4)]
    pub learning_rate: f64,
    /// Learning-rate factor after `--lr-patience` epochs without a better validation loss
    /// (1: constant).
    #[arg(long, default_value_t = 1.0)]
    pub lr_decay: f64,
    /// Epochs without improvement before the learning rate decays.
    #[arg(long, default_value_t = 3)]
    pub lr_patience: usize,
    /// Learning-rate schedule: `plateau` (constant, times `--lr-decay` after `--lr-patience`
    /// epochs without improvement) or `cosine` (annealed step by step to zero at the last of
    /// `--epochs`; `--lr-decay` and `--lr-patience` unused).
    #[arg(long, default_value = "plateau")]
    pub lr_schedule: LrSchedule,
    /// Channels of the five convolutions, comma-separated (the paper's: 32,32,64,64,64).
    #[arg(long, value_delimiter = ',', default_value = "32,32,64,64,64")]
    pub channels: Vec<usize>,
    /// Channels of the edge regressors' convolutions (default: `--channels`).
    #[arg(long, value_delimiter = ',')]
    pub edge_channels: Option<Vec<usize>>,
    /// Channels of the shape classifier's convolutions (default: `--channels`).
    #[arg(long, value_delimiter = ',')]
    pub classifier_channels: Option<Vec<usize>>,
    /// Take the shape classifier from this trained model set's folder (e.g. assets/models/m3)
    /// instead of training one: its finer classes are merged into this set's (M3 serves M2
    /// and M1, M2 serves M1; probabilities summed). It must have been trained on the same
    /// dataset and `--per-object`, at this set's `--classifier-input` (or `--input`).
    #[arg(long)]
    pub classifier_from: Option<PathBuf>,
    /// Take each regressor that training here would reproduce bit for bit from this trained
    /// model set's folder instead of training it again: the same class (name, shapes,
    /// targets), network and mirrors, trained on the same dataset with the same options (M2
    /// serves M1's `edge`; a network shared by several classes, `--shared-trunk`, when every
    /// one of its heads is). Repeat it to take regressors from several folders (the first that
    /// has one wins); any other regressor is trained.
    #[arg(long)]
    pub regressors_from: Vec<PathBuf>,
    /// Train (or take) only these of the set's networks, comma-separated, and write a card
    /// that lists them alone: `classifier`, a class name (`sphere`, `edge+` …), or with
    /// `--shared-trunk` a kind's shared network (`surfaces`, `edges`). Each network's weights
    /// are those a full training of the set gives, so trainings of a set's networks can run
    /// side by side and a last training that takes them all (`--classifier-from`,
    /// `--regressors-from`) writes the whole set: `tools/train_shipped_models.sh`. A card
    /// without its classifier is a part, not a set that estimates poses. Default: all.
    #[arg(long, value_delimiter = ',')]
    pub networks: Vec<String>,
    /// Train nothing: write the set from networks trained apart (`--networks`) and taken
    /// with `--classifier-from` and `--regressors-from`, and fail naming the first network
    /// none of them has as this training would give it (instead of training it).
    #[arg(long)]
    pub assemble: bool,
    /// Mirror augmentation: each mini-batch is seen mirrored about one of the palm's axes,
    /// both or neither (drawn at random; the same steps), its targets mapped with it. Only for
    /// a skin symmetric about both palm axes, as the synthetic one is; learns x, y, z and Rz
    /// only.
    #[arg(long)]
    pub mirror_augment: bool,
    /// A surface regressor of a class split by yaw sign (M3's) also learns from the other
    /// sign's frames within this many degrees of its range's ends (0 and ±90° for curved
    /// tops), their |yaw| target continued past the range (below 0, above 90), so that the
    /// range's ends are no edge of its data; 0: its own frames only.
    #[arg(long, default_value_t = 0.0)]
    pub sign_margin: f64,
    /// [`Self::sign_margin`] for the edge regressors (ends 0 and ±180°; default: the same).
    #[arg(long)]
    pub edge_sign_margin: Option<f64>,
    /// One network for the regressors of every surface class and one for the edge classes',
    /// each class a head of its last layer: every frame of the kind trains the shared layers,
    /// a frame's loss counts only its class's outputs (and, with `--sign-margin`, the other
    /// sign's class's within the margin). A kind with one class (M1's, M2's edge) keeps its
    /// own network. Default: one network per class (the paper's).
    #[arg(long)]
    pub shared_trunk: bool,
    /// How M1's and M2's regressors learn yaw: `sin-cos` (of its phase; the shipped sets) or
    /// `degrees` (wrapped into its period, one output: the paper's target, which aliases
    /// across the wrap; for the comparison with M3, `results/table2.md`). M3 learns |yaw|.
    #[arg(long, default_value = "sin-cos")]
    pub yaw_encoding: YawEncoding,
    /// How M3's signed classes learn |yaw|: `number` (one output scaled to [−1, 1]; the
    /// default, as M3 was trained before 2026-12-20) or `sin-cos` (of its phase, two outputs:
    /// the resolution and share of the loss M1's and M2's yaw has; the shipped M3, lower yaw
    /// errors on every yawed object: `results/table2.md`).
    #[arg(long, default_value = "number")]
    pub magnitude_encoding: MagnitudeEncoding,
    /// Use at most this many training frames per object (file order); default: all.
    #[arg(long)]
    pub per_object: Option<usize>,
    /// Seed of the split, shuffles and initial weights.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Scene whose preprocessing raw frames get (frames already thresholded to 0/255, at any
    /// size, are only resized to each network's input).
    #[arg(long, default_value = "scenes/default.ron")]
    pub scene: PathBuf,
    /// Output folder; the model set goes to OUT/<set>/.
    #[arg(long, default_value = "out/models")]
    pub out: PathBuf,
}
