//! `tacpalm eval`: a Table-2-style evaluation (§V.A). Each trained model set classifies every
//! held-out frame, runs the chosen class's regressor and is scored against the truth: mean
//! absolute error of X, Y (mm) and yaw (degrees, modulo the shape's symmetry) per test object,
//! where the shape defines the coordinate, plus classification accuracy. Writes `table2.csv`,
//! `table2.md` and, per model set, `fig10_<set>.png` (predicted vs true X, Y and yaw) and,
//! with `--predictions`, `predictions_<set>.csv` (every frame's truth and estimate).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use serde::{Deserialize, Serialize};
use tacpalm_perception::dataset::{Dataset, PoseAxis, Sample};
use tacpalm_perception::model_sets::{Shape, angle_error, wrap};
use tacpalm_perception::{PoseGuess, PoseModel};

use crate::output::{cell, write_atomic, write_csv};
use crate::plot::{Panel, predicted_vs_true};
use crate::training::load_inputs;

/// Options of `eval`.
#[derive(Debug, Clone, clap::Args)]
pub struct EvalArgs {
    /// A trained model-set folder (holding `model_card.ron`); repeat for several sets.
    #[arg(long, required = true)]
    pub models: Vec<PathBuf>,
    /// Dataset folder; its held-out split (`val/`, `test/` or `csv_val/`) is used, else the single
    /// table.
    #[arg(long, default_value = "data/synthetic")]
    pub data: PathBuf,
    /// Scene whose preprocessing raw frames get (frames already thresholded to 0/255, at any
    /// size, are only resized to each network's input).
    #[arg(long, default_value = "scenes/default.ron")]
    pub scene: PathBuf,
    /// Output folder for table2.csv and table2.md.
    #[arg(long, default_value = "out/eval")]
    pub out: PathBuf,
    /// Estimate each frame's pose from it and its three mirror images, averaged (as scenes
    /// with `perception: (mirror: true)` do; the class is the frame's own).
    #[arg(long)]
    pub mirror: bool,
    /// Also write `predictions_<set>.csv`: per held-out frame its image, object, true pose
    /// and the set's class and estimate (mm, degrees; palm frame), for looking into errors.
    #[arg(long)]
    pub predictions: bool,
}

/// Errors of one model set on one object. MAEs are over the frames whose predicted class
/// estimates that coordinate; `shape_correct` tells how many were classified into a class of the
/// right shape.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ObjectScore {
    /// Frames scored.
    pub frames: usize,
    /// Frames classified into a class of the right shape.
    pub shape_correct: usize,
    /// Mean |X error|, mm (None where the shape has no X).
    pub x_mae_mm: Option<f64>,
    /// Mean |Y error|, mm.
    pub y_mae_mm: Option<f64>,
    /// Mean |yaw error| modulo the shape's period, degrees.
    pub yaw_mae_deg: Option<f64>,
}

/// Scores per model set and object: `scores[set][object]`.
pub type Scores = BTreeMap<String, BTreeMap<String, ObjectScore>>;

