//! After the pre-grasp adjustment: grasp, lift, hold, and (when asked) carry the object to a
//! known place and let go (paper §IV.E, Fig. 4). The decisions are plain functions of the
//! phase, the arm's pose, the fingers' estimated pressure and the palm's contact state: the
//! hold loop tightens the fingers one step at a time while the palm has lost contact, and
//! stops once contact is back.

use serde::{Deserialize, Serialize};
use tacpalm_core::{ContactStatus, FingerState, GripCommand, Pose};

use crate::{MAX_TRAVEL_MM, StrategyError, check_positive, check_range};

/// How the trial's grasp is done, as written in a scene file (`strategy: (grasp: (…))`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GraspConfig {
    /// Chamber pressure the fingers close to, kPa (gentle; the hold loop raises it). The
    /// default, 25 kPa, is where the unloaded fingertips of the default fingers just reach the
    /// palm's rim: any object as wide as the palm is touched, with little force. After the
    /// pose adjustment it is the *least* pressure: a narrower object whose width the strategy
    /// measured gets the pressure that reaches it (`reach.rs`).
    pub pressure_kpa: f64,
    /// Height of the surface the object stands on (the table or fixture top), robot base
    /// frame z, mm, as the scene states it; in [−2000, 2000]. With it, a curved top's width
    /// comes from the touch height above it, and its grasp pressure from that width. Absent:
    /// curved tops close at `pressure_kpa`, as before grip reach (edged tops always use the
    /// width their tapping measured).
    pub support_z_mm: Option<f64>,
    /// How far inside the object's measured half width the unloaded nominal fingertips are
    /// set to close, mm; in [0, 50]. The default, 8 mm, is what the fingers may lose of it
    /// and still press: a finger whose pump flow is 15 % below nominal (the paper notes
    /// pressure differences across the fingers) lags the estimated pressure by about 4 kPa
    /// at 40 kPa, and a leaky seal loses 1–2 kPa over a 5 s hold — about 6 mm at 1 mm/kPa —
    /// leaving 2 mm of press.
    pub reach_margin_mm: f64,
    /// Wait after the pressure is reached before lifting, s; in [0, 3600].
    pub settle_s: f64,
    /// Lift after grasping, mm.
    pub lift_mm: f64,
    /// Speed of the lift, the carry and the set-down, mm/s.
    pub speed_mm_s: f64,
    /// Hold the lifted object this long, s (paper: 5).
    pub hold_s: f64,
    /// Tighten while the palm has lost contact (loss-of-contact control).
    pub loss_control: bool,
    /// Wait at least this long between two tightening steps, s.
    pub step_interval_s: f64,
    /// Carry the object to a place and release it there; absent: the trial ends after the hold.
    pub place: Option<PlaceConfig>,
}

impl Default for GraspConfig {
    fn default() -> Self {
        Self {
            pressure_kpa: 25.0,
            support_z_mm: None,
            reach_margin_mm: 8.0,
            settle_s: 0.3,
            lift_mm: 30.0,
            speed_mm_s: 20.0,
            hold_s: 5.0,
            loss_control: true,
            step_interval_s: 0.2,
            place: None,
        }
    }
}

/// Where the object goes: the fixture it stands on and the one it goes to are a known
/// offset apart (paper §V.E), at the same height.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlaceConfig {
    /// Offset of the target fixture from the one the object stands on, robot base x, mm; in
    /// [−2000, 2000].
    pub dx_mm: f64,
    /// Offset, robot base y, mm; in [−2000, 2000].
    pub dy_mm: f64,
}

impl GraspConfig {
    /// Checks the settings.
    pub fn validate(&self) -> Result<(), StrategyError> {
        check_positive(&[
            ("grasp.pressure_kpa", self.pressure_kpa),
            ("grasp.lift_mm", self.lift_mm),
            ("grasp.speed_mm_s", self.speed_mm_s),
            ("grasp.hold_s", self.hold_s),
            ("grasp.step_interval_s", self.step_interval_s),
        ])?;
        check_range(
            &[("grasp.settle_s", self.settle_s)],
            0.0,
            3600.0,
            "finite and in [0, 3600] s",
        )?;
        check_range(
            &[("grasp.reach_margin_mm", self.reach_margin_mm)],
            0.0,
            50.0,
            "finite and in [0, 50] mm",
        )?;
        if let Some(z) = self.support_z_mm {
            check_range(
                &[("grasp.support_z_mm", z)],
                -MAX_TRAVEL_MM,
                MAX_TRAVEL_MM,
                "finite and in [-2000, 2000] mm",
            )?;
        }
        if let Some(place) = &self.place {
            check_range(
                &[
                    ("grasp.place.dx_mm", place.dx_mm),
                    ("grasp.place.dy_mm", place.dy_mm),
                ],
                -MAX_TRAVEL_MM,
                MAX_TRAVEL_MM,
                "finite and in [-2000, 2000] mm",
            )?;
        }
        Ok(())
    }
}

