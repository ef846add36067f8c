//! `collect` end to end at small scale: Bristol layout, labels within Table 1, resumable.

use std::path::Path;

use tacpalm::commands::collect::{CollectArgs, collect};
use tacpalm_perception::dataset::{Dataset, PoseAxis, TARGETS_FILE, needs_preprocessing};

fn args(out: &Path, objects: &Path) -> CollectArgs {
    CollectArgs {
        sensor: Default::default(),
        sensors: Vec::new(),
        scene: "scenes/default.ron".into(),
        objects: Some(objects.to_path_buf()),
        train_per_object: 12,
        test_per_object: 5,
        scale: 1.0,
        depth: 3.0,
        depth_spread: 1.0,
        seed: 3,
        raw: false,
        out: out.to_path_buf(),
        object: None,
    }
}

#[test]
fn collects_a_bristol_dataset_that_resumes_identically() {
    let dir = tempfile::tempdir().unwrap();
    let objects = dir.path().join("objects.ron");
    std::fs::write(
        &objects,
        "(objects: [(family: Ellipsoid, size_mm: 80.0, split: Train), (family: Cuboid, size_mm: 40.0, split: Train), (family: CurvedEdge, size_mm: 60.0, split: Test)])",
    )
    .unwrap();
    let out = dir.path().join("data");
    let s = collect(&args(&out, &objects), "test".into()).unwrap();
    assert_eq!((s.written, s.resumed), (29, 0));
    assert!(out.join("collection.ron").is_file());

    let Dataset::Split { train, held_out } = Dataset::open(&out).unwrap() else {
        panic!("train/ and test/ folders")
    };
    assert_eq!(train.samples.len(), 24);
    assert_eq!(held_out.samples.len(), 5);
    assert_eq!(
        train.axes,
        [PoseAxis::X, PoseAxis::Y, PoseAxis::Z, PoseAxis::Rz]
    );
    for s in train.samples.iter().chain(&held_out.samples) {
        let depth = s.get(PoseAxis::Z).unwrap();
        assert!((2.0..=4.0).contains(&depth), "{depth}");
        assert!(s.get(PoseAxis::X).unwrap().abs() <= 12.0);
        let yaw = s.get(PoseAxis::Rz).unwrap();
        if s.label.starts_with("ellipsoid") {
            assert!((-90.0..90.0).contains(&yaw), "{yaw}");
        } else {
            assert_eq!(s.get(PoseAxis::Y), Some(0.0), "edges: Y is held");
        }
        assert!(
            !needs_preprocessing(&s.load_image().unwrap()),
            "frames are 128×128 binary"
        );
    }
    assert_eq!(held_out.samples[0].label, "curved-edge-60");

    // Interrupt: cut the training table mid-row, drop the test table; the rerun completes both
    // and writes exactly the same data.
    let train_csv = out.join("train").join(TARGETS_FILE);
    let full = std::fs::read_to_string(&train_csv).unwrap();
    let test_full = std::fs::read_to_string(out.join("test").join(TARGETS_FILE)).unwrap();
    std::fs::write(&train_csv, &full[..full.len() / 2]).unwrap();
    std::fs::remove_file(out.join("test").join(TARGETS_FILE)).unwrap();
    let s = collect(&args(&out, &objects), "test".into()).unwrap();
    assert!(s.resumed > 0 && s.resumed < 24, "{s:?}");
    assert_eq!(std::fs::read_to_string(&train_csv).unwrap(), full);
    assert_eq!(
        std::fs::read_to_string(out.join("test").join(TARGETS_FILE)).unwrap(),
        test_full
    );
}

#[test]
fn a_collection_on_several_sensors_takes_them_in_turn() {
    use tacpalm::sensor_choice::SensorPick;
    let dir = tempfile::tempdir().unwrap();
    let objects = dir.path().join("objects.ron");
    std::fs::write(
        &objects,
        "(objects: [(family: Ellipsoid, size_mm: 80.0, split: Train), (family: CurvedEdge, size_mm: 60.0, split: Test)])",
    )
    .unwrap();
    let frames = |out: &Path| -> Vec<Vec<u8>> {
        let Dataset::Split { train, .. } = Dataset::open(out).unwrap() else {
            panic!("train/ and test/ folders")
        };
        train
            .samples
            .iter()
            .map(|s| s.load_image().unwrap().into_raw())
            .collect()
    };
    let nominal = dir.path().join("nominal");
    collect(&args(&nominal, &objects), "test".into()).unwrap();
    let drawn = dir.path().join("drawn-4");
    let mut one = args(&drawn, &objects);
    one.sensor.sensor = Some(4);
    collect(&one, "test".into()).unwrap();
    let mixed = dir.path().join("mixed");
    let mut both = args(&mixed, &objects);
    both.sensors = vec![SensorPick(None), SensorPick(Some(4))];
    collect(&both, "test".into()).unwrap();

    let (n, d, m) = (frames(&nominal), frames(&drawn), frames(&mixed));
    assert_eq!(m.len(), 12);
    for k in 0..m.len() {
        let (same, other) = if k % 2 == 0 { (&n, &d) } else { (&d, &n) };
        assert!(m[k] == same[k], "frame {k} is its turn's sensor's");
        assert!(m[k] != other[k], "frame {k} is not the other sensor's");
    }
    let record = std::fs::read_to_string(mixed.join("collection.ron")).unwrap();
    assert!(
        record.contains("nominal sensor, drawn sensor 4 in turn"),
        "{record}"
    );
}
