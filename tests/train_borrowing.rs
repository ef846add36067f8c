//! `train` taking networks from other trained sets instead of training them: a finer set's
//! classifier, regressors training would reproduce, and a set's own networks trained apart
//! (`--networks`) and assembled (`--assemble`) — the same bytes as one training.

use tacpalm::training::{ModelSetName, TrainArgs, train_model_set};

mod common;

use common::training::{egg_and_box, train_args};

#[test]
fn a_coarser_set_takes_the_finer_sets_classifier() {
    let dir = tempfile::tempdir().unwrap();
    let data = egg_and_box(dir.path());
    let out = dir.path().join("models");
    let small = |set| TrainArgs {
        model_set: Some(set),
        channels: vec![8, 8, 8, 8, 8],
        ..train_args(&data, &out)
    };
    train_model_set(&small(ModelSetName::M3), "test".into()).unwrap();
    let m1 = TrainArgs {
        classifier_from: Some(out.join("m3")),
        ..small(ModelSetName::M1)
    };
    let card = train_model_set(&m1, "test".into()).unwrap();
    let classifier = &card.networks[0];
    assert_eq!(classifier.merged_into, [0, 0, 0, 0, 0, 1, 1]);
    assert_eq!(classifier.outputs.len(), 7, "M3's outputs are kept");
    assert_eq!(
        classifier.trained_in.as_deref(),
        Some(out.join("m3").display().to_string().as_str())
    );
    let bytes = |set: &str| std::fs::read(out.join(set).join("classifier.safetensors")).unwrap();
    assert_eq!(
        bytes("m1"),
        bytes("m3"),
        "the weights are copied as they are"
    );
    let names: Vec<&str> = card.networks.iter().map(|n| n.name.as_str()).collect();
    assert_eq!(names, ["classifier", "curved", "edge"]);

    // The merged set loads and names only its own classes.
    let model = tacpalm_perception::PoseModel::load(&out.join("m1")).unwrap();
    let frames = candle_core::Tensor::zeros(
        (3, 1, 64, 64),
        candle_core::DType::F32,
        &candle_core::Device::Cpu,
    )
    .unwrap();
    let frames = tacpalm_perception::Inputs::single(64, frames);
    for guess in model.estimate_batch(&frames).unwrap() {
        assert!(["curved", "edge"].contains(&guess.class_name), "{guess:?}");
    }

    // M3's classifier trained alone: a card listing only it, the very weights of the full
    // training, which a coarser set takes as it takes the full set's.
    let alone = dir.path().join("alone");
    let classifier_only = TrainArgs {
        networks: vec!["classifier".into()],
        out: alone.clone(),
        ..small(ModelSetName::M3)
    };
    let card = train_model_set(&classifier_only, "test".into()).unwrap();
    let names: Vec<&str> = card.networks.iter().map(|n| n.name.as_str()).collect();
    assert_eq!(names, ["classifier"]);
    let read = |path: std::path::PathBuf| std::fs::read(path).unwrap();
    assert_eq!(
        read(alone.join("m3/classifier.safetensors")),
        bytes("m3"),
        "the classifier a full training of M3 gives"
    );
    let m1_beside = TrainArgs {
        classifier_from: Some(alone.join("m3")),
        out: alone.clone(),
        ..small(ModelSetName::M1)
    };
    let card = train_model_set(&m1_beside, "test".into()).unwrap();
    assert_eq!(card.networks[0].merged_into, [0, 0, 0, 0, 0, 1, 1]);
    assert_eq!(
        read(alone.join("m1/classifier.safetensors")),
        bytes("m1"),
        "the same classifier as the one taken from the full M3"
    );
    // Refused: --classifier-from when --networks leaves the classifier out, --regressors-from
    // when it names the classifier alone, and a network the set does not have.
    let e = train_model_set(
        &TrainArgs {
            networks: vec!["curved".into()],
            ..m1_beside.clone()
        },
        "test".into(),
    )
    .unwrap_err();
    assert!(format!("{e:#}").contains("--classifier-from"), "{e:#}");
    let e = train_model_set(
        &TrainArgs {
            regressors_from: vec![alone.join("m3")],
            ..classifier_only.clone()
        },
        "test".into(),
    )
    .unwrap_err();
    assert!(format!("{e:#}").contains("--regressors-from"), "{e:#}");
    let e = train_model_set(
        &TrainArgs {
            networks: vec!["classifier".into(), "surfaces".into()],
            out: dir.path().join("refused"),
            ..classifier_only
        },
        "test".into(),
    )
    .unwrap_err();
    assert!(
        format!("{e:#}").contains("classifier, ellipsoid+, ellipsoid-, edge+, edge-"),
        "{e:#}"
    );
    assert!(
        !dir.path()
            .join("refused/m3/classifier.safetensors")
            .exists(),
        "refused before any network is trained"
    );

    // Refused: a coarser classifier for a finer set, and one trained on other data.
    let m3_from_m1 = TrainArgs {
        classifier_from: Some(out.join("m1")),
        ..small(ModelSetName::M3)
    };
    let e = train_model_set(&m3_from_m1, "test".into()).unwrap_err();
    assert!(format!("{e:#}").contains("cannot serve M3"), "{e:#}");
    let fewer = TrainArgs {
        per_object: Some(12),
        ..m1
    };
    let e = train_model_set(&fewer, "test".into()).unwrap_err();
    assert!(format!("{e:#}").contains("other data"), "{e:#}");
}

