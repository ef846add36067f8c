//! System tests: whole apps built from scenes, run against the synthetic world.

use std::path::Path;

use bevy_app::App;
use bevy_ecs::prelude::*;
use tacpalm::assemble::build_app;
use tacpalm::runner::{Outcome, run_headless};
use tacpalm::scene::{Scene, ThresholdSource};
use tacpalm_contact::Descent;
use tacpalm_core::{
    Arm, ArmCommand, ArmPose, ContactLost, ContactState, ContactStatus, Palm, Pose,
};
use tacpalm_sim::objects::{Family, ObjectSpec, Pose2};
use tacpalm_sim::{PlacedObject, SimTruth, World};

fn default_scene() -> Scene {
    Scene::load(Path::new("scenes/default.ron")).expect("the default scene loads")
}

fn paper_scene() -> Scene {
    Scene::load(Path::new("scenes/paper_threshold.ron")).expect("the paper scene loads")
}

/// The default scene with `spec` placed so its feature has relative pose `feature`, the palm
/// starting `gap_mm` above first touch.
fn scene_with(mut scene: Scene, spec: ObjectSpec, feature: Pose2, gap_mm: f64) -> Scene {
    let sim = scene.world.sim_mut().expect("a synthetic world");
    let palm = sim.arm_start;
    let placed = PlacedObject::with_feature_at(spec, &palm, feature);
    let mut world = World::new(sim.table_z_mm, Some(placed), sim.skin, sim.camera, 0).unwrap();
    let touch = world.palm_z_for_depth(&palm, 0.0).unwrap();
    sim.object = Some(placed);
    sim.arm_start = Pose {
        z: touch + gap_mm,
        ..palm
    };
    scene
}

fn step_until(app: &mut App, what: &str, mut done: impl FnMut(&mut App) -> bool) {
    for _ in 0..2000 {
        app.update();
        if done(app) {
            return;
        }
    }
    panic!("gave up waiting for {what}");
}

fn command_arm(app: &mut App, command: ArmCommand) {
    let mut q = app
        .world_mut()
        .query_filtered::<&mut ArmCommand, With<Arm>>();
    *q.single_mut(app.world_mut()).unwrap() = command;
}

fn arm_pose(app: &mut App) -> Pose {
    let mut q = app.world_mut().query_filtered::<&ArmPose, With<Arm>>();
    q.single(app.world()).unwrap().0
}

fn stopped(app: &mut App) -> bool {
    matches!(app.world().resource::<Descent>(), Descent::Stopped(_))
}

fn ready(scene: &Scene) -> App {
    let mut app = build_app(scene, "test").expect("scene builds");
    app.finish();
    app.cleanup();
    app
}

#[test]
fn default_scene_touches_then_presses_to_three_mm() {
    let report = run_headless(build_app(&default_scene(), "default").unwrap());
    assert_eq!(report.outcome, Outcome::Contact, "{report:?}");
    let touch = report
        .contact
        .expect("contact recorded")
        .true_indentation_mm
        .unwrap();
    assert!(
        touch > 0.0 && touch < 1.0,
        "first touch is felt early: {touch} mm"
    );
    let rest = report.final_indentation_mm.unwrap();
    assert!(
        (rest - 3.0).abs() < 0.3,
        "pressed to the 3 mm target: {rest} mm"
    );
    assert!(
        report.max_indentation_mm.unwrap() <= rest + 1e-9,
        "no overshoot"
    );
}

#[test]
fn paper_scene_stops_where_ssim_crosses_the_threshold() {
    let report = run_headless(build_app(&paper_scene(), "paper").unwrap());
    assert_eq!(report.outcome, Outcome::Contact, "{report:?}");
    let contact = report.contact.expect("contact recorded");
    let depth = contact.true_indentation_mm.expect("sim truth");
    assert!(depth > 0.0, "no detection before the skin touches: {depth}");
    // The arm held still after the stop: the deepest frame is the detecting one.
    assert!((report.max_indentation_mm.unwrap() - depth).abs() < 1e-9);
}

