//! `train` end to end on a tiny collected dataset: weights and a model card come out; bad
//! datasets are refused with the file named.

use bevy_ecs::prelude::*;
use tacpalm::assemble::build_app;
use tacpalm::experiments::pose_estimation::{EvalArgs, evaluate};
use tacpalm::scene::{PerceptionScene, Scene};
use tacpalm::training::{ModelSetName, TrainArgs, train_model_set};
use tacpalm_core::{Palm, PoseEstimate};
use tacpalm_perception::dataset::Dataset;
use tacpalm_perception::model_sets::{MagnitudeEncoding, YawEncoding};

mod common;

use common::training::{egg_and_box, train_args};

#[test]
fn trains_a_model_set_and_writes_its_card() {
    let dir = tempfile::tempdir().unwrap();
    let data = egg_and_box(dir.path());
    let out = dir.path().join("models");
    let card = train_model_set(&train_args(&data, &out), "test".into()).unwrap();
    let names: Vec<&str> = card.networks.iter().map(|n| n.name.as_str()).collect();
    assert_eq!(
        names,
        ["classifier", "ellipsoid", "edge"],
        "classes without samples get no regressor"
    );
    assert_eq!(card.networks[0].outputs.len(), 4);
    assert_eq!(card.dataset_samples, 48);
    for n in &card.networks {
        assert!(out.join("m2").join(&n.file).is_file(), "{}", n.file);
        assert!(n.best_val_loss.is_finite());
    }
    assert!(out.join("m2").join("model_card.ron").is_file());

    // The trained set runs in the app: at contact the palm gets a pose estimate.
    let mut scene = Scene::load(std::path::Path::new("scenes/default.ron")).unwrap();
    scene.perception = Some(PerceptionScene {
        models: out.join("m2"),
        mirror: true,
    });
    let mut app = build_app(&scene, "test").unwrap();
    app.finish();
    app.cleanup();
    let mut estimate = PoseEstimate::default();
    for _ in 0..600 {
        app.update();
        let mut q = app
            .world_mut()
            .query_filtered::<&PoseEstimate, With<Palm>>();
        estimate = q.single(app.world()).unwrap().clone();
        if !estimate.class.is_empty() {
            break;
        }
    }
    assert!(
        ["sphere", "ellipsoid", "cylinder", "edge"].contains(&estimate.class.as_str()),
        "{estimate:?}"
    );
    assert_eq!(estimate.model_set, "M2");

    // Evaluate on the held-out table (one test object was collected: none here, so the
    // training table stands in), then break the weights and see the error name the file.
    let eval = EvalArgs {
        models: vec![out.join("m2")],
        data: data.join("train"),
        scene: "scenes/default.ron".into(),
        out: dir.path().join("eval"),
        mirror: false,
        predictions: true,
    };
    let scores = evaluate(&eval).unwrap();
    let m2 = &scores["M2"];
    assert_eq!(m2["ellipsoid-80"].frames, 24);
    assert!(m2["ellipsoid-80"].yaw_mae_deg.is_some() || m2["ellipsoid-80"].shape_correct == 0);
    assert!(m2["cuboid-60"].y_mae_mm.is_none(), "edges have no Y");
    assert!(dir.path().join("eval").join("table2.md").is_file());
    // One row per frame, each with its truth and the set's estimate.
    let predictions =
        std::fs::read_to_string(dir.path().join("eval").join("predictions_m2.csv")).unwrap();
    let rows: Vec<&str> = predictions.lines().collect();
    assert!(rows[0].starts_with("image,object,true_x_mm"), "{}", rows[0]);
    let frames: usize = m2.values().map(|s| s.frames).sum();
    assert_eq!(rows.len(), 1 + frames);
    assert!(rows.iter().any(|r| r.contains(",ellipsoid-80,")));
    std::fs::remove_file(out.join("m2").join("edge.safetensors")).unwrap();
    let e = evaluate(&eval).unwrap_err();
    assert!(format!("{e:#}").contains("edge.safetensors"), "{e:#}");
}

