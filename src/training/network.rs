//! Training one network and the card that records it: its weights file, architecture,
//! epochs and validation loss.

use std::path::Path;

use anyhow::{Context, Result};
use candle_core::Tensor;
use tacpalm_perception::card::NetworkCard;
use tacpalm_perception::net::NetConfig;
use tacpalm_perception::train::{Objective, TrainOptions, View, train_views};

use crate::progress::progress_bar;

/// Trains network `name` of shape `config` on frames `x` seen through `views` (targets per
/// mirror), saves its weights in `dir` and returns its card (`samples`: the frames it
/// learned from).
#[allow(clippy::too_many_arguments)]
pub(super) fn fit(
    dir: &Path,
    name: &str,
    config: &NetConfig,
    objective: Objective,
    x: &Tensor,
    views: &[View],
    options: &TrainOptions,
    outputs: Vec<String>,
    samples: usize,
) -> Result<NetworkCard> {
    let bar = progress_bar(options.epochs as u64, &format!("training {name}"));
    let start = std::time::Instant::now();
    let trained = train_views(config, objective, x, views, options, |e| {
        bar.inc(1);
        tracing::info!(
            network = name,
            epoch = e.epoch,
            train_loss = e.train_loss,
            val_loss = e.val_loss,
            "epoch"
        );
    })
    .with_context(|| format!("training {name}"))?;
    bar.finish_and_clear();
    let file = weights_file(name);
    let tmp = dir.join(format!(".{file}.tmp"));
    trained
        .vars
        .save(&tmp)
        .with_context(|| format!("writing {}", tmp.display()))?;
    std::fs::rename(&tmp, dir.join(&file))
        .with_context(|| format!("writing {}", dir.join(&file).display()))?;
    Ok(NetworkCard {
        name: name.to_string(),
        file,
        config: config.clone(),
        objective,
        outputs,
        samples,
        max_epochs: Some(options.epochs),
        epochs_run: trained.history.len(),
        best_epoch: trained.best_epoch,
        best_val_loss: trained.best_val_loss,
        train_seconds: start.elapsed().as_secs_f64(),
        merged_into: Vec::new(),
        trained_in: None,
        mirrors: mirror_names(views, options),
        sign_margin_deg: None,
        head_offset: None,
        targets: Vec::new(),
    })
}

/// The weights file of network `name` (`edge+` → `edge_pos.safetensors`).
pub(super) fn weights_file(name: &str) -> String {
    format!(
        "{}.safetensors",
        name.replace('+', "_pos").replace('-', "_neg")
    )
}

/// The mirrors a network's batches are seen through, as its card records them (none without
/// mirror augmentation).
pub(super) fn mirror_names(views: &[View], options: &TrainOptions) -> Vec<String> {
    if options.mirror_augment {
        views.iter().map(|v| format!("{:?}", v.mirror)).collect()
    } else {
        Vec::new()
    }
}
