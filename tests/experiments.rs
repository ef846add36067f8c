//! The calibration and the light-contact experiment, end to end at reduced scale.

use std::path::PathBuf;

use tacpalm::calibration::Calibration;
use tacpalm::experiments::calibrate::{ContactCalibrationArgs, calibrate_contact};
use tacpalm::experiments::light_contact::{LightContactArgs, light_contact};
use tacpalm::experiments::trial_args::TrialArgs;

const OBJECTS: &str = r#"(objects: [
    (family: Hemisphere, size_mm: 50.0, split: Train),
    (family: Cuboid, size_mm: 60.0, split: Train),
    (family: Hemisphere, size_mm: 45.0, split: Test),
    (family: CurvedEdge, size_mm: 60.0, split: Test),
])"#;

fn objects_file(dir: &std::path::Path) -> PathBuf {
    let p = dir.join("objects.ron");
    std::fs::write(&p, OBJECTS).unwrap();
    p
}

#[test]
fn calibration_writes_a_usable_threshold() {
    let dir = tempfile::tempdir().unwrap();
    let output = dir.path().join("cal").join("contact.ron");
    let args = ContactCalibrationArgs {
        sensor: Default::default(),
        scene: "scenes/default.ron".into(),
        objects: Some(objects_file(dir.path())),
        contacts: 4,
        depth: 3.0,
        seed: 5,
        output: output.clone(),
    };
    let cal = calibrate_contact(&args, "test".into()).unwrap();
    assert_eq!(cal.samples, 8);
    assert_eq!(cal.objects, ["hemisphere-50", "cuboid-60"]);
    assert!(cal.threshold > 0.0 && cal.threshold < 1.0);
    let (touch, free_min) = (cal.touch_threshold.unwrap(), cal.free_ssim_min.unwrap());
    assert!(touch > cal.threshold && touch < free_min);
    assert!(cal.touch_depth_mm.is_some_and(|d| d > 0.0 && d < 2.0));
    assert_eq!(Calibration::load(&output).unwrap(), cal);
}

fn run(scene: &str, dir: &std::path::Path) -> tacpalm::experiments::light_contact::Summary {
    let args = LightContactArgs {
        trial: TrialArgs {
            sensor: Default::default(),
            mirror: None,
            scene: scene.into(),
            runs: 3,
            seed: 9,
            out: dir.join("out"),
        },
        objects: Some(objects_file(dir)),
        gap: vec![3.0, 10.0],
        edge_x: vec![0.0, 12.0],
    };
    let (rows, summary) = light_contact(&args).unwrap();
    assert_eq!(rows.len(), 6);
    for f in ["trials.csv", "summary.json", "depths.png"] {
        assert!(dir.join("out").join(f).is_file(), "{f} written");
    }
    summary
}

#[test]
fn touch_then_press_lands_every_trial_in_the_ideal_range() {
    let dir = tempfile::tempdir().unwrap();
    let s = run("scenes/default.ron", dir.path());
    assert_eq!(s.detected, s.trials);
    assert_eq!(s.false_detections, 0);
    assert_eq!(s.within_ideal, s.trials, "{s:?}");
    assert!(s.max_indentation_mm <= 4.0, "{s:?}");
}

#[test]
fn the_paper_threshold_never_fires_before_the_skin_touches() {
    let dir = tempfile::tempdir().unwrap();
    let s = run("scenes/paper_threshold.ron", dir.path());
    assert_eq!(s.false_detections, 0);
    assert!(s.detected > 0);
    assert!(s.min_depth_mm > 1.0, "{s:?}");
}

#[test]
fn the_shipped_objects_file_is_the_built_in_paper_set() {
    let set =
        tacpalm::experiments::load_objects(Some(std::path::Path::new("assets/objects/paper.ron")))
            .unwrap();
    assert_eq!(set, tacpalm_sim::objects::ObjectSet::paper());
}

