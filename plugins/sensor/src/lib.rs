//! TacTip frame processing: Bristol-style preprocessing of raw camera frames and SSIM
//! (Wang et al. 2004, equal to scikit-image's Gaussian SSIM) against the reference frame.
//! The math is plain functions in [`preprocess`], [`ssim`] and [`health`] (is the camera
//! stalled or frozen?) and [`blobs`]; [`SensorPlugin`] runs them on the palm entity every frame. [`setup`]
//! proposes a camera's preprocessing from raw frames of the free skin (`tacpalm camera`).

#![warn(missing_docs)]

pub mod blobs;
pub mod health;
pub mod preprocess;
pub mod setup;
pub mod ssim;

mod plugin;

pub use plugin::{SensorConfig, SensorConfigError, SensorPlugin};
