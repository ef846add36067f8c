//! System tests: whole apps built from scenes, run against the synthetic world.

use std::path::Path;

use bevy_app::App;
use bevy_ecs::prelude::*;
use tacpalm::assemble::build_app;
use tacpalm::runner::{Outcome, run_headless};
use tacpalm::scene::{Scene, ThresholdSource, TouchGuardSource};
use tacpalm_contact::Descent;
use tacpalm_core::{
    Arm, ArmCommand, ArmPose, ContactLost, ContactState, ContactStatus, DepthLimit, Palm, Pose,
};
use tacpalm_sim::faults::InjectedFault;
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

/// Every family: the paper's threshold feels it, or the first-touch guard stops the descent
/// within 4 mm; touch-then-press lands it in 2–4 mm.
#[test]
fn every_family_is_felt_or_stopped_before_the_skin_bottoms_out() {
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
        let (max, report) = deepest(&scene);
        contact_or_guard_stop(&report, &spec.name());
        assert!(max > 0.5 && max <= 4.0, "{}: pressed {max} mm", spec.name());
        if let Some(contact) = report.contact {
            let depth = contact.true_indentation_mm.unwrap();
            assert!(depth > 0.5, "{}: detected at {depth} mm", spec.name());
        }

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
    // The limit counts from the first touch (here the declared contact itself), whose
    // reference lies above the touching frame: at most 4 mm past the contact, and the same
    // value the guard publishes for robot plugins.
    let limit = *app.world().resource::<DepthLimit>();
    assert_eq!(target.z, limit.lowest_z_mm, "command clamped to the limit");
    assert!(
        target.z >= contact.z - 4.0 && target.z < contact.z - 3.0,
        "clamped to {} with contact at {}",
        target.z,
        contact.z
    );
    for _ in 0..200 {
        app.update();
    }
    let z = arm_pose(&mut app).z;
    assert!(
        z >= limit.lowest_z_mm - 1e-9,
        "palm went to {z}, the limit is {}",
        limit.lowest_z_mm
    );
    assert!(app.world().resource::<SimTruth>().max_indentation_mm <= 4.0);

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

/// What the first-touch guard says when it stops a descent.
const GUARD_STOP: &str = "past first touch without SSIM crossing";

/// The paper-threshold scene with a hemisphere of `size_mm` at `feature`, `gap_mm` above it.
fn paper_on_hemisphere(size_mm: f64, feature: Pose2, gap_mm: f64) -> Scene {
    let spec = ObjectSpec::new(Family::Hemisphere, size_mm).unwrap();
    scene_with(paper_scene(), spec, feature, gap_mm)
}

/// Runs `scene`; the deepest true indentation of any frame, mm, and the report.
fn deepest(scene: &Scene) -> (f64, tacpalm::runner::RunReport) {
    let report = run_headless(build_app(scene, "test").expect("scene builds"));
    let max = report.max_indentation_mm.expect("synthetic truth");
    (max, report)
}

/// Why `scene` cannot be built (it must not build).
fn refusal(scene: &Scene) -> String {
    match build_app(scene, "test") {
        Ok(_) => panic!("the scene should be refused"),
        Err(e) => e.to_string(),
    }
}

/// Checks a run ended either with a declared contact or with the guard's stop.
fn contact_or_guard_stop(report: &tacpalm::runner::RunReport, what: &str) {
    match report.outcome {
        Outcome::Contact => {}
        Outcome::Failed => assert!(
            report.faults.iter().any(|f| f.contains(GUARD_STOP)),
            "{what}: {:?}",
            report.faults
        ),
        other => panic!("{what}: ended {other:?}: {:?}", report.faults),
    }
}

#[test]
fn paper_threshold_on_small_hemispheres_stays_within_four_mm() {
    let mut guard_stops = 0;
    for size in [30.0, 42.0] {
        for (x, y, gap) in [(0.0, 0.0, 6.0), (5.0, -7.0, 3.5), (-9.0, 4.0, 9.0)] {
            let scene = paper_on_hemisphere(size, Pose2 { x, y, yaw_deg: 0.0 }, gap);
            let (max, report) = deepest(&scene);
            let what = format!("hemisphere-{size} at ({x}, {y})");
            contact_or_guard_stop(&report, &what);
            guard_stops += usize::from(report.outcome == Outcome::Failed);
            assert!(max <= 4.0, "{what}: pressed {max} mm deep");
            assert!(max > 1.0, "{what}: the guard stopped at {max} mm");
        }
    }
    // The 30 mm hemisphere is not felt by the paper's threshold within 4 mm (issue 34).
    assert!(guard_stops > 0);
}

#[test]
fn an_absurdly_low_contact_threshold_still_stops_within_four_mm() {
    let mut scene = paper_on_hemisphere(45.0, Pose2::default(), 5.0);
    scene.contact.threshold = ThresholdSource::Value(0.01);
    // A threshold given as a value names no calibration to take the noise floor from.
    let e = refusal(&scene);
    assert!(e.contains("touch_guard"), "{e}");
    scene.contact.touch_guard =
        TouchGuardSource::Calibrated("assets/calibration/contact.ron".into());
    let (max, report) = deepest(&scene);
    assert_eq!(report.outcome, Outcome::Failed);
    assert!(report.contact.is_none(), "no contact declared by depth");
    let fault = report
        .faults
        .iter()
        .find(|f| f.contains(GUARD_STOP))
        .expect("the guard's fault");
    assert!(
        fault.contains("0.010") && fault.contains("too low"),
        "{fault}"
    );
    assert!(max <= 4.0 && max > 2.5, "stopped at {max} mm");

    // Without the guard the same descent presses on to the skin's own limit.
    scene.contact.touch_guard = TouchGuardSource::Off;
    let (max, _) = deepest(&scene);
    assert!(max > 4.5, "unguarded: {max} mm");
}

#[test]
fn the_limit_does_not_depend_on_the_frame_rate_the_speed_or_lost_frames() {
    for (frame_rate_hz, speed_mm_s, drops) in [
        (30.0, 5.0, 0.0),
        (5.0, 5.0, 0.0),
        (10.0, 20.0, 0.0),
        (30.0, 50.0, 0.0),
        (30.0, 5.0, 0.5),
    ] {
        let what = format!("{frame_rate_hz} Hz, {speed_mm_s} mm/s, {drops} of frames lost");
        let mut scene = paper_on_hemisphere(
            30.0,
            Pose2 {
                x: 2.0,
                y: 3.0,
                yaw_deg: 0.0,
            },
            7.0,
        );
        scene.frame_rate_hz = frame_rate_hz;
        scene.contact.descent_speed_mm_s = speed_mm_s;
        scene.sensor.health.stall_ms = None;
        if drops > 0.0 {
            let sim = scene.world.sim_mut().unwrap();
            sim.faults.push(InjectedFault::FrameDrops {
                from_s: 0.5,
                until_s: f64::INFINITY,
                rate: drops,
            });
        }
        let (max, report) = deepest(&scene);
        contact_or_guard_stop(&report, &what);
        assert!(max <= 4.0, "{what}: pressed {max} mm deep");
    }
}

#[test]
fn the_depth_limit_follows_the_first_touch_and_resets_on_a_retouch() {
    let mut app = ready(&paper_scene());
    app.update();
    let limit = *app.world().resource::<DepthLimit>();
    assert_eq!(limit.touch_z_mm, None);
    assert_eq!(limit.lowest_z_mm, -95.0, "the floor before any touch");
    step_until(&mut app, "first touch", |app| {
        app.world().resource::<DepthLimit>().touch_z_mm.is_some()
    });
    let limit = *app.world().resource::<DepthLimit>();
    let touch = limit.touch_z_mm.unwrap();
    assert!(
        (limit.lowest_z_mm - (touch - 4.0)).abs() < 1e-9,
        "{limit:?}"
    );
    assert_eq!(limit.max_indentation_mm, 4.0);
    // The reference bounds the true first touch from above: the palm was free there.
    let start = paper_scene().world.sim().unwrap().arm_start.z;
    assert!(touch < start && touch > arm_pose(&mut app).z, "{limit:?}");
    step_until(&mut app, "contact", stopped);
    assert_eq!(
        app.world().resource::<DepthLimit>().touch_z_mm,
        Some(touch),
        "the first touch stays the reference after contact"
    );
    // Lift off, and ask for a new touch: the reference is forgotten.
    let pose = arm_pose(&mut app);
    command_arm(
        &mut app,
        ArmCommand::move_to(
            Pose {
                z: pose.z + 10.0,
                ..pose
            },
            20.0,
        ),
    );
    for _ in 0..40 {
        app.update();
    }
    app.world_mut()
        .resource_mut::<Messages<tacpalm_core::TouchRequested>>()
        .write(tacpalm_core::TouchRequested);
    app.update();
    assert_eq!(app.world().resource::<DepthLimit>().touch_z_mm, None);
    step_until(&mut app, "the second contact", stopped);
    assert!(app.world().resource::<DepthLimit>().touch_z_mm.is_some());
}

#[test]
fn the_guard_clamps_commands_from_the_first_touch_before_any_contact() {
    // A descent the contact plugin does not drive, with a threshold never crossed: the
    // guard alone holds the palm within 4 mm of the first touch.
    let mut scene = paper_on_hemisphere(45.0, Pose2::default(), 4.0);
    scene.contact.threshold = ThresholdSource::Value(0.01);
    scene.contact.touch_guard =
        TouchGuardSource::Calibrated("assets/calibration/contact.ron".into());
    scene.contact.descend = false;
    let mut app = ready(&scene);
    app.update();
    let start = arm_pose(&mut app);
    for _ in 0..400 {
        command_arm(
            &mut app,
            ArmCommand::move_to(
                Pose {
                    z: start.z - 30.0,
                    ..start
                },
                5.0,
            ),
        );
        app.update();
    }
    let truth = app.world().resource::<SimTruth>();
    assert!(
        truth.max_indentation_mm <= 4.0 && truth.max_indentation_mm > 2.5,
        "{}",
        truth.max_indentation_mm
    );
}

/// The field a case breaks, how, and the range the error must name.
type Case = (&'static str, fn(&mut Scene), &'static str);

#[test]
fn contact_settings_out_of_range_are_refused_naming_the_field() {
    let cases: [Case; 6] = [
        (
            "max_indentation_mm",
            |s| s.contact.max_indentation_mm = 1e9,
            "(0, 5) mm",
        ),
        (
            "max_indentation_mm",
            |s| s.contact.max_indentation_mm = 5.0,
            "(0, 5) mm",
        ),
        (
            "descent_speed_mm_s",
            |s| s.contact.descent_speed_mm_s = -1.0,
            "(0, 50] mm/s",
        ),
        (
            "descent_speed_mm_s",
            |s| s.contact.descent_speed_mm_s = f64::NAN,
            "(0, 50] mm/s",
        ),
        (
            "z_floor_mm",
            |s| s.contact.z_floor_mm = f64::NEG_INFINITY,
            "finite",
        ),
        (
            "actuation_latency_s",
            |s| s.contact.actuation_latency_s = Some(-1.0),
            "[0, 1] s",
        ),
    ];
    for (field, break_it, range) in cases {
        let mut scene = paper_scene();
        break_it(&mut scene);
        let e = refusal(&scene);
        assert!(e.contains(field) && e.contains(range), "{field}: {e}");
    }
    let mut scene = paper_scene();
    scene.contact.touch_guard = TouchGuardSource::Value(tacpalm::scene::TouchGuardValues {
        threshold: 1.2,
        felt_within_mm: 0.5,
    });
    let e = refusal(&scene);
    assert!(
        e.contains("touch_guard.threshold") && e.contains("outside (0, 1)"),
        "{e}"
    );
}

#[test]
fn every_shipped_scene_loads_with_the_guard_on() {
    for entry in std::fs::read_dir("scenes").unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_none_or(|e| e != "ron") {
            continue;
        }
        let scene = Scene::load(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        let config = scene
            .contact_config(&path.display().to_string())
            .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        config
            .validate()
            .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        let guard = config
            .touch_guard
            .unwrap_or_else(|| panic!("{}: no touch guard", path.display()));
        assert!(guard.threshold.get() > config.threshold.get() || config.press_mm.is_some());
        assert!(guard.felt_within_mm > 0.0 && guard.felt_within_mm < 1.0);
    }
}
