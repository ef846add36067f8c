//! Published Bristol TacTip datasets open unchanged: small generated fixtures in the exact
//! shapes the lab publishes them in — the 331-pin edge set (`csv_train/` + `csv_val/`, each
//! with its own images, a quoted `obj_pose` column), the 127-pin MG400 set (`train/` +
//! `test/`, `image_name`, frames in `frames_bw/` beside, `meta.json` naming the recording
//! machine's folder) and a plain `train/` + `val/` set. Being of one shape each, they train a
//! one-shape set (`--model-set` left out) that `eval` scores on every learned axis.

use std::path::{Path, PathBuf};

use bevy_ecs::prelude::*;
use image::GrayImage;
use tacpalm::assemble::build_app;
use tacpalm::experiments::pose_estimation::{ALL_FRAMES, EvalArgs, ObjectScore, evaluate};
use tacpalm::scene::{PerceptionScene, Scene};
use tacpalm::training::{TrainArgs, train_model_set};
use tacpalm_core::{Palm, PoseEstimate};
use tacpalm_perception::PoseModel;
use tacpalm_perception::card::ModelCard;
use tacpalm_perception::dataset::{Dataset, PoseAxis, Table};
use tacpalm_perception::model_sets::{ModelSet, Target};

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

/// `train --model-set m2` reads the 331-pin layout. Asked for y, z and the edge angle, it
/// refuses z, which no class of the paper's sets learns (before, it dropped it in silence);
/// asked for y and the angle, what it refuses is the missing shape column, pointing to a
/// one-shape set, not the table.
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
    assert!(
        e.contains("names no object") && e.contains("--model-set single"),
        "{e}"
    );
}

/// `train` on a dataset of one shape with `--model-set` left out: one network, `pose`, that
/// learns every target asked for over its training range.
fn train_single(data: &Path, out: &Path, targets: &[&str]) -> ModelCard {
    let mut args = train_args(data, out);
    args.model_set = None;
    args.input = 32;
    args.epochs = 2;
    args.targets = targets.iter().map(|t| t.to_string()).collect();
    train_model_set(&args, "test".into()).unwrap()
}

/// `eval` of the one-shape set in `models` on `data`'s held-out split, written into `out`.
fn eval_single(models: &Path, data: &Path, out: &Path) -> ObjectScore {
    let scores = evaluate(&EvalArgs {
        models: vec![models.to_path_buf()],
        data: data.to_path_buf(),
        scene: "scenes/default.ron".into(),
        out: out.to_path_buf(),
        mirror: false,
        predictions: true,
    })
    .unwrap();
    scores["Single"][ALL_FRAMES]
}

/// The done-when of a dataset with no shape column: `train --targets pose_2,pose_3,pose_6`
/// trains, and `eval` reports y, z and yaw MAE; the edge angle spans the full circle here and
/// is learned as its sin and cos, the others over their range.
#[test]
fn a_331_pin_edge_set_trains_one_network_and_eval_scores_y_z_and_yaw() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("edge_2d");
    edge_331(&data, [18, 4]);
    let models = dir.path().join("models");
    let card = train_single(&data, &models, &["pose_2", "pose_3", "pose_6"]);
    assert_eq!(card.model_set, ModelSet::Single);
    assert_eq!(card.targets, ["pose_y", "pose_z", "pose_Rz"]);
    let [net] = &card.networks[..] else {
        panic!("one network: {:?}", card.networks)
    };
    assert_eq!(net.name, "pose");
    assert_eq!(net.config.outputs, 4, "y, z, and Rz as sin and cos");
    assert!(matches!(
        net.targets[..],
        [
            Target::Linear {
                axis: PoseAxis::Y,
                low: -6.0,
                high: 6.75
            },
            Target::Linear {
                axis: PoseAxis::Z,
                ..
            },
            Target::Turn { axis: PoseAxis::Rz }
        ]
    ));
    let set = models.join("single");
    let score = eval_single(&set, &data, &dir.path().join("eval"));
    assert_eq!(score.frames, 4);
    for mae in [score.y_mae_mm, score.z_mae_mm, score.yaw_mae_deg] {
        assert!(mae.is_some_and(|v| v.is_finite()), "{score:?}");
    }
    assert_eq!(
        (score.x_mae_mm, score.rx_mae_deg, score.ry_mae_deg),
        (None, None, None)
    );
    let table = std::fs::read_to_string(dir.path().join("eval/table2.csv")).unwrap();
    let mut lines = table.lines();
    assert_eq!(
        lines.next(),
        Some(
            "model_set,object,frames,shape_accuracy,x_mae_mm,y_mae_mm,z_mae_mm,rx_mae_deg,ry_mae_deg,yaw_mae_deg,sensor"
        )
    );
    assert!(
        lines.next().unwrap().starts_with("Single,all frames,4,,,"),
        "{table}"
    );
    let md = std::fs::read_to_string(dir.path().join("eval/table2.md")).unwrap();
    assert!(
        md.contains("| Y MAE (mm) | Z MAE (mm) | yaw MAE (°) |"),
        "{md}"
    );
    assert!(!md.contains("X MAE"), "{md}");
    assert!(dir.path().join("eval/fig10_single.png").is_file());
    // The set loads in a scene and estimates the pose with no class.
    let mut model = PoseModel::load(&set).unwrap();
    let guess = model.estimate(&GrayImage::new(128, 128)).unwrap();
    assert_eq!(guess.class_name, "pose");
    assert!(guess.estimate.z_mm.is_some() && guess.estimate.x_mm.is_none());
    assert!(model.estimate_mirrored(&GrayImage::new(128, 128)).is_err());
    let estimate = estimate_in_a_scene(&set);
    assert_eq!(
        (estimate.class.as_str(), estimate.model_set.as_str()),
        ("pose", "Single")
    );
    assert!(estimate.y_mm.is_some() && estimate.z_mm.is_some() && estimate.x_mm.is_none());
}