#[test]
fn a_regressor_that_training_would_reproduce_is_taken_from_the_other_set() {
    let dir = tempfile::tempdir().unwrap();
    let data = egg_and_box(dir.path());
    let small = |set, out: &str| TrainArgs {
        model_set: Some(set),
        channels: vec![8, 8, 8, 8, 8],
        ..train_args(&data, &dir.path().join(out))
    };
    train_model_set(&small(ModelSetName::M2, "a"), "test".into()).unwrap();
    let m2 = dir.path().join("a").join("m2");
    let reusing = TrainArgs {
        regressors_from: vec![m2.clone()],
        ..small(ModelSetName::M1, "b")
    };
    let card = train_model_set(&reusing, "test".into()).unwrap();
    let trained_in = |name: &str| {
        let n = card.networks.iter().find(|n| n.name == name).unwrap();
        n.trained_in.clone()
    };
    // M1's edge class is M2's; its curved class is none of M2's, so it is trained.
    assert_eq!(trained_in("edge"), Some(m2.display().to_string()));
    assert_eq!(trained_in("curved"), None);
    // Training it here gives the very bytes that were copied.
    train_model_set(&small(ModelSetName::M1, "c"), "test".into()).unwrap();
    let edge = |out: &str, set: &str| {
        std::fs::read(dir.path().join(out).join(set).join("edge.safetensors")).unwrap()
    };
    assert_eq!(edge("b", "m1"), edge("a", "m2"));
    assert_eq!(edge("c", "m1"), edge("b", "m1"));
    tacpalm_perception::PoseModel::load(&dir.path().join("b").join("m1")).unwrap();

    // An edge regressor allowed more epochs (`--edge-epochs`) is another network: trained.
    let longer_edges = TrainArgs {
        edge_epochs: Some(2),
        regressors_from: vec![m2.clone()],
        ..small(ModelSetName::M1, "d")
    };
    let card = train_model_set(&longer_edges, "test".into()).unwrap();
    let edge = card.networks.iter().find(|n| n.name == "edge").unwrap();
    assert_eq!(
        (edge.trained_in.as_deref(), edge.max_epochs),
        (None, Some(2))
    );
    let curved = card.networks.iter().find(|n| n.name == "curved").unwrap();
    assert_eq!(curved.max_epochs, Some(1));

    // Only the set's epoch limit differing, the edge regressor keeping its own: reused.
    let longer_surfaces = TrainArgs {
        epochs: 2,
        edge_epochs: Some(1),
        regressors_from: vec![m2.clone()],
        ..small(ModelSetName::M1, "e")
    };
    let card = train_model_set(&longer_surfaces, "test".into()).unwrap();
    let network = |name: &str| card.networks.iter().find(|n| n.name == name).unwrap();
    assert_eq!(network("edge").trained_in, Some(m2.display().to_string()));
    assert_eq!(
        (
            network("curved").trained_in.as_deref(),
            network("curved").max_epochs
        ),
        (None, Some(2))
    );

    // Refused: a set trained with other options.
    let other_seed = TrainArgs { seed: 3, ..reusing };
    let e = train_model_set(&other_seed, "test".into()).unwrap_err();
    assert!(format!("{e:#}").contains("other training options"), "{e:#}");
}

