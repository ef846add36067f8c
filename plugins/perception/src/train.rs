//! Training one network: a seeded 80/20 split, Adam, mini-batches, and early stopping on the
//! validation loss (the best epoch's weights are kept). Mean squared error for regressors,
//! cross-entropy for classifiers.

use candle_core::{D, DType, Device, Result, Tensor};
use candle_nn::{AdamW, Optimizer, ParamsAdamW, VarMap};
use serde::{Deserialize, Serialize};

use crate::mirror::Mirror;
use crate::net::{NetConfig, SplitMix, TactileNet, seeded_net};

/// What a network learns.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Objective {
    /// Regression to targets in [−1, 1] (mean squared error).
    Regression,
    /// Classification into `outputs` classes (cross-entropy).
    Classification,
}

/// Training settings (paper: 80/20 split, 100 epochs, patience 10, Adam 1e-4, batch 16–64).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrainOptions {
    /// Most epochs.
    pub epochs: usize,
    /// Stop after this many epochs without a better validation loss.
    pub patience: usize,
    /// Mini-batch size.
    pub batch: usize,
    /// Adam learning rate.
    pub learning_rate: f64,
    /// Fraction of samples held out for validation.
    pub val_fraction: f64,
    /// Seed of the split, the shuffles and the initial weights.
    pub seed: u64,
    /// Multiply the learning rate by this when the validation loss has not improved for
    /// `lr_patience` epochs (1 keeps it constant).
    pub lr_decay: f64,
    /// Epochs without improvement before the learning rate decays.
    pub lr_patience: usize,
    /// How the learning rate moves over the run (absent in older cards: `Plateau`).
    pub lr_schedule: LrSchedule,
    /// The mini-batches were seen through the palm's mirrors ([`train_views`]); recorded in
    /// the model card (the caller builds the views; absent in older cards: `false`).
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub mirror_augment: bool,
}

impl Default for TrainOptions {
    fn default() -> Self {
        Self {
            epochs: 100,
            patience: 10,
            batch: 32,
            learning_rate: 1e-4,
            val_fraction: 0.2,
            seed: 1,
            lr_decay: 1.0,
            lr_patience: 3,
            lr_schedule: LrSchedule::Plateau,
            mirror_augment: false,
        }
    }
}

/// How the learning rate moves during training.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub enum LrSchedule {
    /// Constant, multiplied by `lr_decay` after `lr_patience` epochs without a better
    /// validation loss.
    #[default]
    Plateau,
    /// Cosine annealing step by step from `learning_rate` to zero at the last step of
    /// `epochs` (`lr_decay` and `lr_patience` unused): the last epochs take small steps, so
    /// the kept weights are not the noise of a large one.
    Cosine,
}

impl std::str::FromStr for LrSchedule {
    type Err = String;

    /// `plateau` or `cosine` (the command line's spelling).
    fn from_str(text: &str) -> std::result::Result<Self, String> {
        match text {
            "plateau" => Ok(Self::Plateau),
            "cosine" => Ok(Self::Cosine),
            other => Err(format!(
                "unknown learning-rate schedule '{other}': use plateau or cosine"
            )),
        }
    }
}

/// The cosine schedule's learning rate at `step` (from 0) of `total_steps`: `base` at the
/// first step, falling as half a cosine to 0 after the last.
pub fn cosine_learning_rate(base: f64, step: usize, total_steps: usize) -> f64 {
    let progress = step as f64 / total_steps.max(1) as f64;
    base * 0.5 * (1.0 + (std::f64::consts::PI * progress.min(1.0)).cos())
}

/// One epoch's numbers.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EpochReport {
    /// Epoch number, from 1.
    pub epoch: usize,
    /// Mean training loss.
    pub train_loss: f64,
    /// Validation loss.
    pub val_loss: f64,
}

/// A trained network with its history.
pub struct Trained {
    /// The weights (of the best epoch).
    pub vars: VarMap,
    /// The network using them.
    pub net: TactileNet,
    /// Every epoch run.
    pub history: Vec<EpochReport>,
    /// The epoch whose weights were kept.
    pub best_epoch: usize,
    /// Its validation loss.
    pub best_val_loss: f64,
    /// Indices (into the inputs) of the validation samples.
    pub val_indices: Vec<usize>,
}

