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
    let n = inputs.dim(0)?;
    let Some(first) = views.first().filter(|v| v.mirror == Mirror::None) else {
        candle_core::bail!("the first training view must be the frames as they are");
    };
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
    let targets = &first.targets;
    if n < 2 {
        candle_core::bail!("training needs at least 2 samples (got {n} inputs)");
    }
    let mut rng = SplitMix(options.seed ^ 0xA5A5_A5A5);
    let mut order: Vec<usize> = (0..n).collect();
    shuffle(&mut order, &mut rng);
    let n_val = ((n as f64 * options.val_fraction).round() as usize).clamp(1, n - 1);
    let (val_idx, train_idx) = order.split_at(n_val);
    let val_idx = val_idx.to_vec();
    let mut train_idx = train_idx.to_vec();
    let pick = |idx: &[usize], t: &Tensor| -> Result<Tensor> {
        let ids = Tensor::from_vec(
            idx.iter().map(|&i| i as u32).collect::<Vec<_>>(),
            idx.len(),
            &Device::Cpu,
        )?;
        t.index_select(&ids, 0)
    };
    let (val_x, val_y) = (pick(&val_idx, inputs)?, pick(&val_idx, targets)?);
    let val_w = match &first.weights {
        Some(w) => Some(pick(&val_idx, w)?),
        None => None,
    };

    let (vars, net) = seeded_net(config, options.seed)?;
    let mut opt = AdamW::new(
        vars.all_vars(),
        ParamsAdamW {
            lr: options.learning_rate,
            weight_decay: 0.0,
            ..Default::default()
        },
    )?;
    let loss_of = |out: &Tensor, y: &Tensor, w: Option<&Tensor>| match (objective, w) {
        (Objective::Regression, None) => candle_nn::loss::mse(out, y),
        (Objective::Regression, Some(w)) => masked_mse(out, y, w),
        (Objective::Classification, _) => candle_nn::loss::cross_entropy(out, y),
    };
    let mut history = Vec::new();
    let mut best: Option<(usize, f64, Vec<Tensor>)> = None;
    let mut stalled = 0;
    // Batches of one sample are skipped (below), so they are not steps.
    let steps_per_epoch = train_idx
        .chunks(options.batch.max(1))
        .filter(|c| c.len() >= 2)
        .count();
    let total_steps = steps_per_epoch * options.epochs;
    let mut step = 0;
    for epoch in 1..=options.epochs {
        shuffle(&mut train_idx, &mut rng);
        let (mut sum, mut batches) = (0.0, 0);
        for chunk in train_idx.chunks(options.batch.max(1)) {
            // Batch norm needs more than one sample per batch.
            if chunk.len() < 2 {
                continue;
            }
            let view = match views.len() {
                1 => first,
                len => &views[(rng.next_u64() % len as u64) as usize],
            };
            let x = view.mirror.frames(&pick(chunk, inputs)?)?;
            let y = pick(chunk, &view.targets)?;
            let w = match &view.weights {
                Some(w) => Some(pick(chunk, w)?),
                None => None,
            };
            let loss = loss_of(&net.forward_t(&x, true)?, &y, w.as_ref())?;
            if options.lr_schedule == LrSchedule::Cosine {
                opt.set_learning_rate(cosine_learning_rate(
                    options.learning_rate,
                    step,
                    total_steps,
                ));
            }
            opt.backward_step(&loss)?;
            step += 1;
            sum += f64::from(loss.to_scalar::<f32>()?);
            batches += 1;
        }
        let val_out = predict(&net, &val_x)?;
        let val_loss = f64::from(loss_of(&val_out, &val_y, val_w.as_ref())?.to_scalar::<f32>()?);
        let report = EpochReport {
            epoch,
            train_loss: sum / batches.max(1) as f64,
            val_loss,
        };
        on_epoch(&report);
        history.push(report);
        if best.as_ref().is_none_or(|(_, b, _)| val_loss < *b) {
            best = Some((epoch, val_loss, snapshot(&vars)?));
            stalled = 0;
        } else if best
            .as_ref()
            .is_some_and(|(e, _, _)| epoch - e >= options.patience)
        {
            break;
        } else {
            stalled += 1;
            if options.lr_schedule == LrSchedule::Plateau
                && stalled >= options.lr_patience.max(1)
                && options.lr_decay < 1.0
            {
                opt.set_learning_rate(opt.learning_rate() * options.lr_decay);
                stalled = 0;
            }
        }
    }
    let (best_epoch, best_val_loss, weights) =
        best.ok_or_else(|| candle_core::Error::Msg("no epoch was run; give at least one".into()))?;
    if !best_val_loss.is_finite() {
        candle_core::bail!(
            "training diverged: the validation loss is {best_val_loss} (epoch {best_epoch}); \
             check the dataset's targets and lower the learning rate"
        );
    }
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
mod tests {
    use super::*;
    use crate::net::Activation;

