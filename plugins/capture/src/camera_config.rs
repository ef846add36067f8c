//! The camera's settings, as written in a scene file (read in every build; only a build with the
//! `camera` feature can open the device).

use serde::{Deserialize, Serialize};

/// The camera's pixel format on the wire.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum WireFormat {
    /// Motion JPEG (most USB cameras at higher resolutions).
    Mjpeg,
    /// YUYV 4:2:2.
    Yuyv,
    /// 8-bit grey.
    Gray,
}

/// The camera, as written in a scene file.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraConfig {
    /// Device index (0: /dev/video0).
    pub device: u32,
    /// Width, pixels.
    pub width: u32,
    /// Height, pixels.
    pub height: u32,
    /// Wire format.
    pub format: WireFormat,
    /// Frames per second to ask for.
    pub fps: u32,
    /// Manual exposure (device units); absent: the camera's automatic exposure.
    #[serde(default)]
    pub exposure: Option<i64>,
}
