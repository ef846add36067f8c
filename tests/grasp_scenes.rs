//! System tests: the whole grasp — touch, adjust, close, lift, hold, carry, release —
//! against the synthetic world, for curved and edged tops, every finger count, and the hold
//! loop's answer to a loss of contact. The world's truth judges; the strategy never sees it.

use std::path::Path;

use tacpalm::assemble::build_app;
use tacpalm::runner::{Outcome, RunReport, run_headless};
use tacpalm::scene::Scene;
use tacpalm::trials::run_placed;
use tacpalm_core::wrap_deg;
use tacpalm_gripper::GripperConfig;
use tacpalm_sim::hand::Grip;
use tacpalm_sim::objects::{Family, ObjectSpec, Pose2};
use tacpalm_strategy::Approach;

fn load(name: &str) -> Scene {
    Scene::load(Path::new(&format!("scenes/{name}.ron"))).expect("the scene loads")
}

fn held(report: &RunReport) -> bool {
    matches!(
        report.hold.as_ref().and_then(|h| h.grip),
        Some(Grip::Carried(_))
    )
}

fn feature(x: f64, y: f64, yaw_deg: f64) -> Pose2 {
    Pose2 { x, y, yaw_deg }
}

/// The grasp-stability scene with `fingers` fingers and the given approach and hold loop.
fn grasp_scene(fingers: u8, approach: Approach, loss_control: bool) -> Scene {
    let mut scene = load("grasp_stability");
    scene.gripper = Some(GripperConfig {
        fingers,
        ..scene.gripper.expect("a gripper")
    });
    let strategy = scene.strategy.as_mut().expect("a strategy");
    strategy.approach = approach;
    strategy.grasp.as_mut().expect("a grasp").loss_control = loss_control;
    scene
}

#[test]
fn the_whole_strategy_grasps_holds_and_places_an_egg() {
    let scene = load("grasp_egg");
    let report = run_headless(build_app(&scene, "grasp_egg").expect("the app builds"));
    assert_eq!(report.outcome, Outcome::Grasped, "{report:?}");
    let hold = report.hold.as_ref().expect("a hold record");
    assert!(!matches!(hold.grip, Some(Grip::Fallen { .. })), "{hold:?}");
    // Placed on the second fixture, 80 mm along −y from where it stood (307, −5, 35°).
    let object = hold.object.expect("sim truth");
    let error = (object.x_mm - 307.0).hypot(object.y_mm + 85.0);
    assert!(error < 1.0, "placed {error:.2} mm off: {object:?}");
    assert!(
        wrap_deg(object.yaw_deg - 35.0, 180.0).abs() < 2.0,
        "{object:?}"
    );
    assert!(report.max_indentation_mm.expect("sim") <= 4.0, "{report:?}");
}

#[test]
fn tapping_then_grasping_lifts_a_box() {
    let scene = grasp_scene(2, Approach::Adjust, true);
    let spec = ObjectSpec::new(Family::Cuboid, 60.0).expect("a box");
    let (report, _) = run_placed(
        &scene,
        "box",
        spec,
        None,
        feature(9.0, 0.0, 25.0),
        (3, 0.0),
        4.0,
    )
    .expect("the trial runs");
    assert_eq!(report.outcome, Outcome::Grasped, "{report:?}");
    assert!(held(&report), "{:?}", report.hold);
    assert!(report.grasp.and_then(|g| g.width_mm).is_some());
}

#[test]
fn two_three_and_four_fingers_all_lift_a_centred_egg() {
    let spec = ObjectSpec::new(Family::Ellipsoid, 70.0).expect("an egg");
    for fingers in [2, 3, 4] {
        let scene = grasp_scene(fingers, Approach::Touch, false);
        let (report, _) = run_placed(
            &scene,
            "egg",
            spec,
            None,
            feature(0.0, 0.0, 0.0),
            (5, 0.0),
            4.0,
        )
        .expect("the trial runs");
        assert_eq!(report.outcome, Outcome::Grasped, "{fingers}: {report:?}");
        assert!(held(&report), "{fingers} fingers: {:?}", report.hold);
        let pressures = &report.hold.as_ref().expect("a hold").finger_pressures_kpa;
        assert_eq!(pressures.len(), usize::from(fingers));
    }
}