    /// Frames with one bright square whose column the network must find.
    fn squares(n: usize, px: usize) -> (Tensor, Tensor, Vec<f32>) {
        let mut rng = SplitMix(9);
        let (mut pixels, mut targets) = (vec![0f32; n * px * px], Vec::new());
        for s in 0..n {
            let col = (rng.unit() * (px - 8) as f64) as usize;
            for r in px / 2 - 4..px / 2 + 4 {
                for c in col..col + 8 {
                    pixels[s * px * px + r * px + c] = 1.0;
                }
            }
            targets.push((col as f32 / (px - 8) as f32) * 2.0 - 1.0);
        }
        let x = Tensor::from_vec(pixels, (n, 1, px, px), &Device::Cpu).unwrap();
        let y = Tensor::from_vec(targets.clone(), (n, 1), &Device::Cpu).unwrap();
        (x, y, targets)
    }

    /// A small net for [`squares`] and the settings that train it.
    fn tiny_net() -> (NetConfig, TrainOptions) {
        let cfg = NetConfig {
            input_px: 32,
            channels: [4, 8, 8, 8, 8],
            dense: 16,
            activation: Activation::Elu,
            outputs: 1,
        };
        let opts = TrainOptions {
            epochs: 30,
            patience: 30,
            batch: 16,
            learning_rate: 3e-3,
            ..Default::default()
        };
        (cfg, opts)
    }

    /// The validation loss is well below the predict-the-mean baseline on the validation
    /// samples.
    fn assert_learned(t: &Trained, targets: &[f32]) {
        let val: Vec<f32> = t.val_indices.iter().map(|&i| targets[i]).collect();
        let mean = val.iter().sum::<f32>() / val.len() as f32;
        let baseline = val.iter().map(|v| (v - mean).powi(2)).sum::<f32>() / val.len() as f32;
        assert!(
            t.best_val_loss < 0.5 * f64::from(baseline),
            "val loss {} vs baseline {baseline}",
            t.best_val_loss
        );
    }

    #[test]
    fn the_cosine_rate_falls_from_the_base_to_zero() {
        assert_eq!(cosine_learning_rate(1e-3, 0, 100), 1e-3);
        assert!((cosine_learning_rate(1e-3, 50, 100) - 5e-4).abs() < 1e-12);
        assert!(cosine_learning_rate(1e-3, 99, 100) < 1e-6);
        assert_eq!(cosine_learning_rate(1e-3, 100, 100), 0.0);
        assert_eq!(cosine_learning_rate(1e-3, 500, 100), 0.0);
        let rates: Vec<f64> = (0..=100)
            .map(|s| cosine_learning_rate(1.0, s, 100))
            .collect();
        assert!(rates.windows(2).all(|w| w[1] <= w[0]));
        assert_eq!("cosine".parse(), Ok(LrSchedule::Cosine));
        assert!(
            "linear"
                .parse::<LrSchedule>()
                .unwrap_err()
                .contains("plateau or cosine")
        );
    }

    #[test]
    fn a_small_net_learns_with_the_cosine_schedule() {
        let (x, y, targets) = squares(96, 32);
        let (cfg, opts) = tiny_net();
        let opts = TrainOptions {
            lr_schedule: LrSchedule::Cosine,
            ..opts
        };
        let t = train(&cfg, Objective::Regression, &x, &y, &opts, |_| {}).unwrap();
        assert_learned(&t, &targets);
    }

    #[test]
    fn a_small_net_learns_where_a_square_is() {
        let (x, y, targets) = squares(96, 32);
        let (cfg, opts) = tiny_net();
        let t = train(&cfg, Objective::Regression, &x, &y, &opts, |_| {}).unwrap();
        assert_learned(&t, &targets);
        assert!(t.history.len() <= 30 && t.best_epoch >= 1);
    }