#[test]
fn pose_adjustment_runs_the_strategy_and_measures_it() {
    use tacpalm::experiments::pose_adjustment::{PoseAdjustmentArgs, pose_adjustment};
    let dir = tempfile::tempdir().unwrap();
    let args = PoseAdjustmentArgs {
        trial: TrialArgs {
            sensor: Default::default(),
            mirror: None,
            scene: "scenes/adjust_egg.ron".into(),
            runs: 2,
            seed: 3,
            out: dir.path().join("out"),
        },
        objects: vec!["ellipsoid-70".into(), "cuboid-60".into()],
        gap: 4.0,
        paper_pass: false,
    };
    let (rows, summaries) = pose_adjustment(&args).unwrap();
    assert_eq!(rows.len(), 4);
    for f in ["runs.csv", "summary.json", "pose-adjustment.png"] {
        assert!(dir.path().join("out").join(f).is_file(), "{f} written");
    }
    // Every curved run has its initial error and improves on it; the box is measured.
    for r in rows.iter().filter(|r| r.object == "ellipsoid-70") {
        assert!(r.offset_mm.len() >= 2, "{r:?}");
        assert!(r.offset_mm.last() < r.offset_mm.first(), "{r:?}");
    }
    let box_summary = &summaries.objects[1];
    assert_eq!(box_summary.reached, 2, "{box_summary:?}");
    assert!(
        box_summary
            .width_error_mm
            .is_some_and(|(mean, _)| mean < 3.0)
    );
    for s in &summaries.objects {
        assert!(s.max_indentation_mm <= 4.0, "{s:?}");
    }
    // A scene without a strategy is refused with a pointer to one that has it.
    let bad = PoseAdjustmentArgs {
        trial: TrialArgs {
            sensor: Default::default(),
            mirror: None,
            scene: "scenes/default.ron".into(),
            ..args.trial.clone()
        },
        ..args
    };
    let e = pose_adjustment(&bad).unwrap_err().to_string();
    assert!(e.contains("strategy") && e.contains("adjust_egg"), "{e}");
}

#[test]
fn loss_of_contact_calibration_averages_ssim_at_the_grasp_pose() {
    use tacpalm::calibration::CalibrationKind;
    use tacpalm::experiments::calibrate::{LossCalibrationArgs, calibrate_loss_of_contact};
    let dir = tempfile::tempdir().unwrap();
    let output = dir.path().join("loss.ron");
    let args = LossCalibrationArgs {
        sensor: Default::default(),
        scene: "scenes/adjust_egg.ron".into(),
        objects: Some(objects_file(dir.path())),
        trials: 2,
        gap: 4.0,
        seed: 5,
        output: output.clone(),
    };
    let cal = calibrate_loss_of_contact(&args, "test".into()).unwrap();
    assert_eq!(cal.kind, CalibrationKind::LossOfContact);
    assert_eq!(cal.objects, ["hemisphere-50", "cuboid-60"]);
    assert!(cal.samples >= 2 && cal.samples <= 4, "{cal:?}");
    assert!(cal.threshold > 0.0 && cal.threshold < 1.0, "{cal:?}");
    assert!(cal.depth_mm > 2.0 && cal.depth_mm < 4.0, "{cal:?}");
    assert!(cal.touch_threshold.is_none());
    assert_eq!(Calibration::load(&output).unwrap(), cal);
    // A scene may take it as its loss threshold, but not as its touch calibration.
    let mut scene =
        tacpalm::scene::Scene::load(std::path::Path::new("scenes/default.ron")).unwrap();
    scene.contact.loss_threshold =
        Some(tacpalm::scene::ThresholdSource::Calibrated(output.clone()));
    let config = scene.contact_config("test").unwrap();
    assert!((config.loss_threshold.unwrap().get() - cal.threshold).abs() < 1e-12);
    scene.contact.touch.as_mut().unwrap().calibration = output;
    let e = scene.contact_config("test").unwrap_err().to_string();
    assert!(
        e.contains("no touch threshold") && e.contains("calibrate contact"),
        "{e}"
    );
}

#[test]
fn trials_run_on_the_sensor_asked_for_and_name_it() {
    use tacpalm::experiments::pose_adjustment::{PoseAdjustmentArgs, pose_adjustment};
    use tacpalm::sensor_choice::SensorArg;
    let dir = tempfile::tempdir().unwrap();
    let on = |sensor: Option<u64>, out: &str| PoseAdjustmentArgs {
        trial: TrialArgs {
            sensor: SensorArg { sensor },
            mirror: Some(false),
            scene: "scenes/adjust_egg.ron".into(),
            runs: 1,
            seed: 3,
            out: dir.path().join(out),
        },
        objects: vec!["ellipsoid-70".into()],
        gap: 4.0,
        paper_pass: false,
    };
    let (nominal, named) = pose_adjustment(&on(None, "a")).unwrap();
    let (drawn, drawn_named) = pose_adjustment(&on(Some(2), "b")).unwrap();
    assert_eq!(named.sensor, "nominal sensor");
    assert_eq!(drawn_named.sensor, "drawn sensor 2");
    let json = std::fs::read_to_string(dir.path().join("b/summary.json")).unwrap();
    assert!(json.contains("\"sensor\": \"drawn sensor 2\""), "{json}");
    // The same start, seen by another sensor, is estimated otherwise.
    assert_eq!(
        nominal[0].offset_mm[0], drawn[0].offset_mm[0],
        "the same start"
    );
    assert_ne!(nominal[0].offset_mm.get(1), drawn[0].offset_mm.get(1));
}
