//! Where the MG400's tool may be sent: its published working range.

use serde::{Deserialize, Serialize};

/// The reachable region, robot base frame (mm): a ring around the base axis and a height band.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Workspace {
    /// Nearest reach from the base axis, mm.
    pub min_reach_mm: f64,
    /// Farthest reach, mm.
    pub max_reach_mm: f64,
    /// Lowest z, mm.
    pub z_min_mm: f64,
    /// Highest z, mm.
    pub z_max_mm: f64,
}

impl Default for Workspace {
    /// The MG400's published range.
    fn default() -> Self {
        Self {
            min_reach_mm: 170.0,
            max_reach_mm: 440.0,
            z_min_mm: -150.0,
            z_max_mm: 160.0,
        }
    }
}

/// How a target leaves the workspace.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum OutOfReach {
    /// Not a finite point.
    #[error("target ({0}, {1}, {2}) is not finite")]
    NotFinite(f64, f64, f64),
    /// Too near or too far from the base axis.
    #[error(
        "target ({x:.1}, {y:.1}) mm is {reach:.1} mm from the base axis, outside the workspace's {min:.0}–{max:.0} mm"
    )]
    Reach {
        /// x, mm.
        x: f64,
        /// y, mm.
        y: f64,
        /// Its distance from the base axis, mm.
        reach: f64,
        /// The nearest allowed, mm.
        min: f64,
        /// The farthest allowed, mm.
        max: f64,
    },
    /// Too low or too high.
    #[error("target height {z:.1} mm is outside the workspace's {min:.0}–{max:.0} mm")]
    Height {
        /// z, mm.
        z: f64,
        /// The lowest allowed, mm.
        min: f64,
        /// The highest allowed, mm.
        max: f64,
    },
}

impl Workspace {
    /// `Err` saying how `(x, y, z)` (mm) lies outside.
    pub fn check(&self, x: f64, y: f64, z: f64) -> Result<(), OutOfReach> {
        if !(x.is_finite() && y.is_finite() && z.is_finite()) {
            return Err(OutOfReach::NotFinite(x, y, z));
        }
        let reach = x.hypot(y);
        if !(self.min_reach_mm..=self.max_reach_mm).contains(&reach) {
            return Err(OutOfReach::Reach {
                x,
                y,
                reach,
                min: self.min_reach_mm,
                max: self.max_reach_mm,
            });
        }
        if !(self.z_min_mm..=self.z_max_mm).contains(&z) {
            return Err(OutOfReach::Height {
                z,
                min: self.z_min_mm,
                max: self.z_max_mm,
            });
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reach_and_height_are_checked_and_named() {
        let w = Workspace::default();
        assert!(w.check(300.0, 0.0, 0.0).is_ok());
        assert!(
            w.check(500.0, 0.0, 0.0)
                .unwrap_err()
                .to_string()
                .contains("500.0 mm")
        );
        assert!(matches!(
            w.check(300.0, 0.0, -200.0),
            Err(OutOfReach::Height { .. })
        ));
        assert!(matches!(
            w.check(f64::NAN, 0.0, 0.0),
            Err(OutOfReach::NotFinite(..))
        ));
    }
}
