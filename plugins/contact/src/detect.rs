//! The contact detectors and the indentation safety rule, as plain functions.

use serde::{Deserialize, Serialize};

/// An SSIM threshold, guaranteed to lie strictly between 0 and 1.
#[derive(Debug, Clone, Copy, PartialEq, PartialOrd, Serialize, Deserialize)]
#[serde(try_from = "f64", into = "f64")]
pub struct Threshold(f64);

impl Threshold {
    /// Validates `value` ∈ (0, 1).
    pub fn new(value: f64) -> Result<Self, ContactError> {
        if value > 0.0 && value < 1.0 {
            Ok(Self(value))
        } else {
            Err(ContactError::ThresholdOutOfRange(value))
        }
    }

    /// The value, in (0, 1).
    pub fn get(self) -> f64 {
        self.0
    }
}

impl TryFrom<f64> for Threshold {
    type Error = ContactError;
    fn try_from(value: f64) -> Result<Self, Self::Error> {
        Threshold::new(value)
    }
}

impl From<Threshold> for f64 {
    fn from(t: Threshold) -> f64 {
        t.0
    }
}

/// What can be wrong with contact settings.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ContactError {
    /// An SSIM threshold outside (0, 1).
    #[error(
        "SSIM threshold {0} is outside (0, 1); run `tacpalm calibrate contact` or give a value such as 0.6"
    )]
    ThresholdOutOfRange(f64),
    /// Touch-then-press would go past the indentation limit.
    #[error(
        "contact: pressing {press_mm} mm after touch is outside [0, {limit_mm}] mm, the indentation limit"
    )]
    PressTooDeep {
        /// The press travel asked for, mm.
        press_mm: f64,
        /// The indentation limit, mm.
        limit_mm: f64,
    },
    /// A setting that must be positive is not.
    #[error("contact setting `{name}` must be positive, got {value}")]
    NotPositive {
        /// The setting's name in the scene file.
        name: &'static str,
        /// What was given.
        value: f64,
    },
    /// A setting outside its physical range.
    #[error("contact.{name} must lie in {range}, got {value}{why}")]
    OutOfRange {
        /// The setting's name in the scene file (`touch_guard.latency_s`, …).
        name: &'static str,
        /// What was given.
        value: f64,
        /// The allowed range, with its unit (`(0, 5) mm`).
        range: &'static str,
        /// Why the range is what it is (empty, or starting with `: `).
        why: &'static str,
    },
}

/// Light contact: the frame differs enough from the undeformed reference.
pub fn is_contact(ssim: f64, threshold: Threshold) -> bool {
    ssim < threshold.get()
}

/// Loss of contact: after touching, the frame has become similar enough to the reference again.
pub fn is_loss_of_contact(ssim: f64, threshold: Threshold) -> bool {
    ssim > threshold.get()
}

/// The lowest palm height (robot base frame, mm) any command may ask for: never below the
/// configured floor, and never more than `max_indentation_mm` below the reference touch height
/// `touch_z_mm` (the first touch, or where contact was declared; the palm faces down, so
/// deeper is lower).
pub fn lowest_safe_z(floor_z_mm: f64, touch_z_mm: Option<f64>, max_indentation_mm: f64) -> f64 {
    match touch_z_mm {
        Some(z) => floor_z_mm.max(z - max_indentation_mm),
        None => floor_z_mm,
    }
}

/// The first-touch guard: a second stop for every descent, independent of the contact
/// threshold. The free skin's SSIM to its reference stays above its noise floor; the first
/// frame below it shows the skin touching something, however little. The indentation limit
/// then counts from there, whether or not SSIM ever crosses the (lower) contact threshold.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TouchGuard {
    /// SSIM below this ⇒ the skin touches something: the free skin's noise floor (a contact
    /// calibration's `touch_threshold`, mean − 6σ of free frames).
    pub threshold: Threshold,
    /// Deepest the skin can be indented while its SSIM still lies above `threshold`, mm. The
    /// skin first touched at most this far above the last frame that still looked free, so
    /// that frame's height plus this is the limit's reference: it bounds the true first touch
    /// from above whatever the frame rate or the frames lost.
    pub felt_within_mm: f64,
    /// Time from a command leaving the app to the arm acting on it, s (the synthetic arm acts
    /// in the frame it is given: 0). The descent stops short of the limit by the travel of one
    /// frame plus this.
    pub latency_s: f64,
}

impl TouchGuard {
    /// Checks the guard's own settings against the indentation limit `max_indentation_mm`.
    pub fn validate(&self, max_indentation_mm: f64) -> Result<(), ContactError> {
        if !(self.felt_within_mm >= 0.0 && self.felt_within_mm < max_indentation_mm) {
            return Err(ContactError::OutOfRange {
                name: "touch_guard.felt_within_mm",
                value: self.felt_within_mm,
                range: "[0, max_indentation_mm) mm",
                why: ": the touch must be felt before the limit",
            });
        }
        if !(0.0..=MAX_LATENCY_S).contains(&self.latency_s) {
            return Err(ContactError::OutOfRange {
                name: "touch_guard.latency_s",
                value: self.latency_s,
                range: "[0, 1] s",
                why: "",
            });
        }
        Ok(())
    }
}

