//! The sensor plugin: preprocess every new frame, then compare it with the reference.

use bevy_app::{App, Plugin, Update};
use bevy_ecs::prelude::*;
use serde::{Deserialize, Serialize};
use tacpalm_core::{
    Clock, Fault, Palm, ProcessedFrame, ReferenceFrame, SensorFrame, Similarity, TacPalmSet,
};

use crate::health::{CameraHealth, HealthLimits, check_skin};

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
