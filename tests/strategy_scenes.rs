//! System tests: the whole pre-grasp adjustment — touch, perceive with the shipped M2 model
//! set, servo or tap, touch again — against the synthetic world, judged by its ground truth.

use std::path::Path;

use tacpalm::assemble::build_app;
use tacpalm::runner::{Outcome, RunReport, run_headless};
use tacpalm::scene::Scene;
use tacpalm_core::wrap_deg;
use tacpalm_strategy::TopKind;

fn load(name: &str) -> Scene {
    Scene::load(Path::new(&format!("scenes/{name}.ron"))).expect("the scene loads")
}

fn run(scene: &Scene) -> RunReport {
    run_headless(build_app(scene, "test").expect("the app builds"))
}

#[test]
fn the_servo_centres_the_palm_on_an_egg() {
    // Whether the servo's *estimate* gets under 1° within 5 adjustments on one start is a
    // matter of the yaw regressor's scatter (`results/pose-adjustment.md`: 17 of 30 starts);
    // what it must always do is bring the palm onto the top centre: the scene rests at the
    // last estimate after its 5th adjustment.
    let scene = load("adjust_egg");
    assert!(
        scene
            .strategy
            .as_ref()
            .expect("a strategy")
            .servo
            .grasp_at_limit
    );
    let report = run(&scene);
    assert_eq!(report.outcome, Outcome::AtGraspPose, "{report:?}");
    let grasp = report.grasp.expect("a grasp record");
    assert_eq!(grasp.kind, Some(TopKind::Curved));
    assert!(grasp.moves >= 1, "the start was 8.6 mm off: {grasp:?}");
    let truth = grasp.true_feature.expect("sim truth");
    // Within the model's accuracy of the top centre (M2 on this egg: X, Y MAE ≈ 0.6 mm).
    assert!(truth.x.hypot(truth.y) < 2.0, "{truth:?}");
    assert!(report.max_indentation_mm.expect("sim") <= 4.0, "{report:?}");
}

#[test]
fn tapping_measures_and_centres_a_box() {
    let scene = load("explore_box");
    let report = run(&scene);
    assert_eq!(report.outcome, Outcome::AtGraspPose, "{report:?}");
    let grasp = report.grasp.expect("a grasp record");
    assert_eq!(grasp.kind, Some(TopKind::Edged));
    let width = grasp.width_mm.expect("a width");
    assert!(
        (width - 60.0).abs() < 2.0,
        "width {width} mm for a 60 mm box"
    );
    let truth = grasp.true_feature.expect("sim truth");
    // In the middle: the nearest edge is half the width away; fingers across the width.
    assert!((truth.x - 30.0).abs() < 2.0, "{truth:?}");
    let sim = scene.world.sim().expect("a synthetic world");
    let object = sim.object.expect("a box");
    let off = wrap_deg(grasp.pose.yaw + 90.0 - object.yaw_deg, 180.0);
    assert!(off.abs() < 3.0, "fingers {off}° off the box's normal");
    assert!(report.max_indentation_mm.expect("sim") <= 4.0, "{report:?}");
}

#[test]
fn too_few_taps_fail_the_trial_with_a_reason() {
    let mut scene = load("explore_box");
    scene
        .strategy
        .as_mut()
        .expect("a strategy")
        .tapping
        .max_taps = 1;
    let report = run(&scene);
    assert_eq!(report.outcome, Outcome::Failed);
    let faults = report.faults.join("; ");
    assert!(
        faults.contains("no opposite edge") && faults.contains("max_taps"),
        "{faults}"
    );
}

#[test]
fn a_strategy_without_perception_is_refused() {
    let mut scene = load("adjust_egg");
    scene.perception = None;
    let Err(e) = build_app(&scene, "adjust_egg.ron") else {
        panic!("the scene was accepted");
    };
    assert!(e.to_string().contains("perception"), "{e}");
}

#[test]
fn a_tap_beyond_the_arms_reach_fails_the_trial_safely() {
    // The box 120 mm further out: the first tap (+24 mm in x) would end 444 mm from the base
    // axis, beyond the arm's 440 mm.
    let mut scene = load("explore_box");
    let sim = scene.world.sim_mut().expect("a synthetic world");
    sim.arm_start.x += 120.0;
    if let Some(object) = sim.object.as_mut() {
        object.x_mm += 120.0;
    }
    let report = run(&scene);
    assert_eq!(report.outcome, Outcome::Failed, "{report:?}");
    let faults = report.faults.join("; ");
    assert!(
        faults.contains("motion refused") && faults.contains("outside the workspace"),
        "{faults}"
    );
    assert!(report.max_indentation_mm.expect("sim") <= 4.0);
}