/// Evaluates every model set on the held-out frames and writes the tables.
pub fn evaluate(args: &EvalArgs) -> Result<Scores> {
    let table = match Dataset::open(&args.data)? {
        Dataset::Split { held_out, .. } => held_out,
        Dataset::Single(t) => t,
    };
    if table.samples.is_empty() {
        bail!("{} has no samples to evaluate", table.source.display());
    }
    let preprocessing = crate::scene::Scene::load(&args.scene)?.sensor.preprocessing;
    let mut scores = Scores::new();
    for dir in &args.models {
        let model = PoseModel::load(dir)?;
        let frames = load_inputs(&table, &preprocessing, &model.input_sizes())?;
        let guesses = if args.mirror {
            model.estimate_batch_mirrored(&frames)?
        } else {
            model.estimate_batch(&frames)?
        };
        let classes = model.card().model_set.classes();
        let mut sums: BTreeMap<String, [f64; 8]> = BTreeMap::new();
        let mut points: [Vec<(f64, f64)>; 3] = Default::default();
        for (sample, guess) in table.samples.iter().zip(&guesses) {
            let shape = Shape::from_label(&sample.label)
                .with_context(|| format!("label '{}' names no known shape", sample.label))?;
            let e = guess.estimate;
            let s = sums.entry(sample.label.clone()).or_default();
            s[0] += 1.0;
            if classes[guess.class].shapes.contains(&shape) {
                s[1] += 1.0;
            }
            let has = shape_axes(shape);
            if let (true, Some(x), Some(t)) = (has[0], e.x_mm, sample.get(PoseAxis::X)) {
                s[2] += (x - t).abs();
                s[3] += 1.0;
                points[0].push((t, x));
            }
            if let (true, Some(y), Some(t)) = (has[1], e.y_mm, sample.get(PoseAxis::Y)) {
                s[4] += (y - t).abs();
                s[5] += 1.0;
                points[1].push((t, y));
            }
            if let (Some(period), Some(yaw), Some(t)) =
                (shape.yaw_period_deg(), e.yaw_deg, sample.get(PoseAxis::Rz))
            {
                s[6] += angle_error(yaw, t, period);
                s[7] += 1.0;
                // Shown as the true yaw plus the error modulo the shape's symmetry.
                points[2].push((t, t + wrap(yaw - t, period)));
            }
        }
        let mut per_object: BTreeMap<String, usize> = BTreeMap::new();
        for sample in &table.samples {
            *per_object.entry(sample.label.clone()).or_default() += 1;
        }
        let name = format!("{:?}", model.card().model_set);
        if args.predictions {
            let path = args
                .out
                .join(format!("predictions_{}.csv", name.to_lowercase()));
            write_csv(&path, &predictions(&table.samples, &guesses))?;
        }
        let panels: Vec<Panel> = ["X (mm)", "Y (mm)", "yaw (°)"]
            .iter()
            .zip(points)
            .map(|(title, points)| Panel {
                title: title.to_string(),
                points,
            })
            .collect();
        let figure = args.out.join(format!("fig10_{}.png", name.to_lowercase()));
        predicted_vs_true(
            &figure,
            &format!("{name}: predicted vs true pose, held-out objects"),
            &panels,
        )?;
        let entry = scores.entry(name).or_default();
        for (object, frames) in per_object {
            let s = sums.get(&object).copied().unwrap_or_default();
            let mean = |sum: f64, n: f64| (n > 0.0).then(|| sum / n);
            entry.insert(
                object,
                ObjectScore {
                    frames,
                    shape_correct: s[1] as usize,
                    x_mae_mm: mean(s[2], s[3]),
                    y_mae_mm: mean(s[4], s[5]),
                    yaw_mae_deg: mean(s[6], s[7]),
                },
            );
        }
    }
    write_tables(&args.out, &scores)?;
    Ok(scores)
}

/// A row of `predictions_<set>.csv`: one held-out frame, its truth and the set's estimate
/// (empty where the class estimates no such coordinate).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct PredictionRecord {
    /// The frame's image file.
    pub image: PathBuf,
    /// Its object, `family-size`.
    pub object: String,
    /// True X, mm (palm frame).
    #[serde(serialize_with = "cell::opt::<3, _>")]
    pub true_x_mm: Option<f64>,
    /// True Y, mm.
    #[serde(serialize_with = "cell::opt::<3, _>")]
    pub true_y_mm: Option<f64>,
    /// True depth Z, mm.
    #[serde(serialize_with = "cell::opt::<3, _>")]
    pub true_z_mm: Option<f64>,
    /// True yaw, degrees.
    #[serde(serialize_with = "cell::opt::<3, _>")]
    pub true_yaw_deg: Option<f64>,
    /// The class the set chose.
    pub class: String,
    /// Whether it saw a flat top.
    pub flat_top: bool,
    /// Estimated X, mm.
    #[serde(serialize_with = "cell::opt::<3, _>")]
    pub x_mm: Option<f64>,
    /// Estimated Y, mm.
    #[serde(serialize_with = "cell::opt::<3, _>")]
    pub y_mm: Option<f64>,
    /// Estimated yaw, degrees.
    #[serde(serialize_with = "cell::opt::<3, _>")]
    pub yaw_deg: Option<f64>,
}

/// One record per frame of `samples`, with its guess.
fn predictions(samples: &[Sample], guesses: &[PoseGuess]) -> Vec<PredictionRecord> {
    samples
        .iter()
        .zip(guesses)
        .map(|(sample, guess)| PredictionRecord {
            image: sample.image.clone(),
            object: sample.label.clone(),
            true_x_mm: sample.get(PoseAxis::X),
            true_y_mm: sample.get(PoseAxis::Y),
            true_z_mm: sample.get(PoseAxis::Z),
            true_yaw_deg: sample.get(PoseAxis::Rz),
            class: guess.class_name.to_string(),
            flat_top: guess.flat_top,
            x_mm: guess.estimate.x_mm,
            y_mm: guess.estimate.y_mm,
            yaw_deg: guess.estimate.yaw_deg,
        })
        .collect()
}

