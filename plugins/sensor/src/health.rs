//! Is the sensor fit to use? Checks as plain functions: no new frame for too long (a stalled
//! or unplugged camera); new frames that never change (a frozen one: a real sensor's noise
//! always changes some pixel from one frame to the next); and, on the first processed frame,
//! too few pins showing (a worn skin, whose late contact detection would let the palm press
//! deeper than the indentation rule allows).

use image::GrayImage;
use serde::{Deserialize, Serialize};

/// The limits, as written in a scene file (`sensor: (health: (…))`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct HealthLimits {
    /// No new frame for longer than this (application time) is a fault, ms, in
    /// (0, [`MAX_STALL_MS`]]; absent: unchecked.
    pub stall_ms: Option<f64>,
    /// This many new frames in a row, each identical to the one before, is a fault, in
    /// [1, [`MAX_FROZEN_FRAMES`]]; absent: unchecked.
    pub frozen_frames: Option<u32>,
    /// Fewer pins than this in the first processed frame is a fault (the paper's skin has 127;
    /// the default allows ~10 % lost); absent: unchecked. The first frame must show the free
    /// skin (a palm pressed into something merges pins): turn it off for a run that starts
    /// pressed in. Set it for a sensor with another pin count or a crop that cuts pins off;
    /// at most [`MAX_MIN_PINS`].
    pub min_pins: Option<u32>,
}

/// Longest stall limit, ms: an hour (a limit past it is no check).
pub const MAX_STALL_MS: f64 = 3_600_000.0;
/// Most identical frames in a row the frozen-camera check may wait for: an hour at 30 fps.
pub const MAX_FROZEN_FRAMES: u32 = 108_000;
/// Largest `min_pins`: more pins than any TacTip has (the synthetic skin's 30 rings are 2791).
pub const MAX_MIN_PINS: u32 = 10_000;

/// A health limit out of its range.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("health.{field} must be {rule} (got {got})")]
pub struct BadLimit {
    /// The limit's field (`stall_ms`).
    pub field: &'static str,
    /// The allowed values, with the unit.
    pub rule: String,
    /// The value given.
    pub got: String,
}

impl HealthLimits {
    /// Checks each limit that is set lies in the range on its field.
    pub fn validate(&self) -> Result<(), BadLimit> {
        if let Some(ms) = self.stall_ms
            && !(ms.is_finite() && ms > 0.0 && ms <= MAX_STALL_MS)
        {
            return Err(BadLimit {
                field: "stall_ms",
                rule: format!("finite and in (0, {MAX_STALL_MS}] ms, or absent"),
                got: format!("{ms:?}"),
            });
        }
        let count = |field: &'static str, v: Option<u32>, lo: u32, hi: u32| match v {
            Some(n) if !(lo..=hi).contains(&n) => Err(BadLimit {
                field,
                rule: format!("in [{lo}, {hi}], or absent"),
                got: n.to_string(),
            }),
            _ => Ok(()),
        };
        count("frozen_frames", self.frozen_frames, 1, MAX_FROZEN_FRAMES)?;
        count("min_pins", self.min_pins, 0, MAX_MIN_PINS)
    }
}

impl Default for HealthLimits {
    fn default() -> Self {
        Self {
            stall_ms: Some(500.0),
            frozen_frames: Some(10),
            min_pins: Some(115),
        }
    }
}

/// Pins showing in a processed (thresholded) frame: white blobs (4-connected pixels ≥ 128) of
/// 2 pixels up to 1 % of the frame; larger white areas (the corners outside the skin's disc)
/// are not pins.
pub fn count_pins(processed: &GrayImage) -> u32 {
    let max_px = (processed.width() as usize * processed.height() as usize / 100).max(2);
    let pins = crate::blobs::blobs(processed, |v| v >= 128)
        .into_iter()
        .filter(|b| (2..=max_px).contains(&b.pixels))
        .count();
    u32::try_from(pins).unwrap_or(u32::MAX)
}

/// The skin check of the first processed frame: `Some(fault)` when fewer pins show than
/// `limits.min_pins`.
pub fn check_skin(limits: &HealthLimits, processed: &GrayImage) -> Option<SkinFault> {
    let min = limits.min_pins?;
    let seen = count_pins(processed);
    (seen < min).then_some(SkinFault { seen, min })
}

/// Too few pins show.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SkinFault {
    /// Pins counted.
    pub seen: u32,
    /// The limit.
    pub min: u32,
}

impl std::fmt::Display for SkinFault {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "only {} pins show in the palm's first frame (at least {} expected): the skin is worn (contact would be felt late and the palm pressed too deep) or the crop cuts pins off; replace the skin, or set `sensor.health.min_pins` for this sensor",
            self.seen, self.min
        )
    }
}

/// What is wrong with the camera.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum CameraFault {
    /// No new frame for `for_ms` ms.
    Stalled {
        /// Time since the last new frame, ms.
        for_ms: f64,
    },
    /// The last `frames` new frames were identical to the one before each.
    Frozen {
        /// Identical frames in a row.
        frames: u32,
        /// Every pixel of the frame has the same value (no light, or the lens covered).
        blank: bool,
    },
}

impl std::fmt::Display for CameraFault {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            CameraFault::Stalled { for_ms } => write!(
                f,
                "no new palm frame for {for_ms:.0} ms: the camera stalled or was unplugged; check its cable and `tacpalm doctor`"
            ),
            CameraFault::Frozen {
                blank: true,
                frames,
            } => write!(
                f,
                "the palm camera's last {frames} frames are blank (one grey level throughout): the skin's LEDs are off or the lens is covered; check the LED supply"
            ),
            CameraFault::Frozen {
                blank: false,
                frames,
            } => write!(
                f,
                "the palm camera's last {frames} frames are pixel-identical: the camera is frozen (its driver repeats one frame); restart it"
            ),
        }
    }
}

