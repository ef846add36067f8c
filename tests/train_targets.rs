//! Every target `--targets` names is learned, or `train` refuses it with the reason: no class
//! of the model set learns it, the dataset has no such column, or it has one value in every
//! row. None is dropped in silence.

use std::path::Path;

use image::GrayImage;
use tacpalm::training::train_model_set;

mod common;

use common::training::train_args;

/// A four-row dataset in `dir` with the pose columns `header` (after the image and object
/// columns) and the rows' pose cells `rows`.
fn dataset(dir: &Path, header: &str, rows: &[&str]) -> std::path::PathBuf {
    let data = dir.join("data");
    std::fs::create_dir_all(data.join("images")).unwrap();
    let mut csv = format!("sensor_image,object,{header}\n");
    for (n, row) in rows.iter().enumerate() {
        GrayImage::new(8, 8)
            .save(data.join("images").join(format!("image_{n}.png")))
            .unwrap();
        csv.push_str(&format!("image_{n}.png,ellipsoid-70,{row}\n"));
    }
    std::fs::write(data.join("targets.csv"), csv).unwrap();
    data
}

fn refusal(data: &Path, out: &Path, targets: &[&str]) -> String {
    let mut args = train_args(data, out);
    args.targets = targets.iter().map(|t| t.to_string()).collect();
    match train_model_set(&args, "test".into()) {
        Ok(_) => panic!("training {targets:?} should be refused"),
        Err(e) => format!("{e:#}"),
    }
}

#[test]
fn a_target_no_class_learns_is_refused_before_any_work() {
    let dir = tempfile::tempdir().unwrap();
    let data = dataset(dir.path(), "pose_x,pose_z", &["1,3", "2,4", "3,3", "4,5"]);
    let e = refusal(&data, &dir.path().join("out"), &["x", "pose_3"]);
    assert!(
        e.contains("pose_z") && e.contains("no class of M2 learns"),
        "{e}"
    );
    assert!(e.contains("pose_x, pose_y, pose_Rz"), "{e}");
}

#[test]
fn a_target_the_dataset_lacks_is_refused_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let data = dataset(dir.path(), "pose_x", &["1", "2", "3", "4"]);
    let e = refusal(&data, &dir.path().join("out"), &["x", "Rz"]);
    assert!(
        e.contains("pose_Rz") && e.contains("targets.csv") && e.contains("no such column"),
        "{e}"
    );
}

#[test]
fn a_constant_target_is_refused_with_its_value() {
    let dir = tempfile::tempdir().unwrap();
    let data = dataset(dir.path(), "pose_x,pose_y", &["0,1", "0,2", "0,3", "0,4"]);
    let e = refusal(&data, &dir.path().join("out"), &["pose_1", "pose_2"]);
    assert!(
        e.contains("pose_x") && e.contains("0 in every row") && e.contains("nothing to learn"),
        "{e}"
    );
}