#[test]
fn mirror_augmentation_sees_each_network_through_the_mirrors_that_keep_its_class() {
    let dir = tempfile::tempdir().unwrap();
    let data = egg_and_box(dir.path());
    let out = dir.path().join("models");
    let args = TrainArgs {
        model_set: Some(ModelSetName::M3),
        channels: vec![8, 8, 8, 8, 8],
        mirror_augment: true,
        ..train_args(&data, &out)
    };
    let card = train_model_set(&args, "test".into()).unwrap();
    assert!(card.options.mirror_augment);
    let mirrors = |name: &str| {
        let n = card.networks.iter().find(|n| n.name == name).unwrap();
        n.mirrors.join(",")
    };
    // The classifier relabels each mirror image; an ellipsoid's yaw sign survives only the
    // half turn, an edge's normal only the mirror across the palm's y axis (θ → 180° − θ).
    assert_eq!(mirrors("classifier"), "None,X,Y,Both");
    assert_eq!(mirrors("ellipsoid+"), "None,Both");
    assert_eq!(mirrors("edge-"), "None,X");
    let text = std::fs::read_to_string(out.join("m3").join("model_card.ron")).unwrap();
    assert!(text.contains("mirror_augment: true"), "{text}");

    // With a sign margin a signed regressor also learns from the other sign's frames near
    // its range's ends (here the surfaces' only).
    let margined = TrainArgs {
        sign_margin: 30.0,
        edge_sign_margin: Some(0.0),
        out: dir.path().join("margined"),
        ..args.clone()
    };
    let with = train_model_set(&margined, "test".into()).unwrap();
    let network = |card: &tacpalm_perception::card::ModelCard, name: &str| {
        card.networks
            .iter()
            .find(|n| n.name == name)
            .unwrap()
            .clone()
    };
    let (alone, wider) = (network(&card, "ellipsoid+"), network(&with, "ellipsoid+"));
    assert_eq!(
        (alone.sign_margin_deg, wider.sign_margin_deg),
        (None, Some(30.0))
    );
    let eggs = alone.samples + network(&card, "ellipsoid-").samples;
    assert!(
        wider.samples > alone.samples && wider.samples < eggs,
        "{}",
        wider.samples
    );
    assert_eq!(network(&with, "edge+").sign_margin_deg, None);
    assert_eq!(
        network(&with, "edge+").samples,
        network(&card, "edge+").samples
    );
    let too_wide = TrainArgs {
        sign_margin: 50.0,
        ..margined
    };
    let e = train_model_set(&too_wide, "test".into()).unwrap_err();
    assert!(format!("{e:#}").contains("--sign-margin"), "{e:#}");

    let tilted = TrainArgs {
        targets: vec!["x".into(), "Rx".into()],
        ..args
    };
    let e = train_model_set(&tilted, "test".into()).unwrap_err();
    assert!(format!("{e:#}").contains("pose_Rx"), "{e:#}");
}

