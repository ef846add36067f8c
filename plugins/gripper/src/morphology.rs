//! Finger morphologies (paper appendix II): the palm's rigid base has rectangular slots 60°
//! apart around its side; a morphology is the set of slots its fingers take, and the axis
//! they squeeze along. Every layout is symmetric about its closing axis, so the strategy's
//! alignment (the closing axis across the object) is the same code for all of them.

use crate::GripperError;

/// Angle between neighbouring slots on the palm's base, degrees.
pub const SLOT_PITCH_DEG: f64 = 60.0;

/// The first slot, palm frame, degrees from the palm's x axis: the palm's +y side, where the
/// paper's two-finger gripper has a finger; the other slots lie a whole number of
/// [`SLOT_PITCH_DEG`] from it.
pub const FIRST_SLOT_DEG: f64 = 90.0;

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
    /// - 2 fingers: opposite each other on the palm's y axis (90°, 270°), the paper's gripper;
    /// - 3 fingers: one on +y, two on the far side 120° from it (90°, 210°, 330°);
    /// - 4 fingers: two each side of the palm's x axis, 30° off it (30°, 150°, 210°, 330°).
    pub fn slots_deg(&self) -> Vec<f64> {
        let offsets: &[f64] = match self.fingers {
            2 => &[0.0, 3.0],
            3 => &[0.0, 2.0, 4.0],
            _ => &[-1.0, 1.0, 2.0, 4.0],
        };
        offsets
            .iter()
            .map(|k| (FIRST_SLOT_DEG + k * SLOT_PITCH_DEG).rem_euclid(360.0))
            .collect()
    }

    /// The axis the fingers squeeze along, palm frame, degrees from the palm's x axis: the
    /// strategy turns the palm so that it lies across the object. Two and three fingers
    /// squeeze along the palm's y axis (90°: the finger on +y against the far side's); four
    /// along its x axis (0°): each of them is 30° off x but 60° off y, so a squeeze along y
    /// would meet the object with the fingers' sides and reach past a long object's ends.
    pub fn closing_axis_deg(&self) -> f64 {
        match self.fingers {
            2 | 3 => 90.0,
            _ => 0.0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The layout's largest angle between a finger's line and `axis`, degrees, if the layout
    /// is symmetric about `axis`.
    fn widest_off(slots: &[f64], axis: f64) -> Option<f64> {
        let mirrored = |s: f64| {
            let m = (2.0 * axis - s).rem_euclid(360.0);
            slots.iter().any(|t| (t - m).abs() < 1e-9)
        };
        let off = |s: f64| {
            let d = (s - axis).rem_euclid(180.0);
            d.min(180.0 - d)
        };
        slots
            .iter()
            .all(|&s| mirrored(s))
            .then(|| slots.iter().map(|&s| off(s)).fold(0.0, f64::max))
    }

    #[test]
    fn layouts_use_base_slots_and_squeeze_along_their_most_aligned_symmetry_axis() {
        for n in 2..=4 {
            let morphology = Morphology::new(n).unwrap();
            let (slots, axis) = (morphology.slots_deg(), morphology.closing_axis_deg());
            assert_eq!(slots.len(), usize::from(n));
            for s in &slots {
                let k = (s - FIRST_SLOT_DEG) / SLOT_PITCH_DEG;
                assert!((k - k.round()).abs() < 1e-12, "{s} is not a slot");
            }
            let chosen = widest_off(&slots, axis)
                .unwrap_or_else(|| panic!("{n} fingers: not symmetric about {axis}°"));
            // No other axis the layout is symmetric about has its fingers closer to it.
            for other in (0..12).map(|k| f64::from(k) * 15.0) {
                if let Some(off) = widest_off(&slots, other) {
                    assert!(chosen <= off, "{n} fingers: {other}° beats {axis}°");
                }
            }
        }
        assert_eq!(Morphology::new(4).unwrap().closing_axis_deg(), 0.0);
    }

    #[test]
    fn other_counts_are_refused_with_the_valid_ones() {
        for n in [0, 1, 5, 6] {
            let e = Morphology::new(n).unwrap_err().to_string();
            assert!(e.contains("2, 3 or 4"), "{e}");
        }
    }
}