/// Trains a network of shape `config` on `inputs` `[n, 1, px, px]` (f32 in [0, 1]) and
/// `targets` (`[n, k]` f32 for regression, `[n]` u32 class indices for classification).
/// `on_epoch` sees each epoch as it ends (for progress bars and logs).
pub fn train(
    config: &NetConfig,
    objective: Objective,
    inputs: &Tensor,
    targets: &Tensor,
    options: &TrainOptions,
    on_epoch: impl FnMut(&EpochReport),
) -> Result<Trained> {
    let views = [View {
        mirror: Mirror::None,
        targets: targets.clone(),
        weights: None,
    }];
    train_views(config, objective, inputs, &views, options, on_epoch)
}

/// The training samples seen through one of the palm's mirrors: the frames mirrored by
/// `mirror` and `targets`, the targets of the mirrored contacts (one row per input).
#[derive(Debug, Clone)]
pub struct View {
    /// How the frames are mirrored.
    pub mirror: Mirror,
    /// The targets of the mirrored frames, as [`train`] takes them.
    pub targets: Tensor,
    /// Regression only: which targets count towards the loss (1) and which do not (0), the
    /// shape of `targets` — a network whose heads serve several classes learns each frame's
    /// through its own class's outputs only ([`masked_mse`]). `None`: every target counts.
    pub weights: Option<Tensor>,
}

/// [`train`] with mirror augmentation: each mini-batch is seen through one of `views`, drawn
/// at random (the same number of steps as without). The first view must be the frames as they
/// are ([`Mirror::None`]); validation uses it alone. With one view this is [`train`], step for
/// step and bit for bit.
pub fn train_views(
    config: &NetConfig,
    objective: Objective,
    inputs: &Tensor,
    views: &[View],
    options: &TrainOptions,
    mut on_epoch: impl FnMut(&EpochReport),
) -> Result<Trained> {
    train_views_inspect(config, objective, inputs, views, options, |e, _| {
        on_epoch(e)
    })
}

/// [`train_views`], `on_epoch` also seeing the network as the epoch left it (to score it on
/// frames of one's own after every epoch, as a reference trainer prints).
pub fn train_views_inspect(
    config: &NetConfig,
    objective: Objective,
    inputs: &Tensor,
    views: &[View],
    options: &TrainOptions,
    mut on_epoch: impl FnMut(&EpochReport, &TactileNet),
) -> Result<Trained> {
    let n = check_views(objective, inputs, views)?;
    let first = &views[0];
    let mut rng = SplitMix(options.seed ^ 0xA5A5_A5A5);
    let (val_idx, mut train_idx) = split_validation(n, options.val_fraction, &mut rng);
    let val_x = pick(&val_idx, inputs)?;
    let val_y = pick(&val_idx, &first.targets)?;
    let val_w = first
        .weights
        .as_ref()
        .map(|w| pick(&val_idx, w))
        .transpose()?;
    let (vars, net) = seeded_net(config, options.seed)?;
    let mut opt = AdamW::new(
        vars.all_vars(),
        ParamsAdamW {
            lr: options.learning_rate,
            weight_decay: 0.0,
            ..Default::default()
        },
    )?;
    let mut history = Vec::new();
    let mut best = BestEpoch::default();
    // Batches of one sample are skipped (see `train_epoch`), so they are not steps.
    let steps_per_epoch = train_idx
        .chunks(options.batch.max(1))
        .filter(|c| c.len() >= 2)
        .count();
    let mut steps = Steps {
        done: 0,
        total: steps_per_epoch * options.epochs,
    };
    for epoch in 1..=options.epochs {
        shuffle(&mut train_idx, &mut rng);
        let batches = Batches {
            inputs,
            views,
            order: &train_idx,
        };
        let train_loss = train_epoch(
            &net, &mut opt, objective, options, &batches, &mut rng, &mut steps,
        )?;
        let val_out = predict(&net, &val_x)?;
        let val_loss = loss_of(objective, &val_out, &val_y, val_w.as_ref())?;
        let report = EpochReport {
            epoch,
            train_loss,
            val_loss: f64::from(val_loss.to_scalar::<f32>()?),
        };
        on_epoch(&report, &net);
        history.push(report);
        if best.after(&report, &vars, options, &mut opt)? == Progress::Stop {
            break;
        }
    }
    let (best_epoch, best_val_loss, weights) = best.kept()?;
    restore(&vars, &weights)?;
    Ok(Trained {
        vars,
        net,
        history,
        best_epoch,
        best_val_loss,
        val_indices: val_idx,
    })
}

