//! Calibration files: a threshold and how it was obtained.

use std::path::Path;

use serde::{Deserialize, Serialize};
use tacpalm_sensor::preprocess::Preprocessing;

/// Deepest indentation a calibration may hold, mm: the synthetic skin's thickest setting
/// (`skin.thickness_mm` ≤ 20); the paper's skin is 5 mm thick.
pub const MAX_DEPTH_MM: f64 = 20.0;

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
    /// The sensor the SSIMs were measured on (`nominal sensor`, `drawn sensor 2`, `the
    /// robot's palm camera`); absent in files written before sensors were named.
    #[serde(default)]
    pub sensor: Option<String>,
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
    /// A value in the file is out of its range.
    #[error("calibration file {path}: {message}")]
    Invalid {
        /// The file.
        path: String,
        /// Which field, its range and what it holds.
        message: String,
    },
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
        let cal: Calibration = crate::scene::parse_ron(&text, path)
            .map_err(|e| CalibrationError::Parse(Box::new(e)))?;
        cal.validate()
            .map_err(|message| CalibrationError::Invalid {
                path: path.display().to_string(),
                message,
            })?;
        Ok(cal)
    }

    /// Checks the values a scene takes from the file: the thresholds are SSIMs in (0, 1) and
    /// the depths finite and within [0, [`MAX_DEPTH_MM`]]; the error names the field.
    pub fn validate(&self) -> Result<(), String> {
        let ssim = |field: &str, v: f64| {
            if v.is_finite() && v > 0.0 && v < 1.0 {
                Ok(())
            } else {
                Err(format!("{field} must be an SSIM in (0, 1) (got {v:?})"))
            }
        };
        let depth = |field: &str, v: f64| {
            if v.is_finite() && (0.0..=MAX_DEPTH_MM).contains(&v) {
                Ok(())
            } else {
                Err(format!(
                    "{field} must be finite and in [0, {MAX_DEPTH_MM}] mm (got {v:?})"
                ))
            }
        };
        ssim("threshold", self.threshold)?;
        depth("depth_mm", self.depth_mm)?;
        if let Some(t) = self.touch_threshold {
            ssim("touch_threshold", t)?;
        }
        if let Some(d) = self.touch_depth_mm {
            depth("touch_depth_mm", d)?;
        }
        Ok(())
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_committed_calibrations_are_valid_and_bad_values_are_named() {
        for file in ["contact.ron", "loss_of_contact.ron"] {
            let path = Path::new(env!("CARGO_MANIFEST_DIR"))
                .join("assets/calibration")
                .join(file);
            Calibration::load(&path).unwrap_or_else(|e| panic!("{file}: {e}"));
        }
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/calibration/contact.ron");
        let good = Calibration::load(&path).expect("the contact calibration");
        let bad = Calibration {
            touch_depth_mm: Some(f64::NAN),
            ..good.clone()
        };
        assert!(bad.validate().unwrap_err().starts_with("touch_depth_mm"));
        let bad = Calibration {
            threshold: 1.5,
            ..good.clone()
        };
        assert!(bad.validate().unwrap_err().starts_with("threshold"));
        let bad = Calibration {
            touch_threshold: Some(f64::INFINITY),
            ..good
        };
        assert!(bad.validate().unwrap_err().starts_with("touch_threshold"));
    }
}
