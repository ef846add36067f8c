//! The CNN learns from the synthetic world: a tiny collected dataset, one regressor trained for
//! about a minute, and its held-out error compared with predicting the training mean.

use tacpalm::experiments::model_cost::{ModelCostArgs, model_cost};
use tacpalm::training::ModelSetName;
use tacpalm_perception::dataset::{Dataset, PoseAxis};
use tacpalm_perception::train::LrSchedule;

mod common;

#[test]
fn a_tiny_regressor_beats_predicting_the_mean_on_a_held_out_object() {
    let dir = tempfile::tempdir().unwrap();
    let data = common::collect_dataset(
        dir.path(),
        Some(
            "(objects: [(family: Hemisphere, size_mm: 40.0, split: Train), (family: Hemisphere, size_mm: 60.0, split: Train), (family: Hemisphere, size_mm: 50.0, split: Test)])",
        ),
        250,
        80,
        11,
    );
    let cost = model_cost(&ModelCostArgs {
        data: data.clone(),
        model_set: ModelSetName::M3,
        class: "sphere".into(),
        configs: vec!["32/8-8-16-16-16/250".into()],
        epochs: 25,
        patience: 25,
        learning_rate: 3e-3,
        lr_decay: 0.5,
        lr_patience: 3,
        lr_schedule: LrSchedule::Plateau,
        batch: 16,
        scene: "scenes/default.ron".into(),
        out: dir.path().join("cost"),
    })
    .unwrap();
    let Dataset::Split { train, held_out } = Dataset::open(&data).unwrap() else {
        panic!("collect writes a split");
    };
    for (axis, mae) in [
        (PoseAxis::X, cost.rows[0].x_mae_mm),
        (PoseAxis::Y, cost.rows[0].y_mae_mm),
    ] {
        let mean = train
            .samples
            .iter()
            .filter_map(|s| s.get(axis))
            .sum::<f64>()
            / train.samples.len() as f64;
        let baseline = held_out
            .samples
            .iter()
            .filter_map(|s| s.get(axis))
            .map(|v| (v - mean).abs())
            .sum::<f64>()
            / held_out.samples.len() as f64;
        let mae = mae.unwrap();
        assert!(
            mae < 0.4 * baseline,
            "{axis:?}: held-out MAE {mae:.2} mm vs predict-the-mean {baseline:.2} mm"
        );
    }
    assert!(dir.path().join("cost").join("model-cost.md").is_file());
}
