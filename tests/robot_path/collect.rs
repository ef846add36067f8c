//! `tacpalm collect`, `calibrate contact` and `calibrate loss-of-contact` on a robot scene:
//! the paper's data collection and threshold calibrations through the MG400 plugin against the fake controller, frames
//! rendered at the poses it reports, labels from the commanded poses and the fixture file. A
//! collection stopped by a dropped connection and started again loses nothing and repeats
//! nothing.

use std::path::{Path, PathBuf};

use mg400::fake::Faults;
use tacpalm::commands::collect::{CollectArgs, collect};
use tacpalm::commands::collect_robot::collect_on_robot;
use tacpalm::experiments::calibrate::{ContactCalibrationArgs, LossCalibrationArgs};
use tacpalm::experiments::calibrate_robot::{
    calibrate_contact_on_robot, calibrate_loss_of_contact_on_robot,
};
use tacpalm::scene::{Scene, WorldConfig};
use tacpalm_core::Pose;
use tacpalm_perception::dataset::{Dataset, PoseAxis, Table};

use crate::support::{exclusive, fake_at, robot_of};

/// Two objects on their stands: one for training, one held out.
const FIXTURES: &str = "(objects: [
    (family: Hemisphere, size_mm: 50.0, x_mm: 305.0, y_mm: 0.0, yaw_deg: 0.0, top_z_mm: -75.0, split: Train),
    (family: Cuboid, size_mm: 60.0, x_mm: 305.0, y_mm: 10.0, yaw_deg: 30.0, top_z_mm: -60.0, split: Test),
])";

/// `scenes/robot_fake.ron` on the fake at `fake`'s ports, with the fixtures above (written
/// into `dir`) and a quicker descent.
fn scene(fake: &mg400::fake::FakeServer, dir: &Path) -> Scene {
    let mut scene = Scene::load(Path::new("scenes/robot_fake.ron")).unwrap();
    let path = dir.join("fixtures.ron");
    std::fs::write(&path, FIXTURES).unwrap();
    let robot = robot_of(&mut scene);
    robot.dashboard_port = fake.dashboard.port();
    robot.motion_port = fake.motion.port();
    robot.feedback_port = fake.feedback.port();
    robot.timeout_ms = 500;
    let WorldConfig::Mg400(world) = &mut scene.world else {
        panic!("a robot scene")
    };
    world.fixtures = Some(path);
    scene.contact.descent_speed_mm_s = 15.0;
    scene
}

fn args(out: PathBuf) -> CollectArgs {
    CollectArgs {
        sensor: Default::default(),
        sensors: Vec::new(),
        scene: "scenes/robot_fake.ron".into(),
        objects: None,
        train_per_object: 3,
        test_per_object: 2,
        scale: 1.0,
        depth: 3.0,
        depth_spread: 1.0,
        seed: 7,
        raw: false,
        out,
        object: None,
    }
}

/// Where the fake starts: over the stands, above the tallest top.
fn home() -> Pose {
    Pose::new(305.0, 0.0, -20.0, 0.0)
}

fn tables(out: &Path) -> (Table, Table) {
    match Dataset::open(out).unwrap() {
        Dataset::Split { train, held_out } => (train, held_out),
        Dataset::Single(_) => panic!("train/ and test/"),
    }
}

/// A table's labels, rounded to the micrometre and millidegree the file holds.
fn labels(table: &Table) -> Vec<(String, [Option<f64>; 6])> {
    table
        .samples
        .iter()
        .map(|s| (s.label.clone(), s.pose))
        .collect()
}

