//! The accuracy-vs-cost table behind the network's input
//! size, widths and dataset size. For each configuration it trains one class's regressor of a
//! model set (default: M3's `ellipsoid+`, the hardest surface class: X, Y and yaw) on the
//! training objects' frames of that class, then measures training time, images/s,
//! single-frame inference latency and the MAE of X, Y and yaw on the held-out objects' frames
//! of that class. Writes `model-cost.csv` and `model-cost.md`.

use std::collections::HashMap;
use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use candle_core::{Device, Tensor};
use serde::{Deserialize, Serialize};
use tacpalm_perception::dataset::{Dataset, PoseAxis, Sample, Table};
use tacpalm_perception::model_sets::{Class, Shape, angle_error, decode, encode};
use tacpalm_perception::net::{Activation, NetConfig};
use tacpalm_perception::train::{LrSchedule, Objective, TrainOptions, predict, train};

use crate::output::{cell, command_line, write_atomic, write_csv};
use crate::progress::progress_bar;
use crate::training::{ModelSetName, load_frames};

/// Options of `experiment model-cost`.
#[derive(Debug, Clone, clap::Args)]
pub struct ModelCostArgs {
    /// Dataset folder with `train/` and `test/` (from `tacpalm collect`).
    #[arg(long, default_value = "data/synthetic")]
    pub data: PathBuf,
    /// Model set whose class is trained.
    #[arg(long, value_enum, default_value = "m3")]
    pub model_set: ModelSetName,
    /// Class whose regressor is trained.
    #[arg(long, default_value = "ellipsoid+")]
    pub class: String,
    /// A configuration `INPUT/CHANNELS/PER_OBJECT`, e.g. `64/32-32-64-64-64/1000` (input side
    /// in pixels, the five convolution widths, training frames per object); repeatable.
    #[arg(long = "config", required = true)]
    pub configs: Vec<String>,
    /// Most epochs.
    #[arg(long, default_value_t = 40)]
    pub epochs: usize,
    /// Early-stopping patience, epochs.
    #[arg(long, default_value_t = 8)]
    pub patience: usize,
    /// Adam learning rate.
    #[arg(long, default_value_t = 1e-3)]
    pub learning_rate: f64,
    /// Learning-rate factor after `--lr-patience` epochs without improvement.
    #[arg(long, default_value_t = 0.5)]
    pub lr_decay: f64,
    /// Epochs without improvement before the learning rate decays.
    #[arg(long, default_value_t = 3)]
    pub lr_patience: usize,
    /// Learning-rate schedule: `plateau` (constant, times `--lr-decay` after `--lr-patience`
    /// epochs without improvement) or `cosine` (annealed step by step to zero at the last of
    /// `--epochs`; `--lr-decay` and `--lr-patience` unused).
    #[arg(long, default_value = "plateau")]
    pub lr_schedule: LrSchedule,
    /// Mini-batch size.
    #[arg(long, default_value_t = 32)]
    pub batch: usize,
    /// Scene whose preprocessing raw frames get.
    #[arg(long, default_value = "scenes/default.ron")]
    pub scene: PathBuf,
    /// Output folder.
    #[arg(long, default_value = "out/model-cost")]
    pub out: PathBuf,
}

/// One configuration's numbers.
#[derive(Debug, Clone, Serialize)]
pub struct CostRow {
    /// Input side, pixels.
    pub input_px: usize,
    /// Convolution widths.
    pub channels: [usize; 5],
    /// Training frames per object asked for.
    pub per_object: usize,
    /// Samples of the class used (before the 80/20 split).
    pub samples: usize,
    /// Epochs run / best epoch.
    pub epochs_run: usize,
    /// The epoch kept.
    pub best_epoch: usize,
    /// Wall time of training, s.
    pub train_s: f64,
    /// Training throughput, images/s (training passes only).
    pub train_images_per_s: f64,
    /// Single-frame inference latency, median, ms.
    pub infer_ms: f64,
    /// Held-out frames scored.
    pub test_frames: usize,
    /// MAE on the held-out objects: X mm, Y mm, yaw degrees (None where the class lacks it).
    pub x_mae_mm: Option<f64>,
    /// Y MAE, mm.
    pub y_mae_mm: Option<f64>,
    /// Yaw MAE, degrees.
    pub yaw_mae_deg: Option<f64>,
}

