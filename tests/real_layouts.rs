//! Published Bristol TacTip datasets open unchanged: small generated fixtures in the exact
//! shapes the lab publishes them in — the 331-pin edge set (`csv_train/` + `csv_val/`, each
//! with its own images, a quoted `obj_pose` column), the 127-pin MG400 set (`train/` +
//! `test/`, `image_name`, frames in `frames_bw/` beside, `meta.json` naming the recording
//! machine's folder) and a plain `train/` + `val/` set.

use std::path::{Path, PathBuf};

use image::GrayImage;
use tacpalm::training::train_model_set;
use tacpalm_perception::dataset::{Dataset, PoseAxis, Table};

mod common;

use common::training::train_args;

/// A binary frame of `px`×`px`, different for each `i`.
fn frame(px: u32, i: usize) -> GrayImage {
    GrayImage::from_fn(px, px, |x, y| {
        image::Luma([if (x + y + i as u32) % 7 < 3 { 255 } else { 0 }])
    })
}

/// Writes `n` frames named `image_{i}.png` into `folder`.
fn frames(folder: &Path, n: usize, px: u32) {
    std::fs::create_dir_all(folder).unwrap();
    for i in 0..n {
        frame(px, i)
            .save(folder.join(format!("image_{}.png", i + 1)))
            .unwrap();
    }
}

/// Row `i`'s pose (x, y, z mm; Rx, Ry, Rz degrees): an edge at offset y, depth z, angle Rz.
fn pose(i: usize) -> [f64; 6] {
    let i = i as f64;
    [
        0.0,
        -6.0 + i * 0.75,
        3.0 + i * 0.125,
        0.0,
        0.0,
        -170.0 + i * 20.5,
    ]
}

/// The 331-pin edge layout: `csv_train/` + `csv_val/`, each with its own `images/`, columns
/// `sensor_image,obj_pose,pose_1…pose_6,move_1…move_6` with a quoted `obj_pose`.
fn edge_331(dir: &Path, counts: [usize; 2]) {
    for (split, n) in ["csv_train", "csv_val"].into_iter().zip(counts) {
        let folder = dir.join(split);
        frames(&folder.join("images"), n, 128);
        let mut csv = String::from(
            "sensor_image,obj_pose,pose_1,pose_2,pose_3,pose_4,pose_5,pose_6,\
             move_1,move_2,move_3,move_4,move_5,move_6\n",
        );
        for i in 0..n {
            let p = pose(i);
            csv.push_str(&format!(
                "image_{}.png,\"[0, 0, 0, 0, 0, -48]\",{},{},{},{},{},{},0,0,0,0,0,0\n",
                i + 1,
                p[0],
                p[1],
                p[2],
                p[3],
                p[4],
                p[5]
            ));
        }
        std::fs::write(folder.join("targets.csv"), csv).unwrap();
    }
}

/// The 127-pin MG400 layout: `train/` + `test/` tables with `image_name` and named pose
/// columns, the frames (256×256, binary) in `frames_bw/` beside them, and each split's
/// `meta.json` naming the recording machine's frames folder.
fn mg400_127(dir: &Path, counts: [usize; 2]) {
    frames(&dir.join("frames_bw"), counts[0] + counts[1], 256);
    let mut first = 0;
    for (split, n) in ["train", "test"].into_iter().zip(counts) {
        let folder = dir.join(split);
        std::fs::create_dir_all(&folder).unwrap();
        std::fs::write(
            folder.join("meta.json"),
            r#"{"image_dir": "/home/lab/data/edge_2d/frames_bw", "robot": "MG400", "sensor": "tactip-127"}"#,
        )
        .unwrap();
        let mut csv = String::from(
            "image_name,pose_id,pose_x,pose_y,pose_z,pose_Rx,pose_Ry,pose_Rz,sensor_video\n",
        );
        for i in first..first + n {
            let p = pose(i);
            csv.push_str(&format!(
                "image_{}.png,{},{},{},{},{},{},{},video_{}.mp4\n",
                i + 1,
                i + 1,
                p[0],
                p[1],
                p[2],
                p[3],
                p[4],
                p[5],
                i + 1
            ));
        }
        first += n;
        std::fs::write(folder.join("targets.csv"), csv).unwrap();
    }
}