/// Checks the views against the inputs and returns the number of samples: the first view
/// the frames as they are, one target row per input in each, weights only for regression
/// and shaped like the targets, and at least two samples.
fn check_views(objective: Objective, inputs: &Tensor, views: &[View]) -> Result<usize> {
    let n = inputs.dim(0)?;
    if views.first().is_none_or(|v| v.mirror != Mirror::None) {
        candle_core::bail!("the first training view must be the frames as they are");
    }
    for view in views {
        if view.targets.dim(0)? != n {
            candle_core::bail!(
                "one target row per input in every view (got {} rows for {n} inputs)",
                view.targets.dim(0)?
            );
        }
        if let Some(w) = &view.weights
            && (objective != Objective::Regression || w.dims() != view.targets.dims())
        {
            candle_core::bail!(
                "target weights are for regression, one per target (got {:?} for targets {:?})",
                w.dims(),
                view.targets.dims()
            );
        }
    }
    if n < 2 {
        candle_core::bail!("training needs at least 2 samples (got {n} inputs)");
    }
    Ok(n)
}

/// The seeded split of `n ≥ 2` samples: `(validation, training)` indices, the validation
/// share `val_fraction` of them, at least one in each.
fn split_validation(n: usize, val_fraction: f64, rng: &mut SplitMix) -> (Vec<usize>, Vec<usize>) {
    let mut order: Vec<usize> = (0..n).collect();
    shuffle(&mut order, rng);
    let n_val = ((n as f64 * val_fraction).round() as usize).clamp(1, n - 1);
    let (val, train) = order.split_at(n_val);
    (val.to_vec(), train.to_vec())
}

/// The rows `idx` of `t`.
fn pick(idx: &[usize], t: &Tensor) -> Result<Tensor> {
    let ids = Tensor::from_vec(
        idx.iter().map(|&i| i as u32).collect::<Vec<_>>(),
        idx.len(),
        &Device::Cpu,
    )?;
    t.index_select(&ids, 0)
}

/// The objective's loss: mean squared error (over the weighted entries, with weights) or
/// cross-entropy.
fn loss_of(objective: Objective, out: &Tensor, y: &Tensor, w: Option<&Tensor>) -> Result<Tensor> {
    match (objective, w) {
        (Objective::Regression, None) => candle_nn::loss::mse(out, y),
        (Objective::Regression, Some(w)) => masked_mse(out, y, w),
        (Objective::Classification, _) => candle_nn::loss::cross_entropy(out, y),
    }
}

/// One epoch's training samples: the inputs, the views, and the shuffled order.
struct Batches<'a> {
    inputs: &'a Tensor,
    views: &'a [View],
    order: &'a [usize],
}

/// Optimiser steps taken and planned (the cosine schedule's clock).
struct Steps {
    done: usize,
    total: usize,
}

/// One pass over the training samples in mini-batches, each seen through a view drawn at
/// random; returns the mean training loss.
fn train_epoch(
    net: &TactileNet,
    opt: &mut AdamW,
    objective: Objective,
    options: &TrainOptions,
    batches: &Batches,
    rng: &mut SplitMix,
    steps: &mut Steps,
) -> Result<f64> {
    let (mut sum, mut count) = (0.0, 0);
    for chunk in batches.order.chunks(options.batch.max(1)) {
        // Batch norm needs more than one sample per batch.
        if chunk.len() < 2 {
            continue;
        }
        let view = match batches.views.len() {
            1 => &batches.views[0],
            len => &batches.views[(rng.next_u64() % len as u64) as usize],
        };
        let x = view.mirror.frames(&pick(chunk, batches.inputs)?)?;
        let y = pick(chunk, &view.targets)?;
        let w = view.weights.as_ref().map(|w| pick(chunk, w)).transpose()?;
        let loss = loss_of(objective, &net.forward_t(&x, true)?, &y, w.as_ref())?;
        if options.lr_schedule == LrSchedule::Cosine {
            opt.set_learning_rate(cosine_learning_rate(
                options.learning_rate,
                steps.done,
                steps.total,
            ));
        }
        opt.backward_step(&loss)?;
        steps.done += 1;
        sum += f64::from(loss.to_scalar::<f32>()?);
        count += 1;
    }
    Ok(sum / count.max(1) as f64)
}

/// Whether training goes on after an epoch.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Progress {
    Go,
    Stop,
}