#[test]
fn m3_may_share_one_trunk_per_kind_of_class_each_class_a_head() {
    let dir = tempfile::tempdir().unwrap();
    let data = egg_and_box(dir.path());
    let models = dir.path().join("models");
    let args = TrainArgs {
        model_set: Some(ModelSetName::M3),
        channels: vec![8, 8, 8, 8, 8],
        mirror_augment: true,
        sign_margin: 30.0,
        edge_sign_margin: Some(0.0),
        shared_trunk: true,
        ..train_args(&data, &models)
    };
    let card = train_model_set(&args, "test".into()).unwrap();
    let network = |name: &str| card.networks.iter().find(|n| n.name == name).unwrap();
    let (plus, minus) = (network("ellipsoid+"), network("ellipsoid-"));
    let (edge_plus, edge_minus) = (network("edge+"), network("edge-"));
    // Both ellipsoid classes are heads of one network (the only surface classes with frames
    // here: X, Y, |yaw| each), seen through every mirror; both edge classes of another.
    let files = [&plus, &minus, &edge_plus, &edge_minus].map(|n| n.file.as_str());
    assert_eq!(
        files,
        [
            "surfaces.safetensors",
            "surfaces.safetensors",
            "edges.safetensors",
            "edges.safetensors"
        ]
    );
    assert_eq!((plus.head_offset, minus.head_offset), (Some(0), Some(3)));
    assert_eq!(plus.config.outputs, 6);
    assert_eq!(plus.outputs.len(), 3);
    assert_eq!(plus.mirrors.join(","), "None,X,Y,Both");
    assert_eq!(
        (edge_plus.head_offset, edge_minus.head_offset),
        (Some(0), Some(edge_plus.outputs.len()))
    );
    assert_eq!(edge_plus.config.outputs, 2 * edge_plus.outputs.len());
    // Each head counts its own frames and the other sign's within the margin.
    let table = match Dataset::open(&data).unwrap() {
        Dataset::Single(t) => t,
        Dataset::Split { train, .. } => train,
    };
    let eggs = table
        .samples
        .iter()
        .filter(|s| s.label.starts_with("ellipsoid"))
        .count();
    assert_eq!(plus.sign_margin_deg, Some(30.0));
    let heads = (plus.samples, minus.samples);
    assert!(
        heads.0 < eggs && heads.1 < eggs && heads.0 + heads.1 > eggs,
        "{heads:?} of {eggs}"
    );

    // The set loads and estimates the ellipsoid's pose through its head.
    let eval = EvalArgs {
        models: vec![models.join("m3")],
        data: data.join("train"),
        scene: "scenes/default.ron".into(),
        out: dir.path().join("eval"),
        mirror: true,
        predictions: false,
    };
    let scores = evaluate(&eval).unwrap();
    let egg = &scores["M3"]["ellipsoid-80"];
    assert!(egg.x_mae_mm.is_some() || egg.shape_correct == 0);

    // A head said to lie beyond its network's outputs is refused, naming the class.
    let card_path = models.join("m3").join("model_card.ron");
    let text = std::fs::read_to_string(&card_path).unwrap();
    assert!(text.contains("head_offset: Some(3)"), "{text}");
    std::fs::write(
        &card_path,
        text.replace("head_offset: Some(3)", "head_offset: Some(5)"),
    )
    .unwrap();
    let e = tacpalm_perception::pose_model::PoseModel::load(&models.join("m3"))
        .err()
        .unwrap();
    assert!(e.to_string().contains("ellipsoid-"), "{e}");
}

/// Evaluates the set `set` trained into `dir/models` on its training frames and checks that
/// it estimates the egg's yaw (a yaw error of period 180° is at most 90°: what is checked is
/// that yaw comes out, not how well).
fn assert_estimates_the_eggs_yaw(dir: &std::path::Path, data: &std::path::Path, set: &str) {
    let eval = EvalArgs {
        models: vec![dir.join("models").join(set.to_lowercase())],
        data: data.join("train"),
        scene: "scenes/default.ron".into(),
        out: dir.join("eval"),
        mirror: false,
        predictions: false,
    };
    let scores = evaluate(&eval).unwrap();
    let egg = &scores[set]["ellipsoid-80"];
    assert!(egg.yaw_mae_deg.is_some() || egg.shape_correct == 0);
}

#[test]
fn m1_and_m2_may_learn_yaw_in_degrees_for_the_aliasing_comparison() {
    let dir = tempfile::tempdir().unwrap();
    let data = egg_and_box(dir.path());
    let args = TrainArgs {
        yaw_encoding: YawEncoding::Degrees,
        ..train_args(&data, &dir.path().join("models"))
    };
    let card = train_model_set(&args, "test".into()).unwrap();
    let outputs = |name: &str| {
        let n = card.networks.iter().find(|n| n.name == name).unwrap();
        n.outputs.join(",")
    };
    assert_eq!(outputs("ellipsoid"), "X,Y,YawDegrees { period_deg: 180.0 }");
    assert_eq!(outputs("edge"), "X,YawDegrees { period_deg: 360.0 }");
    // The set loads, its one yaw output decoded as degrees, and estimates yaw.
    assert_estimates_the_eggs_yaw(dir.path(), &data, "M2");

    // M3 learns |yaw| either way: the option is refused there.
    let m3 = TrainArgs {
        model_set: Some(ModelSetName::M3),
        ..args
    };
    let e = train_model_set(&m3, "test".into()).unwrap_err();
    assert!(format!("{e:#}").contains("--yaw-encoding"), "{e:#}");
}