/// Watches the raw frames; keeps a copy of the last one (no allocation once sized).
#[derive(Debug, Clone)]
pub struct CameraHealth {
    limits: HealthLimits,
    last_sequence: Option<u64>,
    last_new_s: Option<f64>,
    previous: GrayImage,
    identical: u32,
    tripped: bool,
}

impl CameraHealth {
    /// A watcher with these limits.
    pub fn new(limits: HealthLimits) -> Self {
        Self {
            limits,
            last_sequence: None,
            last_new_s: None,
            previous: GrayImage::new(0, 0),
            identical: 0,
            tripped: false,
        }
    }

    /// Looks at the palm's frame (`sequence`, `image`) at application time `now_s`, s; the
    /// first fault found, once (later calls say nothing more).
    pub fn check(&mut self, sequence: u64, image: &GrayImage, now_s: f64) -> Option<CameraFault> {
        if self.tripped {
            return None;
        }
        let fault = if self.last_sequence == Some(sequence) {
            let since = self.last_new_s.map_or(0.0, |t| (now_s - t) * 1000.0);
            self.limits
                .stall_ms
                .filter(|limit| since > *limit)
                .map(|_| CameraFault::Stalled { for_ms: since })
        } else {
            self.last_sequence = Some(sequence);
            self.last_new_s = Some(now_s);
            let same = !image.is_empty() && *image == self.previous;
            self.identical = if same { self.identical + 1 } else { 0 };
            if !same {
                self.previous.clone_from(image);
            }
            self.limits
                .frozen_frames
                .filter(|limit| self.identical >= *limit)
                .map(|frames| CameraFault::Frozen {
                    frames,
                    blank: image.as_raw().windows(2).all(|p| p[0] == p[1]),
                })
        };
        self.tripped = fault.is_some();
        fault
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame(v: u8) -> GrayImage {
        GrayImage::from_pixel(8, 8, image::Luma([v]))
    }

    #[test]
    fn a_stall_trips_past_its_limit_once() {
        let mut h = CameraHealth::new(HealthLimits::default());
        assert_eq!(h.check(1, &frame(1), 0.0), None);
        assert_eq!(h.check(1, &frame(1), 0.5), None, "exactly at the limit");
        let f = h.check(1, &frame(1), 0.6).expect("stalled");
        assert!(matches!(f, CameraFault::Stalled { for_ms } if (for_ms - 600.0).abs() < 1e-6));
        assert_eq!(h.check(1, &frame(1), 0.7), None, "said once");
    }

    #[test]
    fn new_frames_that_never_change_are_a_frozen_camera() {
        let mut h = CameraHealth::new(HealthLimits {
            stall_ms: None,
            frozen_frames: Some(3),
            min_pins: None,
        });
        assert_eq!(h.check(1, &frame(5), 0.0), None);
        assert_eq!(h.check(2, &frame(6), 0.1), None, "a change resets");
        assert_eq!(h.check(3, &frame(6), 0.2), None);
        assert_eq!(h.check(4, &frame(6), 0.3), None);
        assert_eq!(
            h.check(5, &frame(6), 0.4),
            Some(CameraFault::Frozen {
                frames: 3,
                blank: true
            })
        );
        let mut h = CameraHealth::new(HealthLimits {
            stall_ms: None,
            frozen_frames: Some(1),
            min_pins: None,
        });
        let mut textured = frame(6);
        textured.put_pixel(1, 1, image::Luma([9]));
        assert_eq!(h.check(1, &textured, 0.0), None);
        let fault = h.check(2, &textured, 0.1).expect("frozen");
        assert_eq!(
            fault,
            CameraFault::Frozen {
                frames: 1,
                blank: false
            }
        );
        assert!(fault.to_string().contains("frozen"), "{fault}");
    }

    #[test]
    fn pins_are_counted_as_small_white_blobs() {
        let mut img = GrayImage::new(40, 40);
        // Three pins (2×2, 3×1, 1×2 pixels), a single-pixel speck, and a large white corner.
        for (x, y) in [
            (5, 5),
            (6, 5),
            (5, 6),
            (6, 6),
            (20, 8),
            (21, 8),
            (22, 8),
            (30, 30),
        ] {
            img.put_pixel(x, y, image::Luma([255]));
        }
        img.put_pixel(10, 20, image::Luma([255]));
        img.put_pixel(10, 21, image::Luma([200]));
        img.put_pixel(35, 2, image::Luma([255]));
        for y in 30..40 {
            for x in 0..10 {
                img.put_pixel(x, y, image::Luma([255]));
            }
        }
        assert_eq!(count_pins(&img), 3);
        let limits = HealthLimits {
            min_pins: Some(4),
            ..HealthLimits::default()
        };
        let fault = check_skin(&limits, &img).expect("too few");
        assert_eq!((fault.seen, fault.min), (3, 4));
        assert!(fault.to_string().contains("min_pins"));
        assert_eq!(
            check_skin(
                &HealthLimits {
                    min_pins: Some(3),
                    ..limits
                },
                &img
            ),
            None
        );
    }

    #[test]
    fn unchecked_limits_never_trip() {
        let mut h = CameraHealth::new(HealthLimits {
            stall_ms: None,
            frozen_frames: None,
            min_pins: None,
        });
        for s in 0..50 {
            assert_eq!(h.check(s / 10, &frame(1), s as f64), None);
        }
    }
}