#[test]
fn collect_taps_each_fixture_through_the_robot_and_resumes_after_a_dropped_link() {
    let _machine = exclusive();
    let dir = tempfile::tempdir().unwrap();

    // One uninterrupted run.
    let fake = fake_at(home(), Faults::default());
    let clean = dir.path().join("clean");
    let summary = collect_on_robot(
        &args(clean.clone()),
        &scene(&fake, dir.path()),
        "test".into(),
    )
    .unwrap();
    assert_eq!((summary.written, summary.resumed), (5, 0));
    let received = fake.received();
    let moves = received
        .iter()
        .filter(|r| r.text.starts_with("MovL"))
        .count();
    // Per object down from the travel height and back up to it; per tap above, down, up.
    assert_eq!(moves, 2 * 2 + 5 * 3, "MovL sent");
    assert!(
        fake.lowest_z() > -75.0 - 4.5,
        "no deeper than the limit: {}",
        fake.lowest_z()
    );
    drop(fake);
    let (train, test) = tables(&clean);
    assert_eq!((train.samples.len(), test.samples.len()), (3, 2));
    for s in &train.samples {
        assert_eq!(s.label, "hemisphere-50");
        let (x, y, z) = (s.get(PoseAxis::X), s.get(PoseAxis::Y), s.get(PoseAxis::Z));
        assert!(x.is_some_and(|v| v.abs() <= 12.0) && y.is_some_and(|v| v.abs() <= 12.0));
        assert!(z.is_some_and(|d| (1.5..=4.0).contains(&d)), "depth {z:?}");
        assert!(s.load_image().is_ok_and(|i| i.dimensions() == (128, 128)));
    }
    for s in &test.samples {
        assert_eq!(s.label, "cuboid-60");
        assert!(s.get(PoseAxis::Rz).is_some_and(|yaw| yaw.abs() <= 180.0));
    }
    assert!(clean.join("train/meta.json").is_file());

    // A run whose command link drops mid-way stops, says to rerun, and the rerun goes on.
    let fake = fake_at(
        home(),
        Faults {
            drop_after_commands: Some(8),
            ..Faults::default()
        },
    );
    let resumed = dir.path().join("resumed");
    let e = collect_on_robot(
        &args(resumed.clone()),
        &scene(&fake, dir.path()),
        "test".into(),
    )
    .unwrap_err();
    assert!(format!("{e:#}").contains("rerun the same command"), "{e:#}");
    drop(fake);
    let fake = fake_at(home(), Faults::default());
    let summary = collect_on_robot(
        &args(resumed.clone()),
        &scene(&fake, dir.path()),
        "test".into(),
    )
    .unwrap();
    assert!(
        summary.resumed > 0 && summary.resumed + summary.written == 5,
        "{summary:?}"
    );
    // The same rows: poses from each row's own seed; a depth may differ where the limit
    // clamped it from another first touch.
    let (a, b) = (tables(&clean), tables(&resumed));
    for (x, y) in [(&a.0, &b.0), (&a.1, &b.1)] {
        let (x, y) = (labels(x), labels(y));
        assert_eq!(x.len(), y.len());
        for ((lx, px), (ly, py)) in x.iter().zip(&y) {
            assert_eq!(lx, ly);
            for axis in [PoseAxis::X, PoseAxis::Y, PoseAxis::Rz] {
                assert_eq!(px[axis as usize], py[axis as usize], "{axis:?}");
            }
            let (dz0, dz1) = (px[2].unwrap(), py[2].unwrap());
            assert!((dz0 - dz1).abs() < 0.5, "{dz0} vs {dz1}");
        }
    }
}

#[test]
fn a_robot_scene_without_fixtures_is_refused_saying_what_to_add() {
    let dir = tempfile::tempdir().unwrap();
    let mut a = args(dir.path().join("out"));
    a.scene = dir.path().join("robot.ron");
    let text = std::fs::read_to_string("scenes/robot_fake.ron")
        .unwrap()
        .replace("fixtures: \"fixtures/paper_set.ron\",", "")
        .replace(
            "../assets",
            &format!("{}/assets", env!("CARGO_MANIFEST_DIR")),
        );
    std::fs::write(&a.scene, text).unwrap();
    let e = collect(&a, "test".into()).unwrap_err();
    assert!(format!("{e:#}").contains("names no fixture file"), "{e:#}");
}