fn parse_config(text: &str) -> Result<(usize, [usize; 5], usize)> {
    let bad = || {
        format!(
            "--config '{text}': expected INPUT/CHANNELS/PER_OBJECT, e.g. 64/32-32-64-64-64/1000"
        )
    };
    let parts: Vec<&str> = text.split('/').collect();
    let [px, channels, per] = parts.as_slice() else {
        bail!(bad());
    };
    let channels: Vec<usize> = channels
        .split('-')
        .map(str::parse)
        .collect::<Result<_, _>>()
        .with_context(bad)?;
    let channels: [usize; 5] = channels.try_into().map_err(|_| anyhow::anyhow!(bad()))?;
    Ok((
        px.parse().with_context(bad)?,
        channels,
        per.parse().with_context(bad)?,
    ))
}

/// The samples of `class`, at most `per_object` per object label (file order).
fn class_samples(table: &Table, class: &Class, per_object: usize, set: ModelSetName) -> Table {
    let mut seen: HashMap<&str, usize> = HashMap::new();
    let mut samples: Vec<Sample> = Vec::new();
    for s in &table.samples {
        let count = seen.entry(s.label.as_str()).or_default();
        *count += 1;
        if *count > per_object {
            continue;
        }
        let Some(shape) = Shape::from_label(&s.label) else {
            continue;
        };
        let ci = set
            .set()
            .class_of(shape, s.get(PoseAxis::Rz).unwrap_or(0.0));
        if set.set().classes()[ci].name == class.name {
            samples.push(s.clone());
        }
    }
    Table {
        source: table.source.clone(),
        axes: table.axes.clone(),
        samples,
    }
}

/// Runs every configuration and writes the table (again after each configuration).
pub fn model_cost(args: &ModelCostArgs) -> Result<ModelCostSummary> {
    let Dataset::Split {
        train: train_table,
        held_out,
    } = Dataset::open(&args.data)?
    else {
        bail!(
            "{} has no train/ and test/ split; collect one with `tacpalm collect`",
            args.data.display()
        );
    };
    let set = args.model_set.set();
    if !set.has_classifier() {
        bail!("model-cost measures a class of M1, M2 or M3; --model-set single has no classes");
    }
    let Some(class) = set.classes().iter().find(|c| c.name == args.class) else {
        let names: Vec<&str> = set.classes().iter().map(|c| c.name).collect();
        bail!(
            "{:?} has no class '{}'; its classes: {}",
            set,
            args.class,
            names.join(", ")
        );
    };
    let configs = args
        .configs
        .iter()
        .map(|c| parse_config(c))
        .collect::<Result<Vec<_>>>()?;
    let pre = crate::scene::Scene::load(&args.scene)?.sensor.preprocessing;
    let test = class_samples(&held_out, class, usize::MAX, args.model_set);
    let activation = if class.is_edge() {
        Activation::Relu
    } else {
        Activation::Elu
    };
    let mut rows = Vec::new();
    for (px, channels, per_object) in configs {
        let chosen = class_samples(&train_table, class, per_object, args.model_set);
        if chosen.samples.len() < 8 || test.samples.is_empty() {
            bail!(
                "too few samples of class {} in {}",
                class.name,
                args.data.display()
            );
        }
        let x = load_frames(&chosen, &pre, px)?;
        let targets = encode_rows(class, &chosen)?;
        let config = NetConfig {
            channels,
            ..NetConfig::paper(px, activation, targets.dim(1)?)
        };
        let options = TrainOptions {
            epochs: args.epochs,
            patience: args.patience,
            batch: args.batch,
            learning_rate: args.learning_rate,
            lr_decay: args.lr_decay,
            lr_patience: args.lr_patience,
            lr_schedule: args.lr_schedule,
            ..TrainOptions::default()
        };
        let label = format!("{px}px {channels:?} {per_object}/object");
        let bar = progress_bar(args.epochs as u64, &label);
        let start = Instant::now();
        let trained = train(
            &config,
            Objective::Regression,
            &x,
            &targets,
            &options,
            |_| bar.inc(1),
        )?;
        let train_s = start.elapsed().as_secs_f64();
        bar.finish_and_clear();
        let n_train = x.dim(0)? - trained.val_indices.len();
        let epochs_run = trained.history.len();

        let test_x = load_frames(&test, &pre, px)?;
        let outputs = predict(&trained.net, &test_x)?.to_vec2::<f32>()?;
        let [x_mae_mm, y_mae_mm, yaw_mae_deg] = held_out_mae(class, &test, &outputs);
        let infer_ms = inference_ms(&trained.net, &test_x.narrow(0, 0, 1)?)?;
        let row = CostRow {
            input_px: px,
            channels,
            per_object,
            samples: chosen.samples.len(),
            epochs_run,
            best_epoch: trained.best_epoch,
            train_s,
            train_images_per_s: (n_train * epochs_run) as f64 / train_s,
            infer_ms,
            test_frames: test.samples.len(),
            x_mae_mm,
            y_mae_mm,
            yaw_mae_deg,
        };
        println!("{}", markdown_row(&row));
        rows.push(row);
        write_table(args, class.name, &rows)?;
    }
    Ok(ModelCostSummary {
        rows,
        table: args.out.join("model-cost.md"),
    })
}