#[test]
fn every_family_is_felt_before_the_skin_bottoms_out() {
    for (family, size, x, y, yaw) in [
        (Family::Hemisphere, 55.0, 2.0, -3.0, 0.0),
        (Family::LateralCylinder, 35.0, 0.0, 5.0, 40.0),
        (Family::Ellipsoid, 90.0, -4.0, 4.0, -30.0),
        (Family::CurvedEdge, 80.0, 6.0, 0.0, 120.0),
        (Family::Cuboid, 60.0, 8.0, 0.0, -45.0),
    ] {
        let spec = ObjectSpec::new(family, size).unwrap();
        let feature = Pose2 { x, y, yaw_deg: yaw };
        let scene = scene_with(paper_scene(), spec, feature, 6.0);
        let report = run_headless(build_app(&scene, "test").unwrap());
        assert_eq!(
            report.outcome,
            Outcome::Contact,
            "{}: {report:?}",
            spec.name()
        );
        let depth = report.contact.unwrap().true_indentation_mm.unwrap();
        assert!(
            depth > 0.5 && depth < 5.0,
            "{}: detected at {depth} mm",
            spec.name()
        );

        let scene = scene_with(default_scene(), spec, feature, 6.0);
        let report = run_headless(build_app(&scene, "test").unwrap());
        assert_eq!(
            report.outcome,
            Outcome::Contact,
            "{}: {report:?}",
            spec.name()
        );
        let rest = report.final_indentation_mm.unwrap();
        assert!(
            (2.0..=4.0).contains(&rest),
            "{}: rests at {rest} mm",
            spec.name()
        );
    }
}

#[test]
fn no_object_means_no_contact_and_a_clear_failure() {
    let mut scene = default_scene();
    let sim = scene.world.sim_mut().expect("a synthetic world");
    sim.object = None;
    scene.contact.z_floor_mm = sim.arm_start.z - 5.0;
    let report = run_headless(build_app(&scene, "test").unwrap());
    assert_eq!(report.outcome, Outcome::Failed);
    assert!(
        report.contact.is_none(),
        "noise alone never looks like contact"
    );
    assert!(
        report
            .faults
            .iter()
            .any(|f| f.contains("without feeling contact")),
        "{:?}",
        report.faults
    );
}

#[test]
fn loss_of_contact_is_declared_when_the_palm_lifts_off() {
    let mut scene = paper_scene();
    scene.contact.loss_threshold = Some(ThresholdSource::Value(0.9));
    let mut app = ready(&scene);
    step_until(&mut app, "contact", stopped);
    let pose = arm_pose(&mut app);
    command_arm(
        &mut app,
        ArmCommand::move_to(
            Pose {
                z: pose.z + 10.0,
                ..pose
            },
            5.0,
        ),
    );
    step_until(&mut app, "loss of contact", |app| {
        let mut q = app
            .world_mut()
            .query_filtered::<&ContactState, With<Palm>>();
        q.single(app.world()).unwrap().status == ContactStatus::Lost
    });
    let lost: Vec<ContactLost> = app
        .world_mut()
        .resource_mut::<Messages<ContactLost>>()
        .drain()
        .collect();
    assert_eq!(lost.len(), 1);
    assert!(lost[0].ssim > 0.9);
    let truth = app.world().resource::<SimTruth>();
    assert!(
        truth.indentation_mm < 2.0,
        "lifted off: {}",
        truth.indentation_mm
    );
}

#[test]
fn no_command_drives_the_palm_past_the_indentation_limit_or_the_floor() {
    let mut app = ready(&default_scene());
    step_until(&mut app, "contact", stopped);
    let mut q = app
        .world_mut()
        .query_filtered::<&ContactState, With<Palm>>();
    let contact = q
        .single(app.world())
        .unwrap()
        .declared_at
        .expect("contact declared");
    command_arm(
        &mut app,
        ArmCommand::move_to(
            Pose {
                z: contact.z - 30.0,
                ..contact
            },
            20.0,
        ),
    );
    app.update();
    let mut q = app.world_mut().query_filtered::<&ArmCommand, With<Arm>>();
    let target = q.single(app.world()).unwrap().target.expect("still moving");
    assert!(
        (target.z - (contact.z - 4.0)).abs() < 1e-9,
        "command clamped to 4 mm past contact: {}",
        target.z
    );
    for _ in 0..200 {
        app.update();
    }
    let z = arm_pose(&mut app).z;
    assert!(
        z >= contact.z - 4.0 - 1e-9,
        "palm went to {z}, contact was at {}",
        contact.z
    );

    // Before any contact, the floor holds.
    let mut scene = default_scene();
    let sim = scene.world.sim_mut().expect("a synthetic world");
    sim.object = None;
    scene.contact.descend = false;
    scene.contact.z_floor_mm = sim.arm_start.z - 2.0;
    let start = sim.arm_start;
    let mut app = ready(&scene);
    app.update();
    command_arm(
        &mut app,
        ArmCommand::move_to(
            Pose {
                z: start.z - 50.0,
                ..start
            },
            50.0,
        ),
    );
    for _ in 0..100 {
        app.update();
    }
    assert!((arm_pose(&mut app).z - (start.z - 2.0)).abs() < 1e-6);
}
