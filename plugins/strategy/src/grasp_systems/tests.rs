use super::*;
use crate::PlaceConfig;

fn fingers(pressure: f64, target: f64) -> FingerState {
    FingerState {
        count: 2,
        pressure_kpa: pressure,
        target_kpa: target,
    }
}

#[test]
fn close_lift_hold_carry_release_retreat_in_order() {
    let config = GraspConfig {
        place: Some(PlaceConfig {
            dx_mm: 0.0,
            dy_mm: -50.0,
        }),
        ..GraspConfig::default()
    };
    let grasp = Pose::new(300.0, 0.0, -60.0, 10.0);
    let mut phase = GraspPhase::AtGraspPose {
        pose: grasp,
        width_mm: None,
    };
    let mut run = GraspRun::default();
    let mut arm = grasp;
    let mut step = |phase: &mut GraspPhase, arm: &Pose, now: f64, f: FingerState| {
        next_action(phase, &mut run, &config, now, arm, &f)
    };
    assert_eq!(
        step(&mut phase, &arm, 0.0, fingers(0.0, 0.0)),
        GraspAction::Grip(GripCommand::Close { pressure_kpa: 25.0 })
    );
    assert_eq!(phase, GraspPhase::Closing);
    // Not there yet, then there but settling, then lift.
    assert_eq!(
        step(&mut phase, &arm, 0.5, fingers(20.0, 25.0)),
        GraspAction::Wait
    );
    assert_eq!(
        step(&mut phase, &arm, 1.0, fingers(25.0, 25.0)),
        GraspAction::Wait
    );
    let lifted = Pose { z: -30.0, ..grasp };
    assert_eq!(
        step(&mut phase, &arm, 1.4, fingers(25.0, 25.0)),
        GraspAction::MoveTo(lifted)
    );
    arm = lifted;
    step(&mut phase, &arm, 2.0, fingers(25.0, 25.0));
    assert_eq!(phase, GraspPhase::Holding);
    step(&mut phase, &arm, 4.0, fingers(25.0, 25.0));
    assert_eq!(phase, GraspPhase::Holding);
    step(&mut phase, &arm, 7.1, fingers(25.0, 25.0));
    assert_eq!(phase, GraspPhase::Transferring);
    let across = Pose::new(300.0, -50.0, -30.0, 10.0);
    assert_eq!(
        step(&mut phase, &arm, 7.2, fingers(25.0, 25.0)),
        GraspAction::MoveTo(across)
    );
    arm = across;
    let down = Pose { z: -60.0, ..across };
    assert_eq!(
        step(&mut phase, &arm, 9.0, fingers(25.0, 25.0)),
        GraspAction::MoveTo(down)
    );
    arm = down;
    assert_eq!(
        step(&mut phase, &arm, 10.0, fingers(25.0, 25.0)),
        GraspAction::Grip(GripCommand::Release)
    );
    assert_eq!(phase, GraspPhase::Releasing);
    step(&mut phase, &arm, 10.1, fingers(0.1, 0.0));
    assert_eq!(phase, GraspPhase::Releasing, "waits settle_s after opening");
    step(&mut phase, &arm, 10.5, fingers(0.1, 0.0));
    assert_eq!(phase, GraspPhase::Retreating);
    assert_eq!(
        step(&mut phase, &arm, 10.6, fingers(0.0, 0.0)),
        GraspAction::MoveTo(Pose { z: -30.0, ..down })
    );
    arm = Pose { z: -30.0, ..down };
    step(&mut phase, &arm, 12.0, fingers(0.0, 0.0));
    assert_eq!(phase, GraspPhase::Done);
    assert!(phase.is_over(true));
}

#[test]
fn without_a_place_the_trial_is_done_after_the_hold() {
    let config = GraspConfig::default();
    let mut phase = GraspPhase::Holding;
    let mut run = GraspRun::default();
    let arm = Pose::default();
    next_action(
        &mut phase,
        &mut run,
        &config,
        5.0,
        &arm,
        &fingers(25.0, 25.0),
    );
    assert_eq!(phase, GraspPhase::Done);
}

#[test]
fn a_set_down_stopped_short_by_a_guard_still_releases() {
    let config = GraspConfig::default();
    let mut phase = GraspPhase::Transferring;
    let target = Pose::new(300.0, -80.0, -60.0, 0.0);
    let mut run = GraspRun {
        waypoints: [target].into(),
        ..GraspRun::default()
    };
    let short = Pose { z: -59.3, ..target };
    let f = fingers(25.0, 25.0);
    assert_eq!(
        next_action(&mut phase, &mut run, &config, 1.0, &short, &f),
        GraspAction::MoveTo(target)
    );
    run.stopped = true;
    assert_eq!(
        next_action(&mut phase, &mut run, &config, 1.1, &short, &f),
        GraspAction::Grip(GripCommand::Release)
    );
}

#[test]
fn the_close_pressure_comes_from_the_measured_width_where_there_is_one() {
    let reach = FingerReach {
        root_radius_mm: 45.0,
        closing_mm_per_kpa: 1.0,
        max_kpa: 60.0,
    };
    let config = GraspConfig {
        support_z_mm: Some(-100.0),
        ..GraspConfig::default()
    };
    let contact = ContactState {
        declared_at: Some(Pose::new(300.0, 0.0, -85.0, 0.0)),
        ..ContactState::default()
    };
    let dome = Some(CurvedShape::Dome);
    // A 30 mm dome after the adjustment, the tips 8 mm inside its 15 mm half width: 38 kPa;
    // read as lying, 15 mm wide: the tips at the axis, 45 kPa.
    let width = measured_width(&config, dome, None, &contact);
    assert_eq!(
        close_pressure(&config, Some(&reach), width.clone()),
        Ok(38.0)
    );
    let lying = measured_width(&config, Some(CurvedShape::Lying), None, &contact);
    assert_eq!(close_pressure(&config, Some(&reach), lying), Ok(45.0));
    // The touch-only approach reads no shape; a scene without a support height gives no
    // width; without a gripper's reach, the configured pressure.
    assert_eq!(measured_width(&config, None, None, &contact), None);
    let unstated = GraspConfig::default();
    assert_eq!(measured_width(&unstated, dome, None, &contact), None);
    assert_eq!(close_pressure(&config, None, width), Ok(25.0));
    // A tapped width needs no support height; a 100 mm rim is refused.
    let tapped = measured_width(&unstated, None, Some(100.0), &contact);
    let e = close_pressure(&unstated, Some(&reach), tapped).unwrap_err();
    assert!(matches!(e, StrategyError::TooWide { .. }), "{e}");
}
