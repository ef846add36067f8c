//! Pre-grasp adjustment on curved tops (paper §IV.E, Fig. 5): the pose estimate at contact
//! is the palm's error — the offset of the top's centre from the palm centre and the yaw of
//! its long axis, palm frame — so the next palm pose is the current one moved by that offset
//! and turned by that yaw. Repeat until the estimate is inside the tolerance.
//!
//! Conventions (those of the perception crate's targets): the long axis of an ellipsoid or a
//! lateral cylinder lies along the feature's x axis, so at yaw 0 it lies along the palm's x
//! axis and a gripper closing along the palm's y axis closes across it; the servo turns the
//! long axis to lie across the gripper's closing axis (yaw 0 for two or three fingers, ±90°
//! for four, which squeeze along the palm's x axis). A lateral cylinder's
//! Y is its axis's signed distance from the palm centre across the axis (the paper's
//! protocol: the palm moves in the object's frame), so the palm moves by Y along the axis's
//! normal. A coordinate the class does not define (the sphere's yaw, the cylinder's X along
//! its axis) counts as no error.

use serde::{Deserialize, Serialize};
use tacpalm_core::{Pose, wrap_deg};

use crate::{StrategyError, check_positive, check_steps, touch::retouch};

/// Settings of the curved-top servo, as written in a scene file.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ServoConfig {
    /// Converged when the estimated offset is below this, mm (paper: 1; its tests used 0.5).
    pub tolerance_mm: f64,
    /// Converged when the estimated yaw is below this, degrees (paper: 1).
    pub tolerance_deg: f64,
    /// Adjustments allowed before the trial fails; in [0, 1000].
    pub max_adjustments: u32,
    /// How far the palm lifts off the object to move, mm.
    pub lift_mm: f64,
    /// At the adjustment limit, make the last correction and grasp there instead of failing
    /// (a grasp strategy would rather grasp at its best estimate than not at all).
    pub grasp_at_limit: bool,
}

impl Default for ServoConfig {
    fn default() -> Self {
        Self {
            tolerance_mm: 1.0,
            tolerance_deg: 1.0,
            max_adjustments: 5,
            lift_mm: 8.0,
            grasp_at_limit: false,
        }
    }
}

impl ServoConfig {
    /// Checks the settings.
    pub fn validate(&self) -> Result<(), StrategyError> {
        check_positive(&[
            ("tolerance_mm", self.tolerance_mm),
            ("tolerance_deg", self.tolerance_deg),
            ("lift_mm", self.lift_mm),
        ])?;
        check_steps("max_adjustments", self.max_adjustments, 0)
    }
}

/// A curved-top estimate: the top centre and long-axis yaw in the palm frame.
#[derive(Debug, Default, Clone, Copy, PartialEq)]
pub struct CurvedEstimate {
    /// X of the top centre, palm frame, mm (`None`: undefined for the class, as a lateral
    /// cylinder's along its axis).
    pub x_mm: Option<f64>,
    /// Y of the top centre, palm frame, mm; with `x_mm` undefined and a yaw, the long axis's
    /// signed distance from the palm centre across it (a lateral cylinder's).
    pub y_mm: Option<f64>,
    /// Yaw of the long axis relative to the palm's x axis, degrees, in [−90, 90).
    pub yaw_deg: Option<f64>,
}

impl CurvedEstimate {
    /// The estimated offset from the palm centre, mm.
    pub fn offset_mm(&self) -> f64 {
        let (dx, dy) = self.offset_in_palm_frame();
        dx.hypot(dy)
    }

    /// Where the palm centre should move, palm frame (x, y), mm: to the top centre, or for a
    /// long axis without X (a lateral cylinder) by Y along the axis's normal (−sin, cos of
    /// the yaw), onto the axis.
    pub fn offset_in_palm_frame(&self) -> (f64, f64) {
        let y = self.y_mm.unwrap_or(0.0);
        match (self.x_mm, self.yaw_deg) {
            (None, Some(yaw)) => {
                let (s, c) = yaw.to_radians().sin_cos();
                (-y * s, y * c)
            }
            (x, _) => (x.unwrap_or(0.0), y),
        }
    }

