//! The model sets shipped in `assets/models/` load and estimate the pose on a small fresh
//! sample of the held-out test objects (a seed the training data never used).

use tacpalm::experiments::pose_estimation::{EvalArgs, evaluate};

mod common;

#[test]
fn shipped_model_sets_estimate_pose_on_fresh_held_out_frames() {
    let dir = tempfile::tempdir().unwrap();
    let data = common::collect_dataset(dir.path(), None, 1, 40, 20_261_212);
    let scores = evaluate(&EvalArgs {
        models: ["m1", "m2", "m3"]
            .iter()
            .map(|s| std::path::Path::new("assets/models").join(s))
            .collect(),
        data: data.clone(),
        scene: "scenes/default.ron".into(),
        out: dir.path().join("eval"),
        mirror: false,
        predictions: false,
    })
    .unwrap();
    let m3 = &scores["M3"];
    assert_eq!(m3.len(), 8, "every test object is scored");
    for (object, s) in m3 {
        assert_eq!(s.frames, 40);
        assert!(
            s.shape_correct >= 36,
            "{object}: {}/40 classified into the right shape",
            s.shape_correct
        );
        // Looser than results/table2.md (40 frames, not 750), still far below a guess
        // (predicting 0 gives about 6 mm and, for yaw, 45° or more).
        for (what, mae, limit) in [
            ("X", s.x_mae_mm, 1.5),
            ("Y", s.y_mae_mm, 1.5),
            ("yaw", s.yaw_mae_deg, 9.0),
        ] {
            if let Some(mae) = mae {
                assert!(mae < limit, "{object}: M3 {what} MAE {mae:.2} ≥ {limit}");
            }
        }
    }
    for set in ["M1", "M2"] {
        assert_eq!(scores[set].len(), 8, "{set} scores every test object");
    }

    // Averaged over the mirror images the same frames' errors fall, summed over the objects
    // and coordinates (by about 40 % on the 750-frame test set, results/table2.md).
    let mirrored = evaluate(&EvalArgs {
        models: vec!["assets/models/m2".into()],
        data: data.clone(),
        scene: "scenes/default.ron".into(),
        out: dir.path().join("eval-mirrored"),
        mirror: true,
        predictions: false,
    })
    .unwrap();
    let total = |scores: &std::collections::BTreeMap<String, _>| -> f64 {
        scores
            .values()
            .map(|s: &tacpalm::experiments::pose_estimation::ObjectScore| {
                [s.x_mae_mm, s.y_mae_mm, s.yaw_mae_deg]
                    .iter()
                    .flatten()
                    .sum::<f64>()
            })
            .sum()
    };
    let (plain, averaged) = (total(&scores["M2"]), total(&mirrored["M2"]));
    assert!(
        averaged < 0.85 * plain,
        "mirrored {averaged:.2} vs {plain:.2}"
    );
}

/// The mirrored estimate is equivariant: the estimate of a mirrored frame is the mirror image
/// of the frame's estimate (the four images of a mirrored frame are the frame's four, in
/// another order), wherever the classifier puts both in the same class.
#[test]
fn the_mirrored_estimate_of_a_mirrored_frame_is_the_mirrored_estimate() {
    use tacpalm_perception::dataset::Dataset;
    use tacpalm_perception::mirror::Mirror;
    let dir = tempfile::tempdir().unwrap();
    let data = common::collect_dataset(dir.path(), None, 1, 5, 20_261_217);
    let Dataset::Split { held_out, .. } = Dataset::open(&data).unwrap() else {
        panic!("a split dataset");
    };
    let scene = tacpalm::scene::Scene::load(std::path::Path::new("scenes/default.ron")).unwrap();
    let model = tacpalm_perception::PoseModel::load(std::path::Path::new("assets/models/m2"))
        .expect("the shipped M2 set loads");
    let frames = tacpalm::training::load_inputs(
        &held_out,
        &scene.sensor.preprocessing,
        &model.input_sizes(),
    )
    .unwrap();
    let classes = model.card().model_set.classes();
    let own = model.estimate_batch_mirrored(&frames).unwrap();
    let mut compared = 0;
    for m in [Mirror::X, Mirror::Y, Mirror::Both] {
        let seen = model
            .estimate_batch_mirrored(&frames.map(|f| m.frames(f)).unwrap())
            .unwrap();
        for (a, b) in own.iter().zip(&seen) {
            if a.class != b.class {
                continue;
            }
            let class = &classes[a.class];
            let back = m.unmirror(b.estimate, class.is_edge(), class.yaw_period_deg());
            let close = |p: Option<f64>, q: Option<f64>, period: Option<f64>| match (p, q) {
                (None, None) => true,
                (Some(p), Some(q)) => {
                    let d = match period {
                        Some(t) => tacpalm_perception::model_sets::wrap(p - q, t),
                        None => p - q,
                    };
                    d.abs() < 1e-3
                }
                _ => false,
            };
            let period = Some(class.yaw_period_deg());
            assert!(
                close(a.estimate.x_mm, back.x_mm, None)
                    && close(a.estimate.y_mm, back.y_mm, None)
                    && close(a.estimate.yaw_deg, back.yaw_deg, period),
                "{m:?} {}: {:?} vs {:?}",
                class.name,
                a.estimate,
                back
            );
            compared += 1;
        }
    }
    assert!(
        compared >= 3 * own.len() * 9 / 10,
        "{compared} of {}",
        3 * own.len()
    );
}