/// A plain `train/` + `val/` layout, each split with `targets.csv` and `images/`.
fn plain(dir: &Path, counts: [usize; 2]) {
    for (split, n) in ["train", "val"].into_iter().zip(counts) {
        let folder = dir.join(split);
        frames(&folder.join("images"), n, 16);
        let mut csv = String::from("sensor_image,pose_y,pose_Rz\n");
        for i in 0..n {
            let p = pose(i);
            csv.push_str(&format!("image_{}.png,{},{}\n", i + 1, p[1], p[5]));
        }
        std::fs::write(folder.join("targets.csv"), csv).unwrap();
    }
}

/// The training and held-out tables of the dataset in `dir`.
fn open_split(dir: &Path) -> (Table, Table) {
    match Dataset::open(dir).unwrap() {
        Dataset::Split { train, held_out } => (train, held_out),
        Dataset::Single(_) => panic!("{}: a split dataset", dir.display()),
    }
}

/// Checks a table's size, axes, that it has no labels, and its poses against `pose(first + i)`.
fn check(table: &Table, n: usize, first: usize, axes: &[PoseAxis], images: &Path) {
    assert_eq!(table.samples.len(), n, "{}", table.source.display());
    assert_eq!(table.axes, axes);
    for (i, s) in table.samples.iter().enumerate() {
        assert_eq!(s.label, "", "no object column: no label");
        assert!(s.image.starts_with(images), "{:?} in {:?}", s.image, images);
        let truth = pose(first + i);
        for &a in axes {
            assert_eq!(s.get(a), Some(truth[a as usize]), "{a:?} of row {i}");
        }
        assert!(s.load_image().is_ok());
    }
}

#[test]
fn the_331_pin_edge_layout_opens_with_its_own_images_per_split() {
    let dir = tempfile::tempdir().unwrap();
    edge_331(dir.path(), [5, 3]);
    let (train, held_out) = open_split(dir.path());
    check(
        &train,
        5,
        0,
        &PoseAxis::ALL,
        &dir.path().join("csv_train/images"),
    );
    check(
        &held_out,
        3,
        0,
        &PoseAxis::ALL,
        &dir.path().join("csv_val/images"),
    );
}

#[test]
fn the_127_pin_mg400_layout_finds_its_frames_beside_the_splits() {
    let dir = tempfile::tempdir().unwrap();
    mg400_127(dir.path(), [4, 2]);
    let (train, held_out) = open_split(dir.path());
    let frames_bw: PathBuf = dir.path().join("frames_bw");
    check(&train, 4, 0, &PoseAxis::ALL, &frames_bw);
    check(&held_out, 2, 4, &PoseAxis::ALL, &frames_bw);
    assert_eq!(held_out.samples[0].image, frames_bw.join("image_5.png"));
}

#[test]
fn a_plain_train_and_val_layout_opens() {
    let dir = tempfile::tempdir().unwrap();
    plain(dir.path(), [3, 2]);
    let (train, held_out) = open_split(dir.path());
    let axes = [PoseAxis::Y, PoseAxis::Rz];
    check(&train, 3, 0, &axes, &dir.path().join("train/images"));
    check(&held_out, 2, 0, &axes, &dir.path().join("val/images"));
}

/// `train` reads the 331-pin layout. Asked for y, z and the edge angle, it refuses z, which no
/// class of the paper's sets learns (before, it dropped it in silence); asked for y and the
/// angle, what it refuses is the missing shape column (a dataset of one shape, which `train`
/// does not take yet), not the table.
#[test]
fn train_reads_the_331_pin_layout_and_refuses_only_what_it_cannot_learn() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("edge_2d");
    edge_331(&data, [8, 2]);
    let mut args = train_args(&data, &dir.path().join("models"));
    args.targets = vec!["pose_2".into(), "pose_3".into(), "pose_6".into()];
    let e = format!("{:#}", train_model_set(&args, "test".into()).unwrap_err());
    assert!(
        e.contains("pose_z") && e.contains("no class of M2 learns"),
        "{e}"
    );
    args.targets = vec!["pose_2".into(), "pose_6".into()];
    let e = format!("{:#}", train_model_set(&args, "test".into()).unwrap_err());
    assert!(
        !e.contains("is not a number") && !e.contains("cells where"),
        "{e}"
    );
    assert!(e.contains("names no known shape"), "{e}");
}
