//! A kinematic 4-axis arm (x, y, z, yaw) with the MG400's workspace and speed limits.

use serde::{Deserialize, Serialize};
use tacpalm_core::Pose;

use crate::check::{self, BadSetting};

/// Largest reach and height magnitude a scene may give the arm, mm: 2 m, several times the
/// MG400's (reach 440 mm).
pub const MAX_WORKSPACE_MM: f64 = 2000.0;
/// Fastest linear speed a scene may give the arm, mm/s (an industrial arm's tool speed).
pub const MAX_SPEED_MM_S: f64 = 2000.0;
/// Fastest yaw rate a scene may give the arm, degrees/s (10 turns a second).
pub const MAX_YAW_RATE_DEG_S: f64 = 3600.0;

/// Workspace and speed limits of the simulated arm, robot base frame. Defaults approximate
/// the Dobot MG400's published working range (reach 440 mm) and a conservative linear speed.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ArmLimits {
    /// Smallest horizontal distance of the tool from the base axis, mm; in [0, 2000].
    pub min_reach_mm: f64,
    /// Largest horizontal distance of the tool from the base axis, mm; above `min_reach_mm`,
    /// at most 2000.
    pub max_reach_mm: f64,
    /// Lowest tool height, mm; in [−2000, 2000].
    pub z_min_mm: f64,
    /// Highest tool height, mm; above `z_min_mm`, at most 2000.
    pub z_max_mm: f64,
    /// Fastest linear speed, mm/s; in (0, 2000].
    pub max_speed_mm_s: f64,
    /// Fastest yaw rate, degrees/s; in (0, 3600].
    pub max_yaw_rate_deg_s: f64,
}

impl Default for ArmLimits {
    fn default() -> Self {
        Self {
            min_reach_mm: 170.0,
            max_reach_mm: 440.0,
            z_min_mm: -150.0,
            z_max_mm: 160.0,
            max_speed_mm_s: 300.0,
            max_yaw_rate_deg_s: 180.0,
        }
    }
}

impl ArmLimits {
    /// Checks every limit is finite and within the ranges on its field; the error names the
    /// field (`max_speed_mm_s`).
    pub fn validate(&self) -> Result<(), BadSetting> {
        let w = MAX_WORKSPACE_MM;
        check::closed("min_reach_mm", self.min_reach_mm, 0.0, w, "mm")?;
        check::above(
            "max_reach_mm",
            self.max_reach_mm,
            self.min_reach_mm,
            w,
            "mm",
        )?;
        check::closed("z_min_mm", self.z_min_mm, -w, w, "mm")?;
        check::above("z_max_mm", self.z_max_mm, self.z_min_mm, w, "mm")?;
        check::above(
            "max_speed_mm_s",
            self.max_speed_mm_s,
            0.0,
            MAX_SPEED_MM_S,
            "mm/s",
        )?;
        check::above(
            "max_yaw_rate_deg_s",
            self.max_yaw_rate_deg_s,
            0.0,
            MAX_YAW_RATE_DEG_S,
            "degrees/s",
        )
    }

    /// The reach ring and height band, as the MG400's own check ([`mg400::Workspace`]) takes
    /// them: one envelope, one check, for the synthetic arm and the robot.
    pub fn workspace(&self) -> mg400::Workspace {
        mg400::Workspace {
            min_reach_mm: self.min_reach_mm,
            max_reach_mm: self.max_reach_mm,
            z_min_mm: self.z_min_mm,
            z_max_mm: self.z_max_mm,
        }
    }

    /// `Ok` if the pose lies in the workspace, else a sentence saying which limit it breaks.
    pub fn check(&self, p: &Pose) -> Result<(), String> {
        if !p.yaw.is_finite() {
            return Err(format!("target yaw {} degrees is not finite", p.yaw));
        }
        self.workspace()
            .check(p.x, p.y, p.z)
            .map_err(|e| e.to_string())
    }
}

