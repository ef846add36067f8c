//! Perception from tactile frames: datasets in the Bristol layout (`images/image_{n}.png` plus
//! `targets.csv`, synthetic or recorded on a real TacTip), the paper's model sets M1–M3 as data,
//! the CNN in candle (CPU) and its training loop, loaded model sets for inference (one frame, or
//! the frame and its mirror images averaged) and the plugin that runs them at contact.
//!
//! - [`card`]: model cards (what a trained model set is and where its weights are).
//! - [`dataset`]: reading Bristol-layout datasets as the lab publishes them (every split
//!   layout, quoted cells, `image_name` or `sensor_image`), and writing ours.
//! - [`model_sets`]: the classes and targets of model sets M1–M3.
//! - [`encoding`]: the pose targets and how a regressor's outputs encode them.
//! - [`net`]: the CNN (candle, CPU) with seeded weights.
//! - [`train`]: training one network with a validation split and early stopping.
//! - [`pose_model`]: a loaded model set for inference; [`PerceptionPlugin`] runs it at contact.
//! - [`inputs`]: a batch of frames at each input size a set's networks take.
//! - [`mirror`]: the palm's mirror symmetries, for estimates averaged over mirrored frames.

#![warn(missing_docs)]

pub mod card;
pub mod dataset;
pub mod encoding;
pub mod inputs;
pub mod mirror;
pub mod model_sets;
pub mod net;
pub mod pose_model;
pub mod train;

mod plugin;

pub use inputs::Inputs;
pub use plugin::PerceptionPlugin;
pub use pose_model::{PoseGuess, PoseModel};
