//! Grip reach against the synthetic world: outside the training sizes, the grasp pressure
//! comes from the size the strategy measured, so a narrow object is reached and held; an
//! object wider than the finger roots is refused before any grip command. The adjustment
//! group's setting (no hold loop), so the first close alone must hold the object.

use std::path::Path;

use tacpalm::runner::{Outcome, RunReport};
use tacpalm::scene::Scene;
use tacpalm::trials::run_placed;
use tacpalm_sim::hand::Grip;
use tacpalm_sim::objects::{Family, ObjectSpec, Pose2};

/// The grasp-stability scene as its adjustment group runs it: touch, adjust, one close, no
/// hold loop; `support` the support height it states (`None`: none stated).
fn adjustment_group(support: Option<f64>) -> Scene {
    let mut scene = Scene::load(Path::new("scenes/grasp_stability.ron")).expect("the scene");
    let grasp = scene
        .strategy
        .as_mut()
        .and_then(|s| s.grasp.as_mut())
        .expect("a grasp");
    grasp.loss_control = false;
    grasp.support_z_mm = support;
    scene
}

fn trial(scene: &Scene, family: Family, size_mm: f64, feature: Pose2) -> RunReport {
    let spec = ObjectSpec::new(family, size_mm).expect("an object");
    run_placed(scene, "grip reach", spec, None, feature, (3, 0.0), 4.0)
        .expect("the trial runs")
        .0
}

fn held(report: &RunReport) -> bool {
    matches!(
        report.hold.as_ref().and_then(|h| h.grip),
        Some(Grip::Carried(_))
    )
}

#[test]
fn a_30_mm_hemisphere_is_reached_at_its_own_pressure_and_held() {
    let scene = adjustment_group(Some(-100.0));
    let off = Pose2 {
        x: 4.0,
        y: -3.0,
        yaw_deg: 0.0,
    };
    let report = trial(&scene, Family::Hemisphere, 30.0, off);
    assert_eq!(report.outcome, Outcome::Grasped, "{report:?}");
    assert!(held(&report), "{:?}", report.hold);
    // Its half width is 15 mm: the fingers close to about 38 kPa (nominal tip 7 mm from the
    // axis, 8 mm inside), not the gentle 25 kPa that leaves them 20 mm out.
    let kpa = report.hold.as_ref().expect("a hold").pressure_kpa;
    assert!((36.0..42.0).contains(&kpa), "closed at {kpa:.1} kPa");
    // Without the support height the strategy cannot size a curved top: the gentle grasp,
    // which misses it (the failure this fixes).
    let report = trial(&adjustment_group(None), Family::Hemisphere, 30.0, off);
    assert!(!held(&report), "{:?}", report.hold);
}

#[test]
fn a_100_mm_rim_is_refused_with_its_width_before_any_grip_command() {
    let scene = adjustment_group(Some(-100.0));
    let near_edge = Pose2 {
        x: 6.0,
        y: 0.0,
        yaw_deg: 40.0,
    };
    let report = trial(&scene, Family::CurvedEdge, 100.0, near_edge);
    assert_eq!(report.outcome, Outcome::Refused, "{report:?}");
    // The hold record starts with the close: none means no grip command went out.
    assert!(report.hold.is_none(), "{:?}", report.hold);
    let reason = report.faults.join("; ");
    assert!(
        reason.contains("refused") && reason.contains("wider than the finger roots"),
        "{reason}"
    );
    let width = report
        .grasp
        .and_then(|g| g.width_mm)
        .expect("a tapped width");
    assert!((width - 100.0).abs() < 3.0, "tapped {width:.1} mm");
}