#[test]
fn m3_may_learn_its_yaw_magnitude_as_sin_cos() {
    let dir = tempfile::tempdir().unwrap();
    let data = egg_and_box(dir.path());
    let args = TrainArgs {
        model_set: Some(ModelSetName::M3),
        magnitude_encoding: MagnitudeEncoding::SinCos,
        ..train_args(&data, &dir.path().join("models"))
    };
    let card = train_model_set(&args, "test".into()).unwrap();
    let n = card.networks.iter().find(|n| n.name == "edge+").unwrap();
    assert_eq!(
        n.outputs.join(","),
        "X,YawMagnitudeSinCos { period_deg: 360.0 }"
    );
    assert_eq!(n.config.outputs, 3, "X and the two of (sin, cos)");
    // The set loads, its two |yaw| outputs decoded as a phase, and estimates yaw.
    assert_estimates_the_eggs_yaw(dir.path(), &data, "M3");

    // M1 and M2 learn a signed yaw: the option is refused there.
    let m2 = TrainArgs {
        model_set: Some(ModelSetName::M2),
        ..args
    };
    let e = train_model_set(&m2, "test".into()).unwrap_err();
    assert!(format!("{e:#}").contains("--magnitude-encoding"), "{e:#}");
}

#[test]
fn unknown_labels_and_missing_data_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("models");
    let e = train_model_set(
        &train_args(&dir.path().join("nothing"), &out),
        "test".into(),
    )
    .unwrap_err();
    assert!(format!("{e:#}").contains("no targets.csv"), "{e:#}");

    let data = dir.path().join("odd");
    std::fs::create_dir_all(data.join("images")).unwrap();
    image::GrayImage::new(128, 128)
        .save(data.join("images").join("image_0.png"))
        .unwrap();
    std::fs::write(
        data.join("targets.csv"),
        "sensor_image,object,pose_x,pose_y,pose_Rz\nimage_0.png,teapot,0,0,0\n",
    )
    .unwrap();
    let e = train_model_set(&train_args(&data, &out), "test".into()).unwrap_err();
    assert!(format!("{e:#}").contains("teapot"), "{e:#}");
}

#[test]
fn edge_and_classifier_networks_may_take_a_finer_frame_and_other_widths_than_the_surfaces() {
    let dir = tempfile::tempdir().unwrap();
    let data = egg_and_box(dir.path());
    let args = |out: &str, input, channels: usize, finer: Option<(usize, usize)>| TrainArgs {
        input,
        edge_input: finer.map(|f| f.0),
        classifier_input: finer.map(|f| f.0),
        channels: vec![channels; 5],
        edge_channels: finer.map(|f| vec![f.1; 5]),
        classifier_channels: finer.map(|f| vec![f.1; 5]),
        ..train_args(&data, &dir.path().join(out))
    };
    train_model_set(&args("coarse", 32, 8, None), "test".into()).unwrap();
    train_model_set(&args("fine", 64, 6, None), "test".into()).unwrap();
    let card = train_model_set(&args("mixed", 32, 8, Some((64, 6))), "test".into()).unwrap();
    let shape = |name: &str| {
        let n = card.networks.iter().find(|n| n.name == name).unwrap();
        (n.config.input_px, n.config.channels[0])
    };
    assert_eq!(
        (shape("classifier"), shape("edge"), shape("ellipsoid")),
        ((64, 6), (64, 6), (32, 8))
    );
    // Each network is the one a set at its own size trains, byte for byte.
    let weights =
        |out: &str, file: &str| std::fs::read(dir.path().join(out).join("m2").join(file)).unwrap();
    assert_eq!(
        weights("mixed", "edge.safetensors"),
        weights("fine", "edge.safetensors")
    );
    assert_eq!(
        weights("mixed", "classifier.safetensors"),
        weights("fine", "classifier.safetensors")
    );
    assert_eq!(
        weights("mixed", "ellipsoid.safetensors"),
        weights("coarse", "ellipsoid.safetensors")
    );

    // The set loads, estimates one frame and evaluates a dataset at both sizes.
    let mut model = tacpalm_perception::PoseModel::load(&dir.path().join("mixed/m2")).unwrap();
    assert_eq!(model.input_sizes(), vec![32, 64]);
    assert_eq!(model.classifier_input_px(), Some(64));
    let frame = image::GrayImage::from_pixel(128, 128, image::Luma([255]));
    model.estimate(&frame).unwrap();
    model.estimate_mirrored(&frame).unwrap();
    let eval = EvalArgs {
        models: vec![dir.path().join("mixed/m2")],
        data: data.join("train"),
        scene: "scenes/default.ron".into(),
        out: dir.path().join("eval"),
        mirror: true,
        predictions: false,
    };
    let scores = evaluate(&eval).unwrap();
    assert_eq!(scores["M2"]["cuboid-60"].frames, 24);
}
