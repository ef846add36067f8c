//! The USB camera (nokhwa), behind the `camera` feature: a capture thread opens the device
//! with the scene's resolution, format, frame rate and exposure and keeps only the newest
//! frame; the app takes it each frame.

use std::time::Duration;

use bevy_app::{App, Plugin, Startup, Update};
use bevy_ecs::prelude::*;
use nokhwa::Camera;
use nokhwa::pixel_format::LumaFormat;
use nokhwa::utils::{
    CameraFormat, CameraIndex, ControlValueSetter, FrameFormat, KnownCameraControl,
    RequestedFormat, RequestedFormatType, Resolution,
};
use tacpalm_core::{Fault, FrameCaptured, Palm, SensorFrame, TacPalmSet};

use crate::{CameraConfig, NewestSlot, WireFormat};

/// Why the camera cannot be used.
#[derive(Debug, thiserror::Error)]
#[error(
    "camera {device}: {message}; check that it is plugged in (`tacpalm doctor`) and that no other program uses it"
)]
pub struct CameraError {
    device: u32,
    message: String,
}

fn open(config: &CameraConfig) -> Result<Camera, CameraError> {
    let fail = |e: nokhwa::NokhwaError| CameraError {
        device: config.device,
        message: e.to_string(),
    };
    let wire = match config.format {
        WireFormat::Mjpeg => FrameFormat::MJPEG,
        WireFormat::Yuyv => FrameFormat::YUYV,
        WireFormat::Gray => FrameFormat::GRAY,
    };
    let requested =
        RequestedFormat::new::<LumaFormat>(RequestedFormatType::Closest(CameraFormat::new(
            Resolution::new(config.width, config.height),
            wire,
            config.fps,
        )));
    let mut camera = Camera::new(CameraIndex::Index(config.device), requested).map_err(fail)?;
    if let Some(exposure) = config.exposure {
        camera
            .set_camera_control(
                KnownCameraControl::Exposure,
                ControlValueSetter::Integer(exposure),
            )
            .map_err(fail)?;
    }
    camera.open_stream().map_err(fail)?;
    Ok(camera)
}

/// Plays the camera's newest frame into the palm each app frame.
#[derive(Debug, Clone)]
pub struct CameraPlugin {
    config: CameraConfig,
}

impl CameraPlugin {
    /// A plugin for this camera (opened when the app starts).
    pub fn new(config: CameraConfig) -> Self {
        Self { config }
    }
}

#[derive(Resource)]
struct Capture {
    config: CameraConfig,
    slot: NewestSlot<Result<image::GrayImage, String>>,
    last: u64,
}

impl Plugin for CameraPlugin {
    fn build(&self, app: &mut App) {
        app.insert_resource(Capture {
            config: self.config,
            slot: NewestSlot::default(),
            last: 0,
        })
        .add_systems(Startup, (spawn_palm, start_capture))
        .add_systems(Update, take_newest_frame.in_set(TacPalmSet::Capture));
    }
}

fn spawn_palm(mut commands: Commands) {
    commands.spawn(Palm);
}

fn start_capture(capture: Res<Capture>) {
    let (config, slot) = (capture.config, capture.slot.clone());
    std::thread::spawn(move || {
        let mut camera = match open(&config) {
            Ok(c) => c,
            Err(e) => {
                slot.put(Err(e.to_string()));
                return;
            }
        };
        loop {
            let frame = camera
                .frame()
                .and_then(|buffer| buffer.decode_image::<LumaFormat>());
            match frame {
                Ok(image) => {
                    slot.put(Ok(image));
                }
                Err(e) => {
                    slot.put(Err(format!("camera {}: {e}", config.device)));
                    std::thread::sleep(Duration::from_millis(100));
                }
            }
        }
    });
}

fn take_newest_frame(
    mut capture: ResMut<Capture>,
    clock: Res<tacpalm_core::Clock>,
    mut frame: Single<&mut SensorFrame, With<Palm>>,
    mut captured: MessageWriter<FrameCaptured>,
    mut faults: MessageWriter<Fault>,
) {
    let Some((sequence, newest)) = capture.slot.take() else {
        return;
    };
    match newest {
        Ok(image) => {
            frame.image = image;
            frame.sequence = sequence;
            frame.timestamp_s = clock.now_s;
            capture.last = sequence;
            captured.write(FrameCaptured { sequence });
        }
        Err(reason) => {
            faults.write(Fault {
                source: "camera",
                reason,
            });
        }
    }
}

/// The cameras the system sees: (index, name).
pub fn list_cameras() -> Result<Vec<(String, String)>, String> {
    nokhwa::query(nokhwa::utils::ApiBackend::Auto)
        .map(|cams| {
            cams.into_iter()
                .map(|c| (c.index().to_string(), c.human_name()))
                .collect()
        })
        .map_err(|e| e.to_string())
}