#[test]
fn calibrate_contact_taps_the_training_fixtures_through_the_robot() {
    let _machine = exclusive();
    let dir = tempfile::tempdir().unwrap();
    let fake = fake_at(home(), Faults::default());
    let args = ContactCalibrationArgs {
        sensor: Default::default(),
        scene: "scenes/robot_fake.ron".into(),
        objects: None,
        contacts: 3,
        depth: 3.0,
        seed: 3,
        output: dir.path().join("contact.ron"),
    };
    let cal = calibrate_contact_on_robot(&args, &scene(&fake, dir.path()), "test".into()).unwrap();
    assert_eq!(cal.objects, ["hemisphere-50"], "training fixtures only");
    assert_eq!(cal.samples, 3);
    let free = cal.free_ssim_mean.unwrap();
    assert!(
        cal.threshold > 0.0 && cal.threshold < free - 0.05,
        "{cal:?}"
    );
    let touch = cal.touch_depth_mm.unwrap();
    assert!(
        touch > 0.0 && touch < 3.0,
        "first touch {touch} mm past the top"
    );
    assert!(fake.lowest_z() > -75.0 - 4.5, "no deeper than the limit");
    assert!(args.output.is_file());
}

#[test]
fn calibrate_loss_of_contact_runs_the_strategy_from_free_starts_and_rises_after_each() {
    let _machine = exclusive();
    let dir = tempfile::tempdir().unwrap();
    let fake = fake_at(home(), Faults::default());
    let args = LossCalibrationArgs {
        sensor: Default::default(),
        scene: "scenes/robot_fake.ron".into(),
        objects: None,
        trials: 2,
        gap: 4.0,
        seed: 3,
        output: dir.path().join("loss.ron"),
    };
    let started = std::time::Instant::now();
    let cal =
        calibrate_loss_of_contact_on_robot(&args, scene(&fake, dir.path()), "test".into()).unwrap();
    assert_eq!(cal.objects, ["hemisphere-50"], "training fixtures only");
    assert!((1..=2).contains(&cal.samples), "{cal:?}");
    assert!(cal.threshold > 0.0 && cal.threshold < 0.95, "{cal:?}");
    // The depth at the grasp pose, from the arm's z against the fixture's top: the touch's
    // target depth, 3 mm.
    assert!((cal.depth_mm - 3.0).abs() < 0.5, "{cal:?}");
    assert!(fake.lowest_z() > -75.0 - 4.5, "no deeper than the limit");
    // Each trial's app started free (the skin check would have stopped it otherwise) and the
    // palm rose to the travel height (40 mm above the tallest top, -60 mm) after the last.
    let end = fake.pose();
    assert!((end.z - (-20.0)).abs() < 0.5, "ends at {end:?}");
    // Three apps per trial (approach, strategy, rise), each enabling the robot once.
    let enables = fake
        .received()
        .iter()
        .filter(|r| r.text.starts_with("EnableRobot"))
        .count();
    assert_eq!(enables, 3 * 2, "took {:?}", started.elapsed());
    assert!(args.output.is_file());
}

#[test]
fn an_object_named_out_of_the_fixture_order_is_refused_before_anything_moves() {
    let dir = tempfile::tempdir().unwrap();
    // No controller: the refusal comes before the app connects.
    let fake = fake_at(home(), Faults::default());
    let mut scene = scene(&fake, dir.path());
    drop(fake);
    let path = dir.path().join("two.ron");
    std::fs::write(&path, FIXTURES.replace("split: Test", "split: Train")).unwrap();
    let WorldConfig::Mg400(world) = &mut scene.world else {
        panic!("a robot scene")
    };
    world.fixtures = Some(path);
    let mut a = args(dir.path().join("out"));
    a.object = Some("cuboid-60".into());
    let e = collect_on_robot(&a, &scene, "test".into()).unwrap_err();
    let e = format!("{e:#}");
    assert!(
        e.contains("fixture file's order") && e.contains("hemisphere-50"),
        "{e}"
    );
}