/// Early stopping: the best epoch so far (its number, validation loss and weights) and the
/// epochs since the learning rate last improved things.
#[derive(Default)]
struct BestEpoch {
    best: Option<(usize, f64, Vec<Tensor>)>,
    stalled: usize,
}

impl BestEpoch {
    /// Keeps `report`'s weights if its validation loss is the best yet; stops after
    /// `patience` epochs without one; on a plateau, decays the learning rate.
    fn after(
        &mut self,
        report: &EpochReport,
        vars: &VarMap,
        options: &TrainOptions,
        opt: &mut AdamW,
    ) -> Result<Progress> {
        let (epoch, val_loss) = (report.epoch, report.val_loss);
        if self.best.as_ref().is_none_or(|(_, b, _)| val_loss < *b) {
            self.best = Some((epoch, val_loss, snapshot(vars)?));
            self.stalled = 0;
        } else if self
            .best
            .as_ref()
            .is_some_and(|(e, _, _)| epoch - e >= options.patience)
        {
            return Ok(Progress::Stop);
        } else {
            self.stalled += 1;
            if options.lr_schedule == LrSchedule::Plateau
                && self.stalled >= options.lr_patience.max(1)
                && options.lr_decay < 1.0
            {
                opt.set_learning_rate(opt.learning_rate() * options.lr_decay);
                self.stalled = 0;
            }
        }
        Ok(Progress::Go)
    }

    /// The kept epoch, its validation loss and weights; an error if no epoch ran or the
    /// loss diverged.
    fn kept(self) -> Result<(usize, f64, Vec<Tensor>)> {
        let (epoch, loss, weights) = self
            .best
            .ok_or_else(|| candle_core::Error::Msg("no epoch was run; give at least one".into()))?;
        if !loss.is_finite() {
            candle_core::bail!(
                "training diverged: the validation loss is {loss} (epoch {epoch}); \
                 check the dataset's targets and lower the learning rate"
            );
        }
        Ok((epoch, loss, weights))
    }
}

/// Mean squared error of `outputs` against `targets` over the entries `weights` marks with 1
/// (those with 0 left out): for a network with one head per class, each frame learning
/// through its class's outputs only. Every tensor `[n, k]`; an all-zero `weights` gives 0.
pub fn masked_mse(outputs: &Tensor, targets: &Tensor, weights: &Tensor) -> Result<Tensor> {
    let squared = (outputs - targets)?.sqr()?.mul(weights)?.sum_all()?;
    let counted = weights.sum_all()?.maximum(1f64)?;
    squared.div(&counted)
}

/// Inference-mode outputs for `inputs` `[n, 1, px, px]`, in chunks that bound the memory.
pub fn predict(net: &TactileNet, inputs: &Tensor) -> Result<Tensor> {
    const CHUNK: usize = 256;
    let n = inputs.dim(0)?;
    let parts = (0..n)
        .step_by(CHUNK)
        .map(|start| net.forward_t(&inputs.narrow(0, start, CHUNK.min(n - start))?, false))
        .collect::<Result<Vec<_>>>()?;
    Tensor::cat(&parts, 0)
}

/// Predicted class per row of classifier outputs `[n, classes]`.
pub fn predicted_classes(outputs: &Tensor) -> Result<Vec<u32>> {
    outputs
        .argmax(D::Minus1)?
        .to_dtype(DType::U32)?
        .to_vec1::<u32>()
}

fn shuffle(v: &mut [usize], rng: &mut SplitMix) {
    for i in (1..v.len()).rev() {
        let j = (rng.next_u64() % (i as u64 + 1)) as usize;
        v.swap(i, j);
    }
}

fn sorted_vars(vars: &VarMap) -> Result<Vec<candle_core::Var>> {
    let data = vars
        .data()
        .lock()
        .map_err(|_| candle_core::Error::Msg("variable map lock poisoned".into()))?;
    let mut named: Vec<(&String, &candle_core::Var)> = data.iter().collect();
    named.sort_by(|a, b| a.0.cmp(b.0));
    Ok(named.into_iter().map(|(_, v)| v.clone()).collect())
}

fn snapshot(vars: &VarMap) -> Result<Vec<Tensor>> {
    sorted_vars(vars)?
        .iter()
        .map(|v| v.as_tensor().copy())
        .collect()
}

fn restore(vars: &VarMap, weights: &[Tensor]) -> Result<()> {
    for (var, w) in sorted_vars(vars)?.iter().zip(weights) {
        var.set(w)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests;
