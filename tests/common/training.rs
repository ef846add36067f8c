//! Set-up of the `train` tests: quick options and a tiny dataset. Each test binary that
//! includes `common` uses only some of it (or none).
#![allow(dead_code)]

use tacpalm::training::{ModelSetName, TrainArgs};
use tacpalm_perception::model_sets::{MagnitudeEncoding, YawEncoding};
use tacpalm_perception::train::LrSchedule;

/// `train`'s options for a quick M2 on `data` into `out`: one epoch, the default widths.
pub fn train_args(data: &std::path::Path, out: &std::path::Path) -> TrainArgs {
    TrainArgs {
        model_set: Some(ModelSetName::M2),
        data: data.to_path_buf(),
        targets: vec!["x".into(), "y".into(), "Rz".into()],
        input: 64,
        edge_input: None,
        classifier_input: None,
        epochs: 1,
        classifier_epochs: None,
        edge_epochs: None,
        patience: 10,
        batch: 16,
        learning_rate: 1e-3,
        lr_decay: 1.0,
        lr_patience: 3,
        lr_schedule: LrSchedule::Plateau,
        channels: vec![32, 32, 64, 64, 64],
        edge_channels: None,
        classifier_channels: None,
        classifier_from: None,
        regressors_from: Vec::new(),
        networks: Vec::new(),
        assemble: false,
        mirror_augment: false,
        sign_margin: 0.0,
        edge_sign_margin: None,
        shared_trunk: false,
        yaw_encoding: YawEncoding::SinCos,
        magnitude_encoding: MagnitudeEncoding::Number,
        per_object: None,
        seed: 2,
        scene: "scenes/default.ron".into(),
        out: out.to_path_buf(),
    }
}

/// A tiny training set: 24 frames each of an 80 mm ellipsoid and a 60 mm box.
pub fn egg_and_box(dir: &std::path::Path) -> std::path::PathBuf {
    super::collect_dataset(
        dir,
        Some(
            "(objects: [(family: Ellipsoid, size_mm: 80.0, split: Train), (family: Cuboid, size_mm: 60.0, split: Train)])",
        ),
        24,
        1,
        4,
    )
}