/// Moves `from` towards `to` for `dt_s` seconds: a straight line at `speed_mm_s` (capped by the
/// limits) and yaw at the limit's rate. Returns the new pose and whether it arrived. A limit
/// or step that is NaN, negative or infinite, or a NaN or negative speed, counts as 0 (the
/// arm stands still) rather than a panic: [`ArmLimits::validate`] refuses such limits at load.
pub fn step_towards(
    from: Pose,
    to: Pose,
    speed_mm_s: f64,
    limits: &ArmLimits,
    dt_s: f64,
) -> (Pose, bool) {
    let rate = |v: f64| if v.is_finite() && v > 0.0 { v } else { 0.0 };
    let dt_s = rate(dt_s);
    let cap = rate(limits.max_speed_mm_s);
    let speed = if speed_mm_s.is_nan() {
        0.0
    } else {
        speed_mm_s.clamp(0.0, cap)
    };
    let (dx, dy, dz) = (to.x - from.x, to.y - from.y, to.z - from.z);
    let dist = (dx * dx + dy * dy + dz * dz).sqrt();
    let step = speed * dt_s;
    let (x, y, z, at_position) = if dist <= step || dist < 1e-9 {
        (to.x, to.y, to.z, true)
    } else {
        let k = step / dist;
        (from.x + k * dx, from.y + k * dy, from.z + k * dz, false)
    };
    let dyaw = to.yaw - from.yaw;
    let yaw_step = rate(limits.max_yaw_rate_deg_s) * dt_s;
    let (yaw, at_yaw) = if dyaw.abs() <= yaw_step {
        (to.yaw, true)
    } else {
        (from.yaw + yaw_step * dyaw.signum(), false)
    };
    (Pose { x, y, z, yaw }, at_position && at_yaw)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn moves_at_the_commanded_speed_and_arrives() {
        let l = ArmLimits::default();
        let a = Pose::new(300.0, 0.0, 0.0, 0.0);
        let b = Pose::new(300.0, 0.0, -10.0, 0.0);
        let (p, done) = step_towards(a, b, 5.0, &l, 0.1);
        assert!(!done);
        assert!((p.z + 0.5).abs() < 1e-12);
        let (p, done) = step_towards(p, b, 5.0, &l, 10.0);
        assert!(done);
        assert_eq!(p, b);
    }

    #[test]
    fn speed_is_capped_by_the_limits() {
        let l = ArmLimits::default();
        let (p, _) = step_towards(
            Pose::new(300.0, 0.0, 0.0, 0.0),
            Pose::new(300.0, 0.0, -100.0, 0.0),
            1e6,
            &l,
            0.1,
        );
        assert!((p.z + l.max_speed_mm_s * 0.1).abs() < 1e-9);
    }

    #[test]
    fn bad_limits_or_speeds_stand_still_instead_of_panicking() {
        let (a, b) = (
            Pose::new(300.0, 0.0, 0.0, 0.0),
            Pose::new(300.0, 0.0, -10.0, 30.0),
        );
        for max_speed_mm_s in [-10.0, f64::NAN, f64::INFINITY] {
            let l = ArmLimits {
                max_speed_mm_s,
                max_yaw_rate_deg_s: f64::NAN,
                ..ArmLimits::default()
            };
            let (p, done) = step_towards(a, b, 5.0, &l, 0.1);
            assert_eq!((p, done), (a, false), "{max_speed_mm_s}");
        }
        let l = ArmLimits::default();
        for speed in [f64::NAN, -5.0] {
            assert_eq!(step_towards(a, b, speed, &l, 0.1).0.z, 0.0);
        }
    }

    #[test]
    fn limits_are_validated() {
        assert!(ArmLimits::default().validate().is_ok());
        for (limits, field) in [
            (
                ArmLimits {
                    max_speed_mm_s: -10.0,
                    ..ArmLimits::default()
                },
                "max_speed_mm_s",
            ),
            (
                ArmLimits {
                    max_speed_mm_s: f64::NAN,
                    ..ArmLimits::default()
                },
                "max_speed_mm_s",
            ),
            (
                ArmLimits {
                    max_reach_mm: 100.0,
                    ..ArmLimits::default()
                },
                "max_reach_mm",
            ),
            (
                ArmLimits {
                    z_min_mm: f64::NEG_INFINITY,
                    ..ArmLimits::default()
                },
                "z_min_mm",
            ),
            (
                ArmLimits {
                    max_yaw_rate_deg_s: 0.0,
                    ..ArmLimits::default()
                },
                "max_yaw_rate_deg_s",
            ),
        ] {
            let e = limits.validate().unwrap_err();
            assert_eq!(e.field, field, "{e}");
        }
    }

    #[test]
    fn workspace_is_checked() {
        let l = ArmLimits::default();
        assert!(l.check(&Pose::new(300.0, 0.0, 0.0, 0.0)).is_ok());
        assert!(
            l.check(&Pose::new(600.0, 0.0, 0.0, 0.0))
                .unwrap_err()
                .contains("600.0 mm from the base axis")
        );
        assert!(
            l.check(&Pose::new(300.0, 0.0, -500.0, 0.0))
                .unwrap_err()
                .contains("height")
        );
        assert!(l.check(&Pose::new(f64::NAN, 0.0, 0.0, 0.0)).is_err());
        assert!(l.check(&Pose::new(300.0, 0.0, 0.0, f64::INFINITY)).is_err());
    }
}
