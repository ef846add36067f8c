//! Finger morphologies (paper appendix II): the palm's rigid base has rectangular slots 60°
//! apart around its side; a morphology is the set of slots its fingers take. Every layout is
//! symmetric about the closing axis, the palm frame's y axis (90°), so the strategy's
//! alignment (the closing axis across the object) is the same for all of them.

use crate::GripperError;

/// Angle between neighbouring slots on the palm's base, degrees.
pub const SLOT_PITCH_DEG: f64 = 60.0;

/// The axis every morphology squeezes along, palm frame, degrees from the palm's x axis.
pub const CLOSING_AXIS_DEG: f64 = 90.0;

/// A finger count that has a slot layout.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Morphology {
    fingers: u8,
}

impl Morphology {
    /// The morphology for `fingers` fingers (2, 3 or 4).
    pub fn new(fingers: u8) -> Result<Self, GripperError> {
        match fingers {
            2..=4 => Ok(Self { fingers }),
            _ => Err(GripperError::NoMorphology { fingers }),
        }
    }

    /// Number of fingers.
    pub fn fingers(&self) -> u8 {
        self.fingers
    }

    /// Slot angle of each finger, palm frame, degrees in [0, 360):
    /// - 2 fingers: opposite each other on the closing axis (90°, 270°), the paper's gripper;
    /// - 3 fingers: one on +y, two on the far side 120° from it (90°, 210°, 330°);
    /// - 4 fingers: two each side of the closing axis (30°, 150°, 210°, 330°).
    pub fn slots_deg(&self) -> Vec<f64> {
        let offsets: &[f64] = match self.fingers {
            2 => &[0.0, 3.0],
            3 => &[0.0, 2.0, 4.0],
            _ => &[-1.0, 1.0, 2.0, 4.0],
        };
        offsets
            .iter()
            .map(|k| (CLOSING_AXIS_DEG + k * SLOT_PITCH_DEG).rem_euclid(360.0))
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn layouts_use_base_slots_and_are_symmetric_about_the_closing_axis() {
        for n in 2..=4 {
            let slots = Morphology::new(n).unwrap().slots_deg();
            assert_eq!(slots.len(), usize::from(n));
            for s in &slots {
                let k = (s - CLOSING_AXIS_DEG) / SLOT_PITCH_DEG;
                assert!((k - k.round()).abs() < 1e-12, "{s} is not a slot");
                // Mirror about the closing axis is also in the layout.
                let mirror = (2.0 * CLOSING_AXIS_DEG - s).rem_euclid(360.0);
                assert!(
                    slots.iter().any(|t| (t - mirror).abs() < 1e-9),
                    "{n} fingers: {s} has no mirror"
                );
            }
        }
    }

    #[test]
    fn other_counts_are_refused_with_the_valid_ones() {
        for n in [0, 1, 5, 6] {
            let e = Morphology::new(n).unwrap_err().to_string();
            assert!(e.contains("2, 3 or 4"), "{e}");
        }
    }
}
