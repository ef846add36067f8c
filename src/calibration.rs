//! Calibration files: a threshold and how it was obtained.

use std::path::Path;

use serde::{Deserialize, Serialize};
use tacpalm_sensor::preprocess::Preprocessing;

/// Which detector a calibration is for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum CalibrationKind {
    /// Light contact (paper §IV.B: mean SSIM of random 3 mm contacts on training objects).
    Contact,
    /// Loss of contact (paper §IV.D: mean SSIM after pose adjustment, 100 per training
    /// object).
    LossOfContact,
}

/// A calibrated SSIM threshold with its provenance.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Calibration {
    /// Which detector.
    pub kind: CalibrationKind,
    /// The threshold: the mean SSIM over all samples (not rounded).
    pub threshold: f64,
    /// Standard deviation of the sampled SSIMs.
    pub ssim_std: f64,
    /// Smallest and largest sampled SSIM.
    pub ssim_range: (f64, f64),
    /// Number of contacts sampled (loss of contact: adjusted grasp poses).
    pub samples: usize,
    /// Contacts per object (loss of contact: trials per object, some of which may not reach
    /// the grasp pose).
    pub contacts_per_object: usize,
    /// Indentation depth of each contact, mm (loss of contact: the mean true indentation at
    /// the grasp pose).
    pub depth_mm: f64,
    /// Seed of the random poses and sensor noise.
    pub seed: u64,
    /// The objects sampled (`family-size`).
    pub objects: Vec<String>,
    /// Mean SSIM per object, in the order of `objects` (NaN for an object none of whose
    /// loss-of-contact trials reached the grasp pose).
    pub per_object_mean: Vec<f64>,
    /// SSIM of free-palm frames (noise and lighting drift only) to the reference: mean
    /// (contact calibrations).
    #[serde(default)]
    pub free_ssim_mean: Option<f64>,
    /// SSIM of free-palm frames: standard deviation (contact calibrations).
    #[serde(default)]
    pub free_ssim_std: Option<f64>,
    /// SSIM of free-palm frames: the lowest seen (contact calibrations).
    #[serde(default)]
    pub free_ssim_min: Option<f64>,
    /// First-touch threshold for touch-then-press: `free_ssim_mean − 6 · free_ssim_std`
    /// (contact calibrations).
    #[serde(default)]
    pub touch_threshold: Option<f64>,
    /// Mean true depth at which SSIM first falls below `touch_threshold`, mm (contact
    /// calibrations).
    #[serde(default)]
    pub touch_depth_mm: Option<f64>,
    /// The preprocessing the SSIMs were measured with.
    pub preprocessing: Preprocessing,
    /// The command that produced this file.
    pub command: String,
}

/// Why a calibration could not be read or written.
#[derive(Debug, thiserror::Error)]
pub enum CalibrationError {
    /// The file is missing or unreadable.
    #[error(
        "cannot read calibration file {path}: {source}; run `tacpalm calibrate contact` to make one"
    )]
    Read {
        /// The file.
        path: String,
        /// Why.
        source: std::io::Error,
    },
    /// The file is not a calibration.
    #[error("{0}")]
    Parse(Box<crate::scene::SceneError>),
    /// The file could not be written.
    #[error("cannot write calibration file {path}: {source}")]
    Write {
        /// The file.
        path: String,
        /// Why.
        source: std::io::Error,
    },
}

impl Calibration {
    /// Reads a calibration file.
    pub fn load(path: &Path) -> Result<Self, CalibrationError> {
        let text = std::fs::read_to_string(path).map_err(|source| CalibrationError::Read {
            path: path.display().to_string(),
            source,
        })?;
        crate::scene::parse_ron(&text, path).map_err(|e| CalibrationError::Parse(Box::new(e)))
    }

    /// Writes the calibration atomically (temporary file, then rename).
    pub fn save(&self, path: &Path) -> Result<(), CalibrationError> {
        let text =
            ron::ser::to_string_pretty(self, ron::ser::PrettyConfig::default()).map_err(|e| {
                CalibrationError::Write {
                    path: path.display().to_string(),
                    source: std::io::Error::other(e),
                }
            })?;
        crate::output::write_atomic(path, text.as_bytes()).map_err(|source| {
            CalibrationError::Write {
                path: path.display().to_string(),
                source,
            }
        })
    }
}
