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
    /// Width, pixels; in [16, [`MAX_SIDE_PX`]].
    pub width: u32,
    /// Height, pixels; in [16, [`MAX_SIDE_PX`]].
    pub height: u32,
    /// Wire format.
    pub format: WireFormat,
    /// Frames per second to ask for; in [1, [`MAX_FPS`]].
    pub fps: u32,
    /// Manual exposure (device units); absent: the camera's automatic exposure.
    #[serde(default)]
    pub exposure: Option<i64>,
}

/// Largest frame side asked of the camera, pixels (a 4K camera's 3840 fits).
pub const MAX_SIDE_PX: u32 = 4096;
/// Highest frame rate asked of the camera, frames per second.
pub const MAX_FPS: u32 = 1000;

impl CameraConfig {
    /// Checks the frame size and rate; the error names the field and its range.
    pub fn validate(&self) -> Result<(), String> {
        for (field, value) in [("width", self.width), ("height", self.height)] {
            if !(16..=MAX_SIDE_PX).contains(&value) {
                return Err(format!(
                    "{field} must be in [16, {MAX_SIDE_PX}] pixels (got {value})"
                ));
            }
        }
        if !(1..=MAX_FPS).contains(&self.fps) {
            return Err(format!(
                "fps must be in [1, {MAX_FPS}] frames/s (got {})",
                self.fps
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes_and_rates_are_checked() {
        let ok = CameraConfig {
            device: 0,
            width: 640,
            height: 480,
            format: WireFormat::Mjpeg,
            fps: 30,
            exposure: None,
        };
        assert_eq!(ok.validate(), Ok(()));
        let wide = CameraConfig {
            width: 4_294_967_295,
            ..ok
        };
        assert!(wide.validate().unwrap_err().starts_with("width must be"));
        let still = CameraConfig { fps: 0, ..ok };
        assert!(still.validate().unwrap_err().starts_with("fps must be"));
    }
}
