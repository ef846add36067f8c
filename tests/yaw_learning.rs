//! The network learns the full-circle edge angle of a real TacTip edge set as the lab's
//! PyTorch network does (issue 36): on a small stand-in of the 331-pin edge set
//! (`tacpalm stand-in edge`, 64×64), trained with the reference's recipe (Adam 1e-3 halved after
//! 2 epochs without improvement, batch 32, targets scaled to [−1, 1], the angle as (sin, cos)),
//! the held-out edge angle error must be small after 8 epochs. With the He-normal weights the
//! network was seeded with before, it was 9° here (and 25° at Adam 1e-4); PyTorch's default
//! initialisation gives 4°.

use std::path::Path;

use candle_core::{Device, Tensor};
use tacpalm::commands::stand_in::{EdgeArgs, Layout, stand_in_edge};
use tacpalm::training::load_frames;
use tacpalm_perception::dataset::{Dataset, PoseAxis, Table};
use tacpalm_perception::mirror::Mirror;
use tacpalm_perception::net::{Activation, NetConfig};
use tacpalm_perception::train::{Objective, TrainOptions, View, predict, train_views};
use tacpalm_sensor::preprocess::Preprocessing;

fn stand_in(out: &Path, layout: Layout, counts: (usize, usize), px: u32) {
    stand_in_edge(&EdgeArgs {
        out: out.to_path_buf(),
        layout,
        train: counts.0,
        test: counts.1,
        seed: 3,
        offset_mm: 6.0,
        depth_mm: vec![3.0, 5.0],
        angle_deg: 180.0,
        px: Some(px),
        scene: "scenes/default.ron".into(),
    })
    .expect("the stand-in renders");
}

fn range(t: &Table, axis: PoseAxis) -> (f64, f64) {
    let values = t.samples.iter().map(|s| s.get(axis).expect("labelled"));
    values.fold((f64::MAX, f64::MIN), |(lo, hi), v| (lo.min(v), hi.max(v)))
}

/// Offset and depth scaled to [−1, 1] by the training range, the edge angle as (sin, cos).
fn targets(t: &Table, y: (f64, f64), z: (f64, f64)) -> Tensor {
    let scaled = |v: f64, (lo, hi): (f64, f64)| (2.0 * (v - lo) / (hi - lo) - 1.0) as f32;
    let rows: Vec<f32> = t
        .samples
        .iter()
        .flat_map(|s| {
            let angle = s.get(PoseAxis::Rz).expect("an angle").to_radians();
            [
                scaled(s.get(PoseAxis::Y).expect("an offset"), y),
                scaled(s.get(PoseAxis::Z).expect("a depth"), z),
                angle.sin() as f32,
                angle.cos() as f32,
            ]
        })
        .collect();
    Tensor::from_vec(rows, (t.samples.len(), 4), &Device::Cpu).expect("targets")
}