    /// The turn that puts the long axis across a closing axis at `closing_axis_deg` (palm
    /// frame), degrees in [−90, 90) (the long axis is an axis, period 180°); 0 without a yaw.
    pub fn yaw_turn_deg(&self, closing_axis_deg: f64) -> f64 {
        self.yaw_deg
            .map_or(0.0, |y| wrap_deg(y - (closing_axis_deg - 90.0), 180.0))
    }

    /// The palm pose that would put the palm centre over the top centre with the long axis
    /// across the closing axis at `closing_axis_deg` (palm frame), from the palm pose `arm`
    /// the estimate was made at (robot base frame; z unchanged).
    pub fn corrected(&self, arm: &Pose, closing_axis_deg: f64) -> Pose {
        let (dx, dy) = self.offset_in_palm_frame();
        let moved = arm.moved_in_palm_frame(dx, dy, 0.0);
        Pose {
            yaw: wrap_deg(arm.yaw + self.yaw_turn_deg(closing_axis_deg), 360.0),
            ..moved
        }
    }
}

/// What to do after a touch on a curved top.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ServoStep {
    /// The estimate is inside the tolerance: grasp here.
    Converged,
    /// Lift and move through these waypoints (robot base frame), touch again, estimate again.
    Adjust([Pose; 2]),
    /// The adjustment limit is reached (`grasp_at_limit`): make this last correction, touch
    /// and grasp there.
    Last([Pose; 2]),
}

/// The servo's decision for an estimate made at palm pose `arm`, after `adjustments` earlier
/// adjustments in this trial, for fingers that close along `axis` (palm frame, degrees from
/// the palm's x axis: the gripper's [`tacpalm_core::FingerLayout::closing_axis_deg`]).
pub fn servo_step(
    arm: &Pose,
    estimate: &CurvedEstimate,
    adjustments: u32,
    axis: f64,
    config: &ServoConfig,
) -> Result<ServoStep, StrategyError> {
    let (offset, yaw) = (estimate.offset_mm(), estimate.yaw_turn_deg(axis).abs());
    if offset < config.tolerance_mm && yaw < config.tolerance_deg {
        return Ok(ServoStep::Converged);
    }
    if adjustments >= config.max_adjustments && config.grasp_at_limit {
        return Ok(ServoStep::Last(retouch(
            arm,
            &estimate.corrected(arm, axis),
            config.lift_mm,
        )));
    }
    if adjustments >= config.max_adjustments {
        return Err(StrategyError::NotConverged {
            adjustments,
            offset_mm: offset,
            yaw_deg: yaw,
        });
    }
    Ok(ServoStep::Adjust(retouch(
        arm,
        &estimate.corrected(arm, axis),
        config.lift_mm,
    )))
}

#[cfg(test)]
mod tests {
    use super::*;
    use tacpalm_core::DEFAULT_CLOSING_AXIS_DEG as AXIS;

    fn estimate(x: f64, y: f64, yaw: f64) -> CurvedEstimate {
        CurvedEstimate {
            x_mm: Some(x),
            y_mm: Some(y),
            yaw_deg: Some(yaw),
        }
    }

    #[test]
    fn a_small_estimate_is_converged() {
        let step = servo_step(
            &Pose::default(),
            &estimate(0.6, -0.5, 0.9),
            0,
            AXIS,
            &ServoConfig::default(),
        );
        assert_eq!(step, Ok(ServoStep::Converged));
    }

    #[test]
    fn the_correction_moves_by_the_offset_in_the_palm_frame_and_turns_by_the_yaw() {
        // Palm turned 90°: palm x is base y, palm y is base −x.
        let arm = Pose::new(250.0, 0.0, 30.0, 90.0);
        let Ok(ServoStep::Adjust([up, across])) = servo_step(
            &arm,
            &estimate(5.0, 2.0, -30.0),
            0,
            AXIS,
            &ServoConfig::default(),
        ) else {
            panic!("expected an adjustment");
        };
        assert_eq!(up.z, 38.0);
        assert!((across.x - 248.0).abs() < 1e-9 && (across.y - 5.0).abs() < 1e-9);
        assert!((across.yaw - 60.0).abs() < 1e-9);
        assert_eq!(across.z, 38.0);
    }