/// The mean absolute error of X (mm), Y (mm) and yaw (degrees) of `outputs` (the
/// regressor's raw outputs, one per sample of `test`); `None` where the class has no such
/// coordinate.
fn held_out_mae(class: &Class, test: &Table, outputs: &[Vec<f32>]) -> [Option<f64>; 3] {
    let mut sums = [(0.0, 0usize); 3];
    for (s, out) in test.samples.iter().zip(outputs) {
        let e = decode(class, out);
        let shape = Shape::from_label(&s.label);
        let period = shape.and_then(Shape::yaw_period_deg);
        let errors = [
            e.x_mm.zip(s.get(PoseAxis::X)).map(|(a, b)| (a - b).abs()),
            e.y_mm.zip(s.get(PoseAxis::Y)).map(|(a, b)| (a - b).abs()),
            e.yaw_deg
                .zip(s.get(PoseAxis::Rz))
                .zip(period)
                .map(|((a, b), p)| angle_error(a, b, p)),
        ];
        for (sum, err) in sums.iter_mut().zip(errors) {
            if let Some(err) = err {
                sum.0 += err;
                sum.1 += 1;
            }
        }
    }
    sums.map(|(sum, n)| (n > 0).then(|| sum / n as f64))
}

/// The median latency of `net` on one `frame` over 50 runs after 5 warm-up runs, ms.
fn inference_ms(net: &tacpalm_perception::net::TactileNet, frame: &Tensor) -> Result<f64> {
    let mut times: Vec<f64> = (0..55)
        .map(|_| {
            let t = Instant::now();
            net.forward_t(frame, false)?.to_vec2::<f32>()?;
            Ok(t.elapsed().as_secs_f64() * 1e3)
        })
        .collect::<Result<_>>()?;
    times.drain(..5);
    times.sort_by(f64::total_cmp);
    Ok(times[times.len() / 2])
}

fn encode_rows(class: &Class, table: &Table) -> Result<Tensor> {
    let rows: Vec<Vec<f32>> = table
        .samples
        .iter()
        .map(|s| encode(class, s).with_context(|| format!("{} lacks a target", s.image.display())))
        .collect::<Result<_>>()?;
    let width = rows.first().map_or(0, Vec::len);
    Ok(Tensor::from_vec(
        rows.concat(),
        (table.samples.len(), width),
        &Device::Cpu,
    )?)
}

