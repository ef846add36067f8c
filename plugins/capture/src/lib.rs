//! Frame sources other than the synthetic world. [`FolderPlugin`] plays a folder of recorded
//! palm frames (`image_{n}.png`, as `tacpalm collect` and Bristol datasets name them, or any
//! PNGs in name order) into the palm's `SensorFrame`, one per app frame, so recorded data runs
//! through exactly the sensor, contact and perception plugins a live camera feeds. The arm
//! stands still: a folder of frames has no robot.
//!
//! With the `camera` feature, [`CameraPlugin`] reads a USB camera through nokhwa on a capture
//! thread that keeps only the newest frame ([`NewestSlot`]): the app never processes a stale,
//! buffered frame.

#![warn(missing_docs)]

#[cfg(feature = "camera")]
mod camera;
mod camera_config;
mod folder;
mod slot;

#[cfg(feature = "camera")]
pub use camera::{CameraError, CameraPlugin, list_cameras};
pub use camera_config::{CameraConfig, WireFormat};
pub use folder::{FolderConfig, FolderError, FolderPlugin, frame_paths};
pub use slot::NewestSlot;