#[test]
fn four_fingers_squeeze_a_long_box_across_where_three_land_on_its_top() {
    // 50 × 100 mm: longer than the 90 mm between opposite finger roots. Four fingers squeeze
    // along the palm's x axis, each 30° off it, and come down beside the long sides; three
    // (a pair 60° off their axis) have the pair come down over its length, onto its top.
    let spec = ObjectSpec::new(Family::Cuboid, 50.0).expect("a box");
    let grasp = |fingers: u8| {
        let scene = grasp_scene(fingers, Approach::Adjust, true);
        run_placed(
            &scene,
            "long box",
            spec,
            None,
            feature(9.0, 0.0, 25.0),
            (3, 0.0),
            4.0,
        )
        .expect("the trial runs")
        .0
    };
    let four = grasp(4);
    assert_eq!(four.outcome, Outcome::Grasped, "{four:?}");
    assert!(held(&four), "{:?}", four.hold);
    let three = grasp(3);
    assert!(!held(&three), "{:?}", three.hold);
}

#[test]
fn a_finger_count_without_a_layout_is_refused_with_the_valid_ones() {
    let scene = grasp_scene(5, Approach::Touch, false);
    let Err(err) = build_app(&scene, "five fingers") else {
        panic!("five fingers have no layout");
    };
    assert!(err.to_string().contains("2, 3 or 4"), "{err}");
}

#[test]
fn the_hold_loop_tightens_on_loss_of_contact_and_keeps_a_heavy_jar() {
    // A 300 g jar held by its rim at the gentle pressure sinks out of the fingers; with the
    // loop, the palm's loss of contact makes the pump tighten until it holds.
    let spec = ObjectSpec::new(Family::CurvedEdge, 70.0).expect("a jar");
    // The palm centred on the jar's top: the rim 35 mm away along the feature's normal.
    let start = feature(35.0, 0.0, 0.0);
    let run = |loss_control: bool| {
        let scene = grasp_scene(2, Approach::Touch, loss_control);
        run_placed(&scene, "jar", spec, Some(300.0), start, (7, 0.0), 4.0)
            .expect("the trial runs")
            .0
    };
    let without = run(false);
    assert!(
        matches!(
            without.hold.as_ref().and_then(|h| h.grip),
            Some(Grip::Fallen { .. })
        ),
        "{:?}",
        without.hold
    );
    let with = run(true);
    let hold = with.hold.as_ref().expect("a hold record");
    assert!(hold.tightens >= 1, "{hold:?}");
    assert!(held(&with), "{hold:?}");
    assert!(with.max_indentation_mm.expect("sim") <= 4.0);
}

#[test]
fn a_place_beyond_the_arms_reach_is_a_logged_safe_failure() {
    let mut scene = load("grasp_egg");
    let grasp = scene
        .strategy
        .as_mut()
        .and_then(|s| s.grasp.as_mut())
        .expect("a grasp");
    grasp.place = Some(tacpalm_strategy::PlaceConfig {
        dx_mm: 300.0,
        dy_mm: 0.0,
    });
    let report = run_headless(build_app(&scene, "far place").expect("the app builds"));
    assert_eq!(report.outcome, Outcome::Failed, "{report:?}");
    assert!(
        report.faults.iter().any(|f| f.contains("motion refused")),
        "{:?}",
        report.faults
    );
}

#[test]
fn an_object_outside_the_workspace_fails_the_trial_with_the_reason() {
    let mut scene = load("grasp_stability");
    let sim = scene.world.sim_mut().expect("a synthetic world");
    sim.arm_start.x = 600.0;
    if let Some(object) = sim.object.as_mut() {
        object.x_mm = 600.0;
    }
    let report = run_headless(build_app(&scene, "far object").expect("the app builds"));
    assert_eq!(report.outcome, Outcome::Failed, "{report:?}");
    assert!(
        report
            .faults
            .iter()
            .any(|f| f.contains("from the base axis, outside the workspace")),
        "{:?}",
        report.faults
    );
}
