//! The sensor plugin: preprocess every new frame, then compare it with the reference.

use bevy_app::{App, Plugin, Update};
use bevy_ecs::prelude::*;
use serde::{Deserialize, Serialize};
use tacpalm_core::{
    Clock, Fault, Palm, ProcessedFrame, ReferenceFrame, SensorFrame, Similarity, TacPalmSet,
};

use crate::health::{BadLimit, CameraHealth, HealthLimits, check_skin};

use crate::preprocess::{PreprocessError, Preprocessing, Preprocessor};
use crate::ssim::SsimScratch;

/// How palm frames are processed, as written in a scene file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(default, deny_unknown_fields)]
pub struct SensorConfig {
    /// Crop, resize and threshold steps applied to every raw frame.
    pub preprocessing: Preprocessing,
    /// When the camera counts as stalled or frozen, or the skin as worn (each a fault: the run
    /// stops safely).
    pub health: HealthLimits,
}

/// Why a scene's `sensor` section is unusable.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SensorConfigError {
    /// A preprocessing step is invalid.
    #[error("preprocessing: {0}")]
    Preprocessing(#[from] PreprocessError),
    /// A health limit is out of its range.
    #[error(transparent)]
    Health(#[from] BadLimit),
}

impl SensorConfig {
    /// Checks the preprocessing steps and the health limits; the error names the field.
    pub fn validate(&self) -> Result<(), SensorConfigError> {
        self.preprocessing.validate()?;
        self.health.validate()?;
        Ok(())
    }
}

/// Preprocesses palm frames and measures SSIM against the reference frame.
#[derive(Debug, Clone)]
pub struct SensorPlugin {
    preprocessor: Preprocessor,
    health: HealthLimits,
}

impl SensorPlugin {
    /// A plugin for this configuration; fails if the preprocessing steps are invalid.
    pub fn new(config: SensorConfig) -> Result<Self, PreprocessError> {
        Ok(Self {
            preprocessor: Preprocessor::new(config.preprocessing)?,
            health: config.health,
        })
    }
}

#[derive(Resource)]
struct FrameTools {
    preprocessor: Preprocessor,
    ssim: SsimScratch,
    reported: bool,
}

impl Plugin for SensorPlugin {
    fn build(&self, app: &mut App) {
        app.insert_resource(FrameTools {
            preprocessor: self.preprocessor.clone(),
            ssim: SsimScratch::new(),
            reported: false,
        })
        .insert_resource(Health {
            camera: CameraHealth::new(self.health),
            limits: self.health,
            skin_checked: false,
        })
        .add_systems(
            Update,
            (watch_camera, preprocess_frames, check_skin_once)
                .chain()
                .in_set(TacPalmSet::Preprocess),
        )
        .add_systems(Update, measure_similarity.in_set(TacPalmSet::Measure));
    }
}

#[derive(Resource)]
struct Health {
    camera: CameraHealth,
    limits: HealthLimits,
    skin_checked: bool,
}

/// A stalled or frozen camera is a fault.
fn watch_camera(
    mut health: ResMut<Health>,
    palm: Single<&SensorFrame, With<Palm>>,
    clock: Res<Clock>,
    mut faults: MessageWriter<Fault>,
) {
    if let Some(fault) = health.camera.check(palm.sequence, &palm.image, clock.now_s) {
        faults.write(Fault {
            source: "sensor",
            reason: fault.to_string(),
        });
    }
}

/// Counts the pins of the first processed frame; too few is a fault (a worn skin).
fn check_skin_once(
    mut health: ResMut<Health>,
    palm: Single<&ProcessedFrame, With<Palm>>,
    mut faults: MessageWriter<Fault>,
) {
    if health.skin_checked || palm.sequence == 0 {
        return;
    }
    health.skin_checked = true;
    if let Some(fault) = check_skin(&health.limits, &palm.image) {
        faults.write(Fault {
            source: "sensor",
            reason: fault.to_string(),
        });
    }
}

/// Turns each new raw frame into a processed frame.
fn preprocess_frames(
    mut tools: ResMut<FrameTools>,
    palm: Single<(&SensorFrame, &mut ProcessedFrame), With<Palm>>,
    mut faults: MessageWriter<Fault>,
) {
    let (raw, mut processed) = palm.into_inner();
    if raw.sequence == processed.sequence || raw.image.is_empty() {
        return;
    }
    let tools = &mut *tools;
    match tools.preprocessor.process(&raw.image, &mut processed.image) {
        Ok(()) => processed.sequence = raw.sequence,
        Err(e) if !tools.reported => {
            tools.reported = true;
            faults.write(Fault {
                source: "sensor",
                reason: format!(
                    "cannot preprocess the palm frame: {e}; fix `sensor.preprocessing` in the scene"
                ),
            });
        }
        Err(_) => {}
    }
}

/// SSIM between the newest processed frame and the reference, once a reference exists.
fn measure_similarity(
    mut tools: ResMut<FrameTools>,
    palm: Single<(&ProcessedFrame, &ReferenceFrame, &mut Similarity), With<Palm>>,
    mut faults: MessageWriter<Fault>,
) {
    let (frame, reference, mut similarity) = palm.into_inner();
    let Some(reference) = &reference.image else {
        return;
    };
    if frame.sequence == similarity.sequence {
        return;
    }
    match tools.ssim.ssim(&frame.image, reference) {
        Ok(value) => {
            *similarity = Similarity {
                ssim: Some(value),
                sequence: frame.sequence,
            }
        }
        Err(e) => {
            similarity.sequence = frame.sequence;
            faults.write(Fault {
                source: "sensor",
                reason: format!("cannot compare the frame with the reference: {e}"),
            });
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::preprocess::{AdaptiveThreshold, Resize};

    #[test]
    fn the_default_and_the_bristol_preset_are_valid() {
        assert_eq!(SensorConfig::default().validate(), Ok(()));
        let bristol = SensorConfig {
            preprocessing: Preprocessing::bristol(None),
            ..SensorConfig::default()
        };
        assert_eq!(bristol.validate(), Ok(()));
    }

    #[test]
    fn resizes_that_do_not_fit_in_memory_or_time_are_refused() {
        for (width, height) in [(4_294_967_295, 128), (65_535, 65_535), (128, 1025)] {
            let config = SensorConfig {
                preprocessing: Preprocessing {
                    resize: Some(Resize { width, height }),
                    ..Preprocessing::default()
                },
                ..SensorConfig::default()
            };
            let e = config.validate().unwrap_err().to_string();
            assert!(e.starts_with("preprocessing: resize.width"), "{e}");
            assert!(e.contains("1024"), "{e}");
            assert!(SensorPlugin::new(config).is_err());
        }
    }

    #[test]
    fn threshold_offsets_must_be_finite_grey_levels() {
        for offset in [f32::NAN, f32::INFINITY, 300.0, -256.0] {
            let pre = Preprocessing {
                threshold: Some(AdaptiveThreshold { block: 61, offset }),
                ..Preprocessing::default()
            };
            let e = pre.validate().unwrap_err();
            assert!(
                matches!(e, PreprocessError::BadOffset { .. }),
                "{offset}: {e}"
            );
        }
    }

    #[test]
    fn health_limits_are_checked() {
        for stall_ms in [f64::NAN, -1.0, 0.0, f64::INFINITY] {
            let config = SensorConfig {
                health: HealthLimits {
                    stall_ms: Some(stall_ms),
                    ..HealthLimits::default()
                },
                ..SensorConfig::default()
            };
            let e = config.validate().unwrap_err().to_string();
            assert!(e.starts_with("health.stall_ms must be"), "{e}");
        }
        let frozen = SensorConfig {
            health: HealthLimits {
                frozen_frames: Some(0),
                ..HealthLimits::default()
            },
            ..SensorConfig::default()
        };
        assert!(
            frozen
                .validate()
                .unwrap_err()
                .to_string()
                .contains("frozen_frames")
        );
        let unchecked = HealthLimits {
            stall_ms: None,
            frozen_frames: None,
            min_pins: None,
        };
        assert_eq!(unchecked.validate(), Ok(()));
    }

    #[test]
    fn unknown_fields_are_refused_naming_them() {
        for text in [
            r#"{"preprocessing": {"treshold": {"block": 61, "offset": 5.0}}}"#,
            r#"{"preprocessing": {"crop": {"x": 1, "widht": 3}}}"#,
            r#"{"preprocessing": {"resize": {"width": 1, "hieght": 3}}}"#,
            r#"{"preprocessing": {"threshold": {"block": 61, "ofset": 5.0}}}"#,
            r#"{"health": {"stall": 3.0}}"#,
        ] {
            let e = serde_json::from_str::<SensorConfig>(text)
                .unwrap_err()
                .to_string();
            assert!(e.contains("unknown field"), "{text}: {e}");
        }
    }
}