/// The longest actuation latency the guard accepts, s: an arm slower than this to act on a
/// stop is not one to press a 5 mm skin with.
pub const MAX_LATENCY_S: f64 = 1.0;

/// The first touch of one descent, as the frames show it.
#[derive(Debug, Default, Clone, Copy, PartialEq)]
pub struct FirstTouch {
    /// Palm height of the newest frame that still looked free, robot base frame, mm.
    pub last_free_z_mm: Option<f64>,
    /// Palm height of the first frame below the noise floor, mm; `None` before the touch.
    pub touch_z_mm: Option<f64>,
    /// Lowest SSIM seen in this descent (for the guard's fault message).
    pub min_ssim: Option<f64>,
}

impl FirstTouch {
    /// Takes one new frame's SSIM, measured with the palm at height `z_mm`; `true` when this
    /// frame is the first touch. Call once per new frame only: a repeated SSIM with a pose
    /// that has moved on would place the free skin too low.
    pub fn observe(&mut self, ssim: f64, z_mm: f64, threshold: Threshold) -> bool {
        self.min_ssim = Some(self.min_ssim.map_or(ssim, |m| m.min(ssim)));
        if self.touch_z_mm.is_some() {
            return false;
        }
        if is_contact(ssim, threshold) {
            self.touch_z_mm = Some(z_mm);
            true
        } else {
            self.last_free_z_mm = Some(z_mm);
            false
        }
    }

    /// The limit's reference height, mm: the highest the skin can have first touched — the
    /// last free frame's height (or the touching frame's, when the descent began touching,
    /// whichever is higher) plus `felt_within_mm`. `None` before the touch.
    pub fn reference_z(&self, felt_within_mm: f64) -> Option<f64> {
        let touch = self.touch_z_mm?;
        Some(self.last_free_z_mm.unwrap_or(touch).max(touch) + felt_within_mm)
    }
}

/// The limit's reference height, mm: the higher — in a descent, the earlier — of the first
/// touch's reference and the height at which contact was declared.
pub fn limit_reference_z(touch_z_mm: Option<f64>, contact_z_mm: Option<f64>) -> Option<f64> {
    match (touch_z_mm, contact_z_mm) {
        (Some(a), Some(b)) => Some(a.max(b)),
        (a, b) => a.or(b),
    }
}

/// The depth limit now: the floor, or `max_indentation_mm` below the reference touch.
pub fn depth_limit(
    floor_z_mm: f64,
    touch_z_mm: Option<f64>,
    max_indentation_mm: f64,
) -> tacpalm_core::DepthLimit {
    tacpalm_core::DepthLimit {
        lowest_z_mm: lowest_safe_z(floor_z_mm, touch_z_mm, max_indentation_mm),
        touch_z_mm,
        max_indentation_mm,
    }
}

