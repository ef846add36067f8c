//! The paper's whole workflow on the (fake) robot, end to end through the MG400 plugin, frames
//! rendered at the poses the fake reports: calibrate the contact threshold, collect a dataset,
//! train a model set on it, and run the grasp strategy with that model set and threshold.

use std::path::Path;

use mg400::fake::Faults;
use tacpalm::commands::collect::CollectArgs;
use tacpalm::commands::collect_robot::collect_on_robot;
use tacpalm::experiments::calibrate::ContactCalibrationArgs;
use tacpalm::experiments::calibrate_robot::calibrate_contact_on_robot;
use tacpalm::scene::{FrameSource, PerceptionScene, Scene, ThresholdSource, WorldConfig};
use tacpalm::training::{TrainArgs, train_model_set};
use tacpalm_core::Pose;

use crate::support::{exclusive, fake_at, robot_of, run_robot};

/// An egg and a box for training, the egg held out too.
const FIXTURES: &str = "(objects: [
    (family: Ellipsoid, size_mm: 80.0, x_mm: 307.0, y_mm: -5.0, yaw_deg: 35.0, top_z_mm: -40.0, split: Train),
    (family: Cuboid, size_mm: 60.0, x_mm: 305.0, y_mm: 0.0, yaw_deg: 0.0, top_z_mm: -60.0, split: Train),
])";

fn home() -> Pose {
    Pose::new(305.0, 0.0, 10.0, 0.0)
}

/// `scenes/robot_fake.ron` on `fake`, with the fixtures above written into `dir`.
fn robot_scene(fake: &mg400::fake::FakeServer, dir: &Path) -> Scene {
    let mut scene = Scene::load(Path::new("scenes/robot_fake.ron")).unwrap();
    let robot = robot_of(&mut scene);
    robot.dashboard_port = fake.dashboard.port();
    robot.motion_port = fake.motion.port();
    robot.feedback_port = fake.feedback.port();
    robot.timeout_ms = 500;
    let path = dir.join("fixtures.ron");
    std::fs::write(&path, FIXTURES).unwrap();
    let WorldConfig::Mg400(world) = &mut scene.world else {
        panic!("a robot scene")
    };
    world.fixtures = Some(path);
    scene.contact.descent_speed_mm_s = 15.0;
    scene
}

/// The shared quick training options, with smaller networks a few epochs long.
fn train_args(data: &Path, out: &Path) -> TrainArgs {
    TrainArgs {
        input: 32,
        epochs: 3,
        batch: 8,
        channels: vec![8, 8, 16, 16, 16],
        seed: 1,
        scene: "scenes/robot_fake.ron".into(),
        ..crate::common::training::train_args(data, out)
    }
}

#[test]
fn calibrate_collect_train_and_grasp_on_the_fake_robot() {
    let _machine = exclusive();
    let dir = tempfile::tempdir().unwrap();
    let fake = fake_at(home(), Faults::default());
    let mut scene = robot_scene(&fake, dir.path());

    // 1. The contact threshold, from taps on the training fixtures.
    let calibration = dir.path().join("contact.ron");
    let cal = calibrate_contact_on_robot(
        &ContactCalibrationArgs {
            sensor: Default::default(),
            scene: "scenes/robot_fake.ron".into(),
            objects: None,
            contacts: 3,
            depth: 3.0,
            seed: 1,
            output: calibration.clone(),
        },
        &scene,
        "test".into(),
    )
    .unwrap();
    assert_eq!(cal.samples, 6);
    scene.contact.threshold = ThresholdSource::Calibrated(calibration.clone());
    if let Some(touch) = &mut scene.contact.touch {
        touch.calibration = calibration.clone();
    }

    // 2. A dataset, labelled from the commanded poses.
    let data = dir.path().join("data");
    let collected = collect_on_robot(
        &CollectArgs {
            sensor: Default::default(),
            sensors: Vec::new(),
            scene: "scenes/robot_fake.ron".into(),
            objects: None,
            train_per_object: 12,
            test_per_object: 1,
            scale: 1.0,
            depth: 3.0,
            depth_spread: 1.0,
            seed: 1,
            raw: false,
            out: data.clone(),
            object: None,
        },
        &scene,
        "test".into(),
    )
    .unwrap();
    assert_eq!(collected.written, 24);

    // 3. A model set trained on it.
    let models = dir.path().join("models");
    let card = train_model_set(&train_args(&data, &models), "test".into()).unwrap();
    let names: Vec<&str> = card.networks.iter().map(|n| n.name.as_str()).collect();
    assert_eq!(names, ["classifier", "ellipsoid", "edge"]);

    // 4. The grasp strategy with that set and threshold, on the egg's fixture, the palm
    // started above it (as the README's first run asks).
    drop(fake);
    let fake = fake_at(home(), Faults::default());
    let robot = robot_of(&mut scene);
    robot.dashboard_port = fake.dashboard.port();
    robot.motion_port = fake.motion.port();
    robot.feedback_port = fake.feedback.port();
    scene.contact.descent_speed_mm_s = 5.0;
    scene.perception = Some(PerceptionScene {
        models: models.join("m2"),
        mirror: false,
    });
    let WorldConfig::Mg400(world) = &mut scene.world else {
        panic!("a robot scene")
    };
    let FrameSource::Sim(sim) = &mut world.frames else {
        panic!("synthetic frames")
    };
    let egg = tacpalm::fixtures::Fixtures::load(world.fixtures.as_ref().unwrap()).unwrap();
    **sim = egg.objects[0].in_world(sim);
    sim.arm_start = home();
    let run = run_robot(&scene, &fake);
    assert!(!run.report.touches.is_empty(), "{:?}", run.report.faults);
    assert!(
        run.report
            .touches
            .iter()
            .all(|t| t.estimate.model_set == "M2")
    );
    // A model trained on 24 frames may send the adjustment off the egg: the contact plugin's
    // stop at the z floor then ends the run. The robot path itself must not fail.
    let path_faults: Vec<&String> = run
        .report
        .faults
        .iter()
        .filter(|f| {
            ["mg400", "sensor", "perception"]
                .iter()
                .any(|s| f.starts_with(s))
        })
        .collect();
    assert!(path_faults.is_empty(), "{path_faults:?}");
    assert!(run.exit.is_some_and(|e| e.is_clean()));
    let floor = scene.contact.z_floor_mm;
    assert!(
        run.lowest_z_mm >= floor - 0.5,
        "below the floor: {}",
        run.lowest_z_mm
    );
    let first = &run.report.touches[0];
    assert!(
        (first.palm.z - (-40.0)).abs() < 5.0,
        "the first touch settled on the egg's top: {:?}",
        first.palm
    );
}
