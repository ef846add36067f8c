//! Training a one-shape model set (`tacpalm train` on a dataset with no object column, or
//! `--model-set single`): no classifier, one network `pose` that learns every coordinate
//! `--targets` names, each scaled over its training range (a rotation spanning half a turn or
//! more as its sin and cos). A real TacTip's published edge or surface set is such a dataset.

use anyhow::{Context, Result, bail};
use candle_core::{Device, Tensor};
use tacpalm_perception::card::{ModelCard, NetworkCard};
use tacpalm_perception::dataset::{PoseAxis, Table};
use tacpalm_perception::mirror::Mirror;
use tacpalm_perception::model_sets::{ModelSet, Target, YawEncoding, encode_targets};
use tacpalm_perception::net::{Activation, NetConfig};
use tacpalm_perception::train::{Objective, View};

use super::frames::LazyInputs;
use super::network::fit;
use super::plan::{refuse_missing_or_constant_axes, training_table};
use super::{TrainArgs, fingerprint, five_channels, write_card};

/// The name of a one-shape set's network, and of its one class.
pub const NETWORK: &str = "pose";

/// Trains the one-shape set `args` ask for and writes its card into `OUT/single/`.
pub(super) fn train_single(
    args: &TrainArgs,
    axes: &[PoseAxis],
    command: String,
) -> Result<ModelCard> {
    refuse_options_of_classes(args)?;
    let table = training_table(args)?;
    refuse_missing_or_constant_axes(&table, axes)?;
    let targets = targets_over(&table, axes)?;
    let rows = table
        .samples
        .iter()
        .map(|s| {
            encode_targets(&targets, s).with_context(|| {
                format!(
                    "{}: a row lacks one of the targets ({})",
                    s.image.display(),
                    names(axes)
                )
            })
        })
        .collect::<Result<Vec<Vec<f32>>>>()?;
    let (n, width) = (rows.len(), rows[0].len());
    let views = [View {
        mirror: Mirror::None,
        targets: Tensor::from_vec(rows.concat(), (n, width), &Device::Cpu)?,
        weights: None,
    }];
    let config = NetConfig {
        channels: five_channels(&args.channels, "--channels")?,
        ..NetConfig::paper(args.input, Activation::Elu, width)
    };
    let options = args.train_options();
    let dir = args.out.join("single");
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    let scene_pre = crate::scene::Scene::load(&args.scene)?.sensor.preprocessing;
    let frames = LazyInputs::new(&table, &scene_pre, vec![args.input]);
    let outputs = targets.iter().map(|t| format!("{t:?}")).collect();
    let trained = fit(
        &dir,
        NETWORK,
        &config,
        Objective::Regression,
        frames.at(args.input)?,
        &views,
        &options,
        outputs,
        n,
    )?;
    let card = ModelCard {
        model_set: ModelSet::Single,
        targets: axes.iter().map(|a| a.column().to_string()).collect(),
        networks: vec![NetworkCard { targets, ..trained }],
        dataset: args.data.display().to_string(),
        dataset_fingerprint: fingerprint(&table.source)?,
        dataset_samples: n,
        options,
        command,
    };
    write_card(&dir, &card)?;
    Ok(card)
}

/// Each axis's target over the values the table holds ([`Target::for_range`]).
fn targets_over(table: &Table, axes: &[PoseAxis]) -> Result<Vec<Target>> {
    axes.iter()
        .map(|&axis| {
            let values = table.samples.iter().filter_map(|s| s.get(axis));
            let (low, high) = values.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
                (lo.min(v), hi.max(v))
            });
            Target::for_range(axis, low, high).with_context(|| {
                format!(
                    "{}: {} runs from {low} to {high}; it needs two finite values to learn",
                    table.source.display(),
                    axis.column()
                )
            })
        })
        .collect()
}

/// The options that only a set of classes has are refused, naming each: there is no
/// classifier, no class of a shape, and no mirror symmetry known of a real skin.
fn refuse_options_of_classes(args: &TrainArgs) -> Result<()> {
    let given = [
        ("--mirror-augment", args.mirror_augment),
        ("--shared-trunk", args.shared_trunk),
        ("--assemble", args.assemble),
        ("--classifier-from", args.classifier_from.is_some()),
        ("--regressors-from", !args.regressors_from.is_empty()),
        ("--classifier-input", args.classifier_input.is_some()),
        ("--classifier-epochs", args.classifier_epochs.is_some()),
        ("--classifier-channels", args.classifier_channels.is_some()),
        ("--edge-input", args.edge_input.is_some()),
        ("--edge-epochs", args.edge_epochs.is_some()),
        ("--edge-channels", args.edge_channels.is_some()),
        ("--edge-sign-margin", args.edge_sign_margin.is_some()),
        ("--sign-margin", args.sign_margin != 0.0),
        ("--yaw-encoding", args.yaw_encoding != YawEncoding::SinCos),
        (
            "--magnitude-encoding",
            args.magnitude_encoding != Default::default(),
        ),
        ("--networks", args.networks.iter().any(|n| n != NETWORK)),
    ];
    if let Some((flag, _)) = given.iter().find(|(_, given)| *given) {
        bail!(
            "{flag} applies to the model sets M1–M3 (a classifier and a regressor per class); a \
             one-shape set trains one network, `{NETWORK}`, which learns each --targets \
             coordinate over its training range (a rotation spanning 180° or more as sin and \
             cos): drop {flag}"
        );
    }
    Ok(())
}

/// The columns of `axes`, comma-separated.
fn names(axes: &[PoseAxis]) -> String {
    let columns: Vec<&str> = axes.iter().map(|a| a.column()).collect();
    columns.join(", ")
}