    #[test]
    fn a_long_axis_is_turned_across_the_closing_axis() {
        // Four fingers squeeze along the palm's x axis: the long axis goes to ±90°.
        let config = ServoConfig::default();
        let arm = Pose::new(250.0, 0.0, 30.0, 0.0);
        let Ok(ServoStep::Adjust([_, across])) =
            servo_step(&arm, &estimate(0.0, 0.0, 10.0), 0, 0.0, &config)
        else {
            panic!("expected an adjustment");
        };
        assert!((across.yaw + 80.0).abs() < 1e-9, "{across:?}");
        // An axis 0.5° off the palm's y axis, either side, is across x already.
        for yaw in [89.5, -89.5] {
            let step = servo_step(&arm, &estimate(0.2, 0.1, yaw), 0, 0.0, &config);
            assert_eq!(step, Ok(ServoStep::Converged), "{yaw}");
        }
        // With the default axis (the palm's y) the same estimate is 89.5° off.
        let step = servo_step(&arm, &estimate(0.2, 0.1, 89.5), 0, AXIS, &config);
        assert!(matches!(step, Ok(ServoStep::Adjust(_))), "{step:?}");
    }

    #[test]
    fn undefined_coordinates_count_as_no_error() {
        let sphere = CurvedEstimate {
            x_mm: Some(3.0),
            y_mm: Some(4.0),
            yaw_deg: None,
        };
        assert_eq!(sphere.offset_mm(), 5.0);
        assert_eq!(sphere.yaw_turn_deg(90.0), 0.0);
        assert_eq!(
            sphere.corrected(&Pose::new(0.0, 0.0, 0.0, 20.0), 90.0).yaw,
            20.0
        );
    }

    #[test]
    fn a_cylinder_is_approached_across_its_axis() {
        // Axis at 90° (along the palm's y), 4 mm away across it: the palm moves along its x
        // axis (the axis's normal points along −x), then turns by the yaw.
        let cylinder = CurvedEstimate {
            x_mm: None,
            y_mm: Some(4.0),
            yaw_deg: Some(90.0),
        };
        let (dx, dy) = cylinder.offset_in_palm_frame();
        assert!((dx + 4.0).abs() < 1e-9 && dy.abs() < 1e-9, "{dx} {dy}");
        assert_eq!(cylinder.offset_mm(), 4.0);
        let moved = cylinder.corrected(&Pose::new(250.0, 0.0, 30.0, 0.0), 90.0);
        assert!(
            (moved.x - 246.0).abs() < 1e-9 && moved.y.abs() < 1e-9,
            "{moved:?}"
        );
        // At yaw 0 the normal is the palm's y axis, as for a top centre.
        let level = CurvedEstimate {
            yaw_deg: Some(0.0),
            ..cylinder
        };
        assert_eq!(level.offset_in_palm_frame(), (0.0, 4.0));
    }

    #[test]
    fn gives_up_after_the_limit_with_the_last_error() {
        let config = ServoConfig {
            max_adjustments: 2,
            ..ServoConfig::default()
        };
        let err =
            servo_step(&Pose::default(), &estimate(3.0, 4.0, 0.0), 2, AXIS, &config).unwrap_err();
        assert!(
            matches!(err, StrategyError::NotConverged { adjustments: 2, offset_mm, .. } if offset_mm == 5.0)
        );
        assert!(err.to_string().contains("max_adjustments"));
    }

    #[test]
    fn at_the_limit_it_can_make_a_last_correction_instead_of_failing() {
        let config = ServoConfig {
            max_adjustments: 2,
            grasp_at_limit: true,
            ..ServoConfig::default()
        };
        let arm = Pose::new(300.0, 0.0, -40.0, 0.0);
        let step = servo_step(&arm, &estimate(3.0, 4.0, 0.0), 2, AXIS, &config).unwrap();
        let ServoStep::Last([_, across]) = step else {
            panic!("{step:?}")
        };
        assert_eq!((across.x, across.y), (303.0, 4.0));
    }

    #[test]
    fn rejects_bad_settings() {
        let config = ServoConfig {
            tolerance_mm: 0.0,
            ..ServoConfig::default()
        };
        assert!(
            config
                .validate()
                .unwrap_err()
                .to_string()
                .contains("tolerance_mm")
        );
        let config = ServoConfig {
            max_adjustments: 1_000_000,
            ..ServoConfig::default()
        };
        let e = config.validate().unwrap_err().to_string();
        assert!(
            e.contains("max_adjustments") && e.contains("[0, 1000]"),
            "{e}"
        );
    }
}