/// The palm's first pose estimate in the default scene with `set` as its perception; a scene
/// that would average it over mirrors, or adjust by its class, is refused.
fn estimate_in_a_scene(set: &Path) -> PoseEstimate {
    let mut scene = Scene::load(Path::new("scenes/default.ron")).unwrap();
    scene.perception = Some(PerceptionScene {
        models: set.to_path_buf(),
        mirror: true,
    });
    let Err(e) = build_app(&scene, "test") else {
        panic!("a Single set averaged over mirrors should be refused");
    };
    let e = e.to_string();
    assert!(e.contains("mirror: false"), "{e}");
    scene.perception = Some(PerceptionScene {
        models: set.to_path_buf(),
        mirror: false,
    });
    let mut app = build_app(&scene, "test").unwrap();
    app.finish();
    app.cleanup();
    for _ in 0..600 {
        app.update();
        let mut q = app
            .world_mut()
            .query_filtered::<&PoseEstimate, With<Palm>>();
        let estimate = q.single(app.world()).unwrap().clone();
        if !estimate.class.is_empty() {
            return estimate;
        }
    }
    panic!("no pose estimate in 600 frames");
}

/// The 127-pin MG400 set (256×256 binary frames in `frames_bw/`, angle ±45°-like): the angle
/// spans less than half a turn and is learned over its range, one output.
#[test]
fn a_127_pin_mg400_set_trains_with_its_narrow_angle_learned_over_its_range() {
    let dir = tempfile::tempdir().unwrap();
    mg400_127(dir.path(), [8, 3]);
    let models = dir.path().join("models");
    let card = train_single(dir.path(), &models, &["y", "Rz"]);
    let net = &card.networks[0];
    assert_eq!(net.config.outputs, 2);
    assert!(matches!(
        net.targets[..],
        [
            Target::Linear {
                axis: PoseAxis::Y,
                ..
            },
            Target::Linear {
                axis: PoseAxis::Rz,
                low: -170.0,
                ..
            }
        ]
    ));
    let score = eval_single(&models.join("single"), dir.path(), &dir.path().join("eval"));
    assert_eq!(score.frames, 3);
    assert!(score.y_mae_mm.is_some() && score.yaw_mae_deg.is_some() && score.z_mae_mm.is_none());
}

/// Left out, `--model-set` is a choice a dataset with objects must make; the options of a set
/// of classes are refused for a one-shape set, naming each.
#[test]
fn a_one_shape_set_refuses_what_only_classes_have() {
    let dir = tempfile::tempdir().unwrap();
    edge_331(dir.path(), [6, 2]);
    let mut args = train_args(dir.path(), &dir.path().join("models"));
    args.model_set = None;
    args.targets = vec!["y".into(), "Rz".into()];
    for (flag, change) in [
        (
            "--mirror-augment",
            (|a: &mut TrainArgs| a.mirror_augment = true) as fn(&mut TrainArgs),
        ),
        ("--shared-trunk", |a| a.shared_trunk = true),
        ("--edge-input", |a| a.edge_input = Some(64)),
        ("--networks", |a| a.networks = vec!["classifier".into()]),
    ] {
        let mut args = args.clone();
        change(&mut args);
        let e = format!("{:#}", train_model_set(&args, "test".into()).unwrap_err());
        assert!(
            e.contains(flag) && e.contains("one-shape set"),
            "{flag}: {e}"
        );
    }
    args.targets = vec!["y".into(), "pose_2".into()];
    let e = format!("{:#}", train_model_set(&args, "test".into()).unwrap_err());
    assert!(e.contains("twice"), "{e}");
    // Objects named: the user chooses.
    let csv = dir.path().join("csv_train/targets.csv");
    let text = std::fs::read_to_string(&csv)
        .unwrap()
        .replace("obj_pose", "object");
    std::fs::write(&csv, text).unwrap();
    args.targets = vec!["y".into()];
    let e = format!("{:#}", train_model_set(&args, "test".into()).unwrap_err());
    assert!(e.contains("choose --model-set m1, m2 or m3"), "{e}");
}