#[test]
fn a_sets_networks_trained_apart_and_assembled_are_the_sets_own() {
    let dir = tempfile::tempdir().unwrap();
    let data = egg_and_box(dir.path());
    let m3 = |out: &str, networks: &[&str]| TrainArgs {
        model_set: Some(ModelSetName::M3),
        channels: vec![8, 8, 8, 8, 8],
        shared_trunk: true,
        sign_margin: 15.0,
        mirror_augment: true,
        networks: networks.iter().map(|n| n.to_string()).collect(),
        ..train_args(&data, &dir.path().join(out))
    };
    let whole = train_model_set(&m3("whole", &[]), "test".into()).unwrap();
    for (out, networks) in [
        ("classifier", &["classifier"][..]),
        ("surfaces", &["surfaces"]),
        ("edges", &["edges"]),
    ] {
        let part = train_model_set(&m3(out, networks), "test".into()).unwrap();
        assert!(part.networks.iter().all(|n| n.trained_in.is_none()));
    }
    let set = |out: &str| dir.path().join(out).join("m3");
    let assembled = TrainArgs {
        assemble: true,
        classifier_from: Some(set("classifier")),
        regressors_from: vec![set("surfaces"), set("edges")],
        ..m3("assembled", &[])
    };
    // It reads no frame: one made unreadable is no matter.
    let images = data.join("train").join("images");
    let frame = std::fs::read_dir(&images)
        .unwrap()
        .next()
        .unwrap()
        .unwrap()
        .path();
    let png = std::fs::read(&frame).unwrap();
    std::fs::write(&frame, b"not a png").unwrap();
    let card = train_model_set(&assembled, "test".into()).unwrap();
    std::fs::write(&frame, png).unwrap();
    // The same cards but where each network was trained and how long it took.
    let untraced = |card: &tacpalm_perception::card::ModelCard| -> Vec<_> {
        let networks = card
            .networks
            .iter()
            .map(|n| tacpalm_perception::card::NetworkCard {
                trained_in: None,
                train_seconds: 0.0,
                ..n.clone()
            });
        networks.collect()
    };
    assert_eq!(untraced(&card), untraced(&whole));
    let names: Vec<&str> = card.networks.iter().map(|n| n.name.as_str()).collect();
    assert_eq!(
        names,
        ["classifier", "ellipsoid+", "ellipsoid-", "edge+", "edge-"]
    );
    let trained_in = |name: &str| {
        let n = card.networks.iter().find(|n| n.name == name).unwrap();
        n.trained_in.clone().unwrap()
    };
    assert_eq!(
        trained_in("ellipsoid-"),
        set("surfaces").display().to_string()
    );
    assert_eq!(trained_in("edge+"), set("edges").display().to_string());
    for file in ["classifier", "surfaces", "edges"].map(|n| format!("{n}.safetensors")) {
        let bytes = |out: &str| std::fs::read(set(out).join(&file)).unwrap();
        assert_eq!(bytes("assembled"), bytes("whole"), "{file}");
    }
    tacpalm_perception::PoseModel::load(&set("assembled")).unwrap();

    // A part trained otherwise (another epoch limit) is no part of this set: --assemble
    // refuses to train the network instead.
    let longer = TrainArgs {
        edge_epochs: Some(2),
        ..m3("longer-edges", &["edges"])
    };
    train_model_set(&longer, "test".into()).unwrap();
    let e = train_model_set(
        &TrainArgs {
            regressors_from: vec![set("surfaces"), set("longer-edges")],
            ..assembled
        },
        "test".into(),
    )
    .unwrap_err();
    assert!(format!("{e:#}").contains("'edges'"), "{e:#}");
}