#[test]
fn the_stand_in_is_a_published_layout_labelled_with_what_was_rendered() {
    let dir = tempfile::tempdir().expect("a temporary folder");
    for (layout, name, held_out) in [
        (Layout::Edge331, "edge", "csv_val"),
        (Layout::Mg400, "mg400", "test"),
    ] {
        let out = dir.path().join(name);
        stand_in(&out, layout, (6, 3), 64);
        assert!(!dir.path().join(format!("{name}.partial")).exists());
        assert!(out.join(held_out).join("targets.csv").is_file());
        let Dataset::Split { train, held_out } = Dataset::open(&out).expect("it opens") else {
            panic!("{name}: a training and a held-out split");
        };
        assert_eq!((train.samples.len(), held_out.samples.len()), (6, 3));
        for s in train.samples.iter().chain(&held_out.samples) {
            assert!(
                s.label.is_empty(),
                "a dataset of one shape: no object column"
            );
            let (y, z, rz) = (
                s.get(PoseAxis::Y).unwrap(),
                s.get(PoseAxis::Z).unwrap(),
                s.get(PoseAxis::Rz).unwrap(),
            );
            assert!(y.abs() <= 6.0 + 1e-3 && (3.0 - 1e-3..=5.0 + 1e-3).contains(&z));
            assert!((-180.0..=180.0).contains(&rz), "{rz}");
            assert_eq!(s.get(PoseAxis::X), Some(0.0));
            let frame = s.load_image().expect("a frame");
            assert_eq!(frame.dimensions(), (64, 64));
            assert!(frame.pixels().all(|p| p[0] == 0 || p[0] == 255), "binary");
        }
    }
    let text = std::fs::read_to_string(dir.path().join("edge/csv_train/targets.csv")).unwrap();
    assert!(
        text.starts_with("sensor_image,obj_pose,pose_1,pose_2,pose_3,pose_4,pose_5,pose_6,move_1")
            && text.contains(",\"[0, 0, 0, 0, 0, -48]\","),
        "{text}"
    );
    // The same seed renders the same set; a finished one is never overwritten.
    let again = dir.path().join("again");
    stand_in(&again, Layout::Edge331, (6, 3), 64);
    assert_eq!(
        std::fs::read(again.join("csv_val/images/image_2.png")).unwrap(),
        std::fs::read(dir.path().join("edge/csv_val/images/image_2.png")).unwrap()
    );
    assert_eq!(
        std::fs::read_to_string(again.join("csv_train/targets.csv")).unwrap(),
        text
    );
    assert!(
        stand_in_edge(&EdgeArgs {
            out: again,
            layout: Layout::Edge331,
            train: 6,
            test: 3,
            seed: 3,
            offset_mm: 6.0,
            depth_mm: vec![3.0, 5.0],
            angle_deg: 180.0,
            px: Some(64),
            scene: "scenes/default.ron".into(),
        })
        .is_err()
    );
}

#[test]
fn the_full_circle_edge_angle_is_learned_as_pytorch_learns_it() {
    let dir = tempfile::tempdir().expect("a temporary folder");
    let out = dir.path().join("stand-in");
    stand_in(&out, Layout::Edge331, (600, 200), 64);
    let Dataset::Split { train, held_out } = Dataset::open(&out).expect("it opens") else {
        panic!("a training and a held-out split");
    };
    let (y, z) = (range(&train, PoseAxis::Y), range(&train, PoseAxis::Z));
    let frames = |t: &Table| load_frames(t, &Preprocessing::default(), 64).expect("frames");
    let views = [View {
        mirror: Mirror::None,
        targets: targets(&train, y, z),
        weights: None,
    }];
    let options = TrainOptions {
        epochs: 8,
        patience: 8,
        learning_rate: 1e-3,
        lr_decay: 0.5,
        lr_patience: 2,
        ..TrainOptions::default()
    };
    let config = NetConfig::paper(64, Activation::Relu, 4);
    let trained = train_views(
        &config,
        Objective::Regression,
        &frames(&train),
        &views,
        &options,
        |_| {},
    )
    .expect("it trains");
    let out = predict(&trained.net, &frames(&held_out))
        .expect("predictions")
        .to_vec2::<f32>()
        .unwrap();
    let (mut angle, mut offset) = (0.0, 0.0);
    for (o, s) in out.iter().zip(&held_out.samples) {
        let guess = f64::from(o[2]).atan2(f64::from(o[3])).to_degrees();
        let truth = s.get(PoseAxis::Rz).unwrap();
        angle += ((guess - truth + 540.0).rem_euclid(360.0) - 180.0).abs();
        let guess = (f64::from(o[0]) + 1.0) / 2.0 * (y.1 - y.0) + y.0;
        offset += (guess - s.get(PoseAxis::Y).unwrap()).abs();
    }
    let n = held_out.samples.len() as f64;
    let (angle, offset) = (angle / n, offset / n);
    eprintln!(
        "edge angle MAE {angle:.2}°, offset MAE {offset:.3} mm (epoch {} kept)",
        trained.best_epoch
    );
    assert!(angle < 6.0, "edge angle MAE {angle:.2}° (PyTorch: ~4°)");
    assert!(offset < 1.0, "offset MAE {offset:.3} mm");
}