/// Where a descent stops short of the limit `lowest_z_mm`, mm: one frame's travel plus the
/// actuation latency's above it (`speed × (period + latency)`), so that a stop decided on
/// this frame takes hold before the palm passes the limit.
pub fn stop_short_z(lowest_z_mm: f64, speed_mm_s: f64, frame_period_s: f64, latency_s: f64) -> f64 {
    lowest_z_mm + speed_mm_s * (frame_period_s.max(0.0) + latency_s.max(0.0))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn thresholds_must_lie_inside_zero_one() {
        assert!(Threshold::new(0.6).is_ok());
        for bad in [0.0, 1.0, -0.2, 1.5, f64::NAN] {
            let e = Threshold::new(bad).unwrap_err().to_string();
            assert!(e.contains("outside (0, 1)"), "{e}");
        }
    }

    #[test]
    fn detectors_fire_on_the_right_side() {
        let t = Threshold::new(0.6).unwrap();
        assert!(is_contact(0.59, t));
        assert!(!is_contact(0.61, t));
        assert!(is_loss_of_contact(0.61, t));
        assert!(!is_loss_of_contact(0.59, t));
    }

    #[test]
    fn safety_rule_keeps_within_four_mm_of_contact_and_above_the_floor() {
        assert_eq!(lowest_safe_z(-90.0, None, 4.0), -90.0);
        assert_eq!(lowest_safe_z(-90.0, Some(-50.0), 4.0), -54.0);
        assert_eq!(lowest_safe_z(-90.0, Some(-88.0), 4.0), -90.0);
    }

    const FLOOR: f64 = 0.963;

    #[test]
    fn the_first_touch_is_the_first_frame_below_the_noise_floor() {
        let t = Threshold::new(FLOOR).unwrap();
        let mut touch = FirstTouch::default();
        assert_eq!(touch.reference_z(0.6), None);
        assert!(!touch.observe(0.98, -40.0, t));
        assert!(!touch.observe(0.975, -40.2, t));
        assert!(touch.observe(0.95, -40.4, t), "first below the floor");
        assert!(!touch.observe(0.90, -40.6, t), "only once");
        assert!(
            !touch.observe(0.99, -40.8, t),
            "a free-looking frame later changes nothing"
        );
        assert_eq!(touch.touch_z_mm, Some(-40.4));
        assert_eq!(touch.last_free_z_mm, Some(-40.2));
        assert_eq!(touch.min_ssim, Some(0.90));
        let reference = touch.reference_z(0.6).unwrap();
        assert!((reference - (-39.6)).abs() < 1e-12, "{reference}");
    }

    #[test]
    fn a_descent_that_starts_touching_counts_from_its_first_frame() {
        let t = Threshold::new(FLOOR).unwrap();
        let mut touch = FirstTouch::default();
        assert!(touch.observe(0.5, -45.0, t));
        assert_eq!(touch.reference_z(0.5), Some(-44.5));
    }

    /// The rule's promise, checked on a model of a descent: the skin first touches at `z0`
    /// and is felt once it is `felt` deep; frames come `step` mm apart (any frame rate, any
    /// frames lost). The limit never lets the skin go deeper than `max` past `z0`.
    #[test]
    fn the_limit_holds_whatever_the_travel_between_frames() {
        let t = Threshold::new(FLOOR).unwrap();
        let (z0, max, felt_within) = (-40.0, 4.0, 0.6);
        for step in [0.01, 0.1, 0.167, 0.5, 1.0, 1.7, 3.0] {
            for felt in [0.0, 0.2, 0.45, 0.6] {
                for start in [0.0, 0.3, 0.77] {
                    let mut touch = FirstTouch::default();
                    let mut z = z0 + 5.0 + start;
                    while touch.touch_z_mm.is_none() {
                        let depth = z0 - z;
                        touch.observe(if depth >= felt { 0.5 } else { 0.99 }, z, t);
                        z -= step;
                    }
                    let reference = limit_reference_z(touch.reference_z(felt_within), None);
                    let limit = depth_limit(-95.0, reference, max);
                    let deepest = z0 - limit.lowest_z_mm;
                    assert!(
                        deepest <= max + 1e-9,
                        "step {step} felt {felt}: the limit allows {deepest} mm"
                    );
                    // It gives away at most the guard's allowance and one frame's travel.
                    assert!(
                        deepest >= max - felt_within - step - 1e-9,
                        "step {step} felt {felt}: the limit is needlessly tight, {deepest} mm"
                    );
                }
            }
        }
    }

    #[test]
    fn the_reference_is_the_earlier_of_touch_and_contact() {
        assert_eq!(limit_reference_z(None, None), None);
        assert_eq!(limit_reference_z(Some(-40.0), None), Some(-40.0));
        assert_eq!(limit_reference_z(None, Some(-41.0)), Some(-41.0));
        assert_eq!(limit_reference_z(Some(-40.0), Some(-41.0)), Some(-40.0));
        assert_eq!(limit_reference_z(Some(-42.0), Some(-41.0)), Some(-41.0));
        let limit = depth_limit(-90.0, Some(-40.0), 4.0);
        assert_eq!(limit.lowest_z_mm, -44.0);
        assert_eq!(limit.touch_z_mm, Some(-40.0));
        assert_eq!(depth_limit(-90.0, None, 4.0).lowest_z_mm, -90.0);
    }

    #[test]
    fn the_descent_stops_one_frame_and_the_latency_short_of_the_limit() {
        let z = stop_short_z(-44.0, 5.0, 1.0 / 30.0, 0.1);
        assert!((z - (-44.0 + 5.0 * (1.0 / 30.0 + 0.1))).abs() < 1e-12);
        assert_eq!(stop_short_z(-44.0, 5.0, 0.0, 0.0), -44.0);
    }

    #[test]
    fn guard_settings_are_checked() {
        let guard = TouchGuard {
            threshold: Threshold::new(FLOOR).unwrap(),
            felt_within_mm: 0.6,
            latency_s: 0.0,
        };
        assert!(guard.validate(4.0).is_ok());
        for (felt, latency, field) in [
            (4.0, 0.0, "felt_within_mm"),
            (-0.1, 0.0, "felt_within_mm"),
            (f64::NAN, 0.0, "felt_within_mm"),
            (0.6, -0.01, "latency_s"),
            (0.6, f64::INFINITY, "latency_s"),
            (0.6, 2.0, "latency_s"),
        ] {
            let e = TouchGuard {
                felt_within_mm: felt,
                latency_s: latency,
                ..guard
            }
            .validate(4.0)
            .unwrap_err()
            .to_string();
            assert!(e.contains(field), "{e}");
        }
    }
}