/// A row of `table2.csv`: one model set on one held-out object. Each MAE is written as its
/// shortest exact decimal, so that a reader rounding it (`tacpalm report`) rounds the value
/// `table2.md` rounds, not a rounded one again.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Table2Record {
    /// `M1`, `M2` or `M3`.
    pub model_set: String,
    /// `family-size`.
    pub object: String,
    /// Frames scored.
    pub frames: usize,
    /// Fraction of frames classified into a class of the right shape.
    #[serde(serialize_with = "cell::fixed::<4, _>")]
    pub shape_accuracy: f64,
    /// X MAE, mm.
    #[serde(serialize_with = "cell::shortest")]
    pub x_mae_mm: Option<f64>,
    /// Y MAE, mm.
    #[serde(serialize_with = "cell::shortest")]
    pub y_mae_mm: Option<f64>,
    /// Yaw MAE, degrees.
    #[serde(serialize_with = "cell::shortest")]
    pub yaw_mae_deg: Option<f64>,
}

/// What `eval` made: the scores and the table's path.
#[derive(Debug, Clone)]
pub struct EvalSummary {
    /// Per model set and object.
    pub scores: Scores,
    /// The Markdown table written (`table2.md`).
    pub table: PathBuf,
}

impl EvalSummary {
    /// `scores`, their tables written into `out`.
    pub fn new(scores: Scores, out: &Path) -> Self {
        Self {
            scores,
            table: out.join("table2.md"),
        }
    }
}

impl std::fmt::Display for EvalSummary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let mm = |v: Option<f64>| v.map_or("—".to_string(), |v| format!("{v:.2}"));
        for (set, objects) in &self.scores {
            for (object, s) in objects {
                writeln!(
                    f,
                    "  {set} {object:<22} shape {:>3}/{:<3}  X {} mm  Y {} mm  yaw {}°",
                    s.shape_correct,
                    s.frames,
                    mm(s.x_mae_mm),
                    mm(s.y_mae_mm),
                    mm(s.yaw_mae_deg)
                )?;
            }
        }
        write!(f, "wrote {}", self.table.display())
    }
}

/// Which of X, Y a shape defines.
fn shape_axes(shape: Shape) -> [bool; 2] {
    match shape {
        Shape::Sphere | Shape::Ellipsoid => [true, true],
        Shape::LateralCylinder => [false, true],
        Shape::Edge => [true, false],
    }
}

fn write_tables(out: &Path, scores: &Scores) -> Result<()> {
    let fmt = |v: Option<f64>| v.map_or("—".to_string(), |v| format!("{v:.2}"));
    let mut records = Vec::new();
    let mut md = String::from(
        "MAE on the held-out frames; in brackets the paper's Table 2 (real palm) where it has the object.\n\n| model set | object | frames | shape acc. | X MAE (mm) | Y MAE (mm) | yaw MAE (°) |\n| --- | --- | --- | --- | --- | --- | --- |\n",
    );
    for (set, objects) in scores {
        for (object, s) in objects {
            let acc = s.shape_correct as f64 / s.frames.max(1) as f64;
            records.push(Table2Record {
                model_set: set.clone(),
                object: object.clone(),
                frames: s.frames,
                shape_accuracy: acc,
                x_mae_mm: s.x_mae_mm,
                y_mae_mm: s.y_mae_mm,
                yaw_mae_deg: s.yaw_mae_deg,
            });
            let paper = crate::paper::table2(object, set);
            let cell = |ours: Option<f64>, theirs: Option<f64>| match theirs {
                Some(p) => format!("{} ({p:.2})", fmt(ours)),
                None => fmt(ours),
            };
            md.push_str(&format!(
                "| {set} | {object} | {} | {:.0} % | {} | {} | {} |\n",
                s.frames,
                100.0 * acc,
                cell(s.x_mae_mm, paper.and_then(|p| p.x_mm)),
                cell(s.y_mae_mm, paper.and_then(|p| p.y_mm)),
                cell(s.yaw_mae_deg, paper.and_then(|p| p.yaw_deg))
            ));
        }
    }
    write_csv(&out.join("table2.csv"), &records)?;
    write_atomic(&out.join("table2.md"), md.as_bytes())?;
    Ok(())
}