fn fmt(v: Option<f64>) -> String {
    v.map_or("—".into(), |v| format!("{v:.2}"))
}

fn markdown_row(r: &CostRow) -> String {
    format!(
        "| {} | {:?} | {} | {} | {}/{} | {:.0} | {:.0} | {:.2} | {} | {} | {} |",
        r.input_px,
        r.channels,
        r.per_object,
        r.samples,
        r.best_epoch,
        r.epochs_run,
        r.train_s,
        r.train_images_per_s,
        r.infer_ms,
        fmt(r.x_mae_mm),
        fmt(r.y_mae_mm),
        fmt(r.yaw_mae_deg)
    )
}

/// A row of `model-cost.csv`.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct CostRecord {
    /// Input side, pixels.
    pub input_px: usize,
    /// Convolution widths, `-`-separated.
    pub channels: String,
    /// Training frames per object asked for.
    pub per_object: usize,
    /// Samples of the class used.
    pub samples: usize,
    /// The epoch kept.
    pub best_epoch: usize,
    /// Epochs run.
    pub epochs_run: usize,
    /// Wall time of training, s.
    #[serde(serialize_with = "cell::fixed::<1, _>")]
    pub train_s: f64,
    /// Training throughput, images/s.
    #[serde(serialize_with = "cell::fixed::<1, _>")]
    pub train_images_per_s: f64,
    /// Single-frame inference latency, median, ms.
    #[serde(serialize_with = "cell::fixed::<3, _>")]
    pub infer_ms: f64,
    /// X MAE, mm.
    #[serde(serialize_with = "cell::opt::<4, _>")]
    pub x_mae_mm: Option<f64>,
    /// Y MAE, mm.
    #[serde(serialize_with = "cell::opt::<4, _>")]
    pub y_mae_mm: Option<f64>,
    /// Yaw MAE, degrees.
    #[serde(serialize_with = "cell::opt::<4, _>")]
    pub yaw_mae_deg: Option<f64>,
}

impl From<&CostRow> for CostRecord {
    fn from(r: &CostRow) -> Self {
        Self {
            input_px: r.input_px,
            channels: r.channels.map(|c| c.to_string()).join("-"),
            per_object: r.per_object,
            samples: r.samples,
            best_epoch: r.best_epoch,
            epochs_run: r.epochs_run,
            train_s: r.train_s,
            train_images_per_s: r.train_images_per_s,
            infer_ms: r.infer_ms,
            x_mae_mm: r.x_mae_mm,
            y_mae_mm: r.y_mae_mm,
            yaw_mae_deg: r.yaw_mae_deg,
        }
    }
}

/// What `experiment model-cost` made: a row per configuration and the table's path.
#[derive(Debug, Clone)]
pub struct ModelCostSummary {
    /// One per configuration, in the order of `--configs`.
    pub rows: Vec<CostRow>,
    /// The Markdown table written (`model-cost.md`).
    pub table: PathBuf,
}

impl std::fmt::Display for ModelCostSummary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} configurations; wrote {}",
            self.rows.len(),
            self.table.display()
        )
    }
}

fn write_table(args: &ModelCostArgs, class: &str, rows: &[CostRow]) -> Result<()> {
    let mut md = format!(
        "Class `{class}` of {:?}, held-out frames: {}. Command: `{}`\n\n| input (px) | channels | frames/object | samples | best/run epochs | train (s) | train images/s | inference (ms) | X MAE (mm) | Y MAE (mm) | yaw MAE (°) |\n|---|---|---|---|---|---|---|---|---|---|---|\n",
        args.model_set,
        rows.first().map_or(0, |r| r.test_frames),
        command_line()
    );
    for r in rows {
        md.push_str(&markdown_row(r));
        md.push('\n');
    }
    write_atomic(&args.out.join("model-cost.md"), md.as_bytes())?;
    let records: Vec<CostRecord> = rows.iter().map(CostRecord::from).collect();
    write_csv(&args.out.join("model-cost.csv"), &records)
}