    #[test]
    fn masked_mse_counts_only_the_weighted_outputs() {
        let t = |rows: [[f32; 2]; 2]| Tensor::new(&rows, &Device::Cpu).unwrap();
        let (out, y) = (t([[1.0, 5.0], [2.0, -1.0]]), t([[0.0, 0.0], [0.0, 3.0]]));
        let mse = |w: &Tensor| masked_mse(&out, &y, w).unwrap().to_scalar::<f32>().unwrap();
        // (1² + (−1 − 3)²) / 2.
        assert_eq!(mse(&t([[1.0, 0.0], [0.0, 1.0]])), 8.5);
        assert_eq!(mse(&t([[0.0, 0.0], [0.0, 0.0]])), 0.0);
        let all = t([[1.0, 1.0], [1.0, 1.0]]);
        let plain = candle_nn::loss::mse(&out, &y).unwrap();
        assert_eq!(mse(&all), plain.to_scalar::<f32>().unwrap());
    }

    #[test]
    fn each_head_learns_from_the_frames_weighted_for_it() {
        // Two heads: the first learns the square's column on the even frames, the second its
        // negation on the odd ones; each head's other entries hold the other head's target.
        // With the weights both learn; counted everywhere, the two contradict each other.
        let (x, _, targets) = squares(96, 32);
        let (cfg, opts) = tiny_net();
        let cfg = NetConfig { outputs: 2, ..cfg };
        let (mut rows, mut marks) = (Vec::new(), Vec::new());
        for (i, &t) in targets.iter().enumerate() {
            let even = i % 2 == 0;
            rows.extend(if even { [t, t] } else { [-t, -t] });
            marks.extend(if even { [1f32, 0.0] } else { [0.0, 1.0] });
        }
        let y = Tensor::from_vec(rows, (96, 2), &Device::Cpu).unwrap();
        let w = Tensor::from_vec(marks, (96, 2), &Device::Cpu).unwrap();
        let view = |weights| View {
            mirror: Mirror::None,
            targets: y.clone(),
            weights,
        };
        let headed = train_views(
            &cfg,
            Objective::Regression,
            &x,
            &[view(Some(w))],
            &opts,
            |_| {},
        );
        let headed = headed.unwrap();
        assert_learned(&headed, &targets);
        let mixed = train_views(
            &cfg,
            Objective::Regression,
            &x,
            &[view(None)],
            &opts,
            |_| {},
        );
        let mixed = mixed.unwrap();
        assert!(
            mixed.best_val_loss > 2.0 * headed.best_val_loss,
            "{} vs {}",
            mixed.best_val_loss,
            headed.best_val_loss
        );
        // Weights of another shape are refused.
        let bad = Tensor::ones((96, 1), DType::F32, &Device::Cpu).unwrap();
        assert!(
            train_views(
                &cfg,
                Objective::Regression,
                &x,
                &[view(Some(bad))],
                &opts,
                |_| {}
            )
            .is_err()
        );
    }

    #[test]
    fn mirrored_views_teach_the_mirrored_targets() {
        // The square's column, mirrored across the frame, is at the negated target: a net that
        // sees half its batches mirrored with negated targets still learns where the square is
        // (validated on the frames as they are), and one told the unmirrored targets for the
        // mirrored frames does not.
        let (x, y, targets) = squares(96, 32);
        let (cfg, opts) = tiny_net();
        let view = |mirror, targets: &Tensor| View {
            mirror,
            targets: targets.clone(),
            weights: None,
        };
        let right = [view(Mirror::None, &y), view(Mirror::X, &y.neg().unwrap())];
        let wrong = [view(Mirror::None, &y), view(Mirror::X, &y)];
        let t = train_views(&cfg, Objective::Regression, &x, &right, &opts, |_| {}).unwrap();
        let w = train_views(&cfg, Objective::Regression, &x, &wrong, &opts, |_| {}).unwrap();
        assert_learned(&t, &targets);
        assert!(
            w.best_val_loss > 2.0 * t.best_val_loss,
            "{} vs {}",
            w.best_val_loss,
            t.best_val_loss
        );
        // The frames as they are come first.
        let flipped_first = [view(Mirror::X, &y)];
        assert!(
            train_views(
                &cfg,
                Objective::Regression,
                &x,
                &flipped_first,
                &opts,
                |_| {}
            )
            .is_err()
        );
    }
}