/// What the grasp asks for this frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum GraspAction {
    /// Nothing new.
    Wait,
    /// A command to the fingers.
    Grip(GripCommand),
    /// Move the arm to this pose (robot base frame).
    MoveTo(Pose),
}

/// The hold loop's decision: tighten one step while the palm has lost contact, the fingers
/// have reached their last target and the last step is at least `step_interval_s` old.
pub fn should_tighten(
    contact: ContactStatus,
    fingers: &FingerState,
    since_last_step_s: f64,
    step_interval_s: f64,
    tolerance_kpa: f64,
) -> bool {
    contact == ContactStatus::Lost
        && fingers.at_target(tolerance_kpa)
        && since_last_step_s >= step_interval_s
}

/// The poses of the carry (robot base frame): up to the lifted height, across by the place
/// offset, down to the height the object was grasped at.
pub fn carry_waypoints(grasp: &Pose, lifted_z: f64, place: &PlaceConfig) -> [Pose; 2] {
    let across = Pose {
        x: grasp.x + place.dx_mm,
        y: grasp.y + place.dy_mm,
        z: lifted_z,
        yaw: grasp.yaw,
    };
    [
        across,
        Pose {
            z: grasp.z,
            ..across
        },
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fingers(pressure: f64, target: f64) -> FingerState {
        FingerState {
            count: 2,
            pressure_kpa: pressure,
            target_kpa: target,
        }
    }

    #[test]
    fn tightens_only_while_lost_once_the_last_step_has_settled() {
        let ok = fingers(35.0, 35.0);
        assert!(should_tighten(ContactStatus::Lost, &ok, 0.3, 0.2, 0.5));
        assert!(!should_tighten(ContactStatus::Touching, &ok, 0.3, 0.2, 0.5));
        assert!(!should_tighten(
            ContactStatus::Lost,
            &fingers(33.0, 38.0),
            0.3,
            0.2,
            0.5
        ));
        assert!(!should_tighten(ContactStatus::Lost, &ok, 0.1, 0.2, 0.5));
    }

    #[test]
    fn the_carry_keeps_yaw_and_sets_down_at_the_grasp_height() {
        let grasp = Pose::new(300.0, 10.0, -60.0, 25.0);
        let [across, down] = carry_waypoints(
            &grasp,
            -30.0,
            &PlaceConfig {
                dx_mm: 0.0,
                dy_mm: -80.0,
            },
        );
        assert_eq!(across, Pose::new(300.0, -70.0, -30.0, 25.0));
        assert_eq!(down, Pose::new(300.0, -70.0, -60.0, 25.0));
    }

    #[test]
    fn grasp_settings_are_checked() {
        assert_eq!(GraspConfig::default().validate(), Ok(()));
        for (config, name) in [
            (
                GraspConfig {
                    settle_s: f64::NAN,
                    ..GraspConfig::default()
                },
                "grasp.settle_s",
            ),
            (
                GraspConfig {
                    place: Some(PlaceConfig {
                        dx_mm: 1e308,
                        dy_mm: 0.0,
                    }),
                    ..GraspConfig::default()
                },
                "grasp.place.dx_mm",
            ),
            (
                GraspConfig {
                    lift_mm: -1.0,
                    ..GraspConfig::default()
                },
                "grasp.lift_mm",
            ),
            (
                GraspConfig {
                    support_z_mm: Some(f64::INFINITY),
                    ..GraspConfig::default()
                },
                "grasp.support_z_mm",
            ),
            (
                GraspConfig {
                    reach_margin_mm: -1.0,
                    ..GraspConfig::default()
                },
                "grasp.reach_margin_mm",
            ),
        ] {
            let e = config.validate().unwrap_err().to_string();
            assert!(e.contains(name), "{name}: {e}");
        }
    }
}
