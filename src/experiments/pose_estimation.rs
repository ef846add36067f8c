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
use tacpalm_perception::model_sets::{Class, ModelSet, Shape, angle_error, wrap};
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
/// estimates that coordinate (M1–M3: where the object's shape defines it; a one-shape set:
/// every coordinate it learned); `shape_correct` tells how many were classified into a class
/// of the right shape (0 for a one-shape set, which has no classifier).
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
    /// Mean |depth error|, mm (one-shape sets that learned it).
    pub z_mae_mm: Option<f64>,
    /// Mean |Rx error|, degrees (one-shape sets that learned it).
    pub rx_mae_deg: Option<f64>,
    /// Mean |Ry error|, degrees (one-shape sets that learned it).
    pub ry_mae_deg: Option<f64>,
}

impl ObjectScore {
    /// The MAE of `axis` (mm or degrees), if scored.
    pub fn mae(&self, axis: PoseAxis) -> Option<f64> {
        match axis {
            PoseAxis::X => self.x_mae_mm,
            PoseAxis::Y => self.y_mae_mm,
            PoseAxis::Z => self.z_mae_mm,
            PoseAxis::Rx => self.rx_mae_deg,
            PoseAxis::Ry => self.ry_mae_deg,
            PoseAxis::Rz => self.yaw_mae_deg,
        }
    }
}

/// Scores per model set and object: `scores[set][object]`.
pub type Scores = BTreeMap<String, BTreeMap<String, ObjectScore>>;

/// The object name of the frames of a dataset with no object column.
pub const ALL_FRAMES: &str = "all frames";

/// Running sums of one object's scores: frames, frames of the right shape, and per axis the
/// summed absolute error and the frames it was scored on.
#[derive(Debug, Clone, Copy, Default)]
struct Sums {
    frames: usize,
    shape_correct: usize,
    errors: [(f64, usize); 6],
}

impl Sums {
    fn score(&self) -> ObjectScore {
        let mae = |axis: PoseAxis| {
            let (sum, n) = self.errors[axis as usize];
            (n > 0).then(|| sum / n as f64)
        };
        ObjectScore {
            frames: self.frames,
            shape_correct: self.shape_correct,
            x_mae_mm: mae(PoseAxis::X),
            y_mae_mm: mae(PoseAxis::Y),
            yaw_mae_deg: mae(PoseAxis::Rz),
            z_mae_mm: mae(PoseAxis::Z),
            rx_mae_deg: mae(PoseAxis::Rx),
            ry_mae_deg: mae(PoseAxis::Ry),
        }
    }
}

/// One frame's scored coordinates: per axis its |error| and the point (true, shown) for the
/// figure, a rotation shown as the truth plus its error modulo the period.
type FrameScore = [Option<(f64, (f64, f64))>; 6];

/// Scores a frame of a set of classes: the coordinates its object's shape defines, yaw modulo
/// the shape's period; also whether the class chosen holds the shape.
fn score_classified(
    sample: &Sample,
    guess: &PoseGuess,
    classes: &[Class],
) -> Result<(FrameScore, bool)> {
    let shape = Shape::from_label(&sample.label).with_context(|| {
        format!(
            "{}: label '{}' names no known shape; a set of classes is scored by shape (a \
             dataset of one shape takes a Single set)",
            sample.image.display(),
            sample.label
        )
    })?;
    let right = classes[guess.class].shapes.contains(&shape);
    let has = shape_axes(shape);
    let mut out: FrameScore = Default::default();
    for (axis, defined) in [(PoseAxis::X, has[0]), (PoseAxis::Y, has[1])] {
        if let (true, Some(e), Some(t)) = (defined, guess.estimate.get(axis), sample.get(axis)) {
            out[axis as usize] = Some(((e - t).abs(), (t, e)));
        }
    }
    if let (Some(period), Some(e), Some(t)) = (
        shape.yaw_period_deg(),
        guess.estimate.yaw_deg,
        sample.get(PoseAxis::Rz),
    ) {
        out[PoseAxis::Rz as usize] =
            Some((angle_error(e, t, period), (t, t + wrap(e - t, period))));
    }
    Ok((out, right))
}

/// Scores a frame of a one-shape set: every coordinate it estimates and the frame has,
/// rotations modulo 360°.
fn score_single(sample: &Sample, guess: &PoseGuess) -> FrameScore {
    let mut out: FrameScore = Default::default();
    for axis in PoseAxis::ALL {
        let (Some(e), Some(t)) = (guess.estimate.get(axis), sample.get(axis)) else {
            continue;
        };
        out[axis as usize] = Some(match axis.is_rotation() {
            true => (angle_error(e, t, 360.0), (t, t + wrap(e - t, 360.0))),
            false => ((e - t).abs(), (t, e)),
        });
    }
    out
}

/// The axes a figure shows for a set: M1–M3's X, Y and yaw; a one-shape set's targets.
fn figure_axes(model: &PoseModel) -> Vec<PoseAxis> {
    let card = model.card();
    match card.model_set {
        ModelSet::Single => card
            .targets
            .iter()
            .filter_map(|t| PoseAxis::parse(t).ok())
            .collect(),
        _ => vec![PoseAxis::X, PoseAxis::Y, PoseAxis::Rz],
    }
}

/// An axis as a figure or table names it, with its unit.
fn axis_title(axis: PoseAxis) -> &'static str {
    match axis {
        PoseAxis::X => "X (mm)",
        PoseAxis::Y => "Y (mm)",
        PoseAxis::Z => "Z (mm)",
        PoseAxis::Rx => "Rx (°)",
        PoseAxis::Ry => "Ry (°)",
        PoseAxis::Rz => "yaw (°)",
    }
}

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
        let set = model.card().model_set;
        let mut sums: BTreeMap<String, Sums> = BTreeMap::new();
        let mut points: [Vec<(f64, f64)>; 6] = Default::default();
        for (sample, guess) in table.samples.iter().zip(&guesses) {
            let (scored, right) = match set {
                ModelSet::Single => (score_single(sample, guess), false),
                _ => score_classified(sample, guess, set.classes())?,
            };
            let object = match sample.label.is_empty() {
                true => ALL_FRAMES.to_string(),
                false => sample.label.clone(),
            };
            let s = sums.entry(object).or_default();
            s.frames += 1;
            s.shape_correct += usize::from(right);
            for (k, (error, point)) in scored
                .iter()
                .enumerate()
                .filter_map(|(k, v)| Some((k, (*v)?)))
            {
                s.errors[k].0 += error;
                s.errors[k].1 += 1;
                points[k].push(point);
            }
        }
        let name = format!("{set:?}");
        if args.predictions {
            let path = args
                .out
                .join(format!("predictions_{}.csv", name.to_lowercase()));
            write_csv(&path, &predictions(&table.samples, &guesses))?;
        }
        let panels: Vec<Panel> = figure_axes(&model)
            .into_iter()
            .map(|axis| Panel {
                title: axis_title(axis).to_string(),
                points: std::mem::take(&mut points[axis as usize]),
            })
            .collect();
        let figure = args.out.join(format!("fig10_{}.png", name.to_lowercase()));
        predicted_vs_true(
            &figure,
            &format!("{name}: predicted vs true pose, held-out objects"),
            &panels,
        )?;
        let entry = scores.entry(name).or_default();
        entry.extend(sums.into_iter().map(|(object, s)| (object, s.score())));
    }
    let sensor = crate::commands::collect::recorded_sensor(&args.data);
    write_tables(&args.out, &scores, sensor.as_deref())?;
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
    /// True Rx, degrees.
    #[serde(default, serialize_with = "cell::opt::<3, _>")]
    pub true_rx_deg: Option<f64>,
    /// True Ry, degrees.
    #[serde(default, serialize_with = "cell::opt::<3, _>")]
    pub true_ry_deg: Option<f64>,
    /// Estimated depth Z, mm (one-shape sets).
    #[serde(default, serialize_with = "cell::opt::<3, _>")]
    pub z_mm: Option<f64>,
    /// Estimated Rx, degrees (one-shape sets).
    #[serde(default, serialize_with = "cell::opt::<3, _>")]
    pub rx_deg: Option<f64>,
    /// Estimated Ry, degrees (one-shape sets).
    #[serde(default, serialize_with = "cell::opt::<3, _>")]
    pub ry_deg: Option<f64>,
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
            true_rx_deg: sample.get(PoseAxis::Rx),
            true_ry_deg: sample.get(PoseAxis::Ry),
            z_mm: guess.estimate.z_mm,
            rx_deg: guess.estimate.rx_deg,
            ry_deg: guess.estimate.ry_deg,
        })
        .collect()
}

/// A row of `table2.csv`: one model set on one held-out object. Each MAE is written as its
/// shortest exact decimal, so that a reader rounding it (`tacpalm report`) rounds the value
/// `table2.md` rounds, not a rounded one again.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Table2Record {
    /// `M1`, `M2`, `M3` or `Single`.
    pub model_set: String,
    /// `family-size` ([`ALL_FRAMES`] for a dataset with no object column).
    pub object: String,
    /// Frames scored.
    pub frames: usize,
    /// Fraction of frames classified into a class of the right shape (empty: a one-shape
    /// set, which has no classifier).
    #[serde(serialize_with = "cell::opt::<4, _>")]
    pub shape_accuracy: Option<f64>,
    /// X MAE, mm.
    #[serde(serialize_with = "cell::shortest")]
    pub x_mae_mm: Option<f64>,
    /// Y MAE, mm.
    #[serde(serialize_with = "cell::shortest")]
    pub y_mae_mm: Option<f64>,
    /// Depth MAE, mm (a table written before 2026-12-24 has no such column).
    #[serde(default, serialize_with = "cell::shortest")]
    pub z_mae_mm: Option<f64>,
    /// Rx MAE, degrees.
    #[serde(default, serialize_with = "cell::shortest")]
    pub rx_mae_deg: Option<f64>,
    /// Ry MAE, degrees.
    #[serde(default, serialize_with = "cell::shortest")]
    pub ry_mae_deg: Option<f64>,
    /// Yaw MAE, degrees.
    #[serde(serialize_with = "cell::shortest")]
    pub yaw_mae_deg: Option<f64>,
    /// The sensor the frames came from, as the dataset's `collection.ron` names it (empty:
    /// not named, as in a real set or one collected before 2026-12-25).
    #[serde(default)]
    pub sensor: Option<String>,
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
                let shape = match set.as_str() {
                    "Single" => format!("{} frames", s.frames),
                    _ => format!("shape {:>3}/{:<3}", s.shape_correct, s.frames),
                };
                write!(
                    f,
                    "  {set} {object:<22} {shape}  X {} mm  Y {} mm  yaw {}°",
                    mm(s.x_mae_mm),
                    mm(s.y_mae_mm),
                    mm(s.yaw_mae_deg)
                )?;
                for (name, unit, mae) in [
                    ("Z", " mm", s.z_mae_mm),
                    ("Rx", "°", s.rx_mae_deg),
                    ("Ry", "°", s.ry_mae_deg),
                ] {
                    if let Some(v) = mae {
                        write!(f, "  {name} {v:.2}{unit}")?;
                    }
                }
                writeln!(f)?;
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

fn write_tables(out: &Path, scores: &Scores, sensor: Option<&str>) -> Result<()> {
    let axes = table_axes(scores);
    let mut records = Vec::new();
    let from = sensor.map_or(String::new(), |s| format!(" of the {s}"));
    let mut md = format!(
        "MAE on the held-out frames{from}; in brackets the paper's Table 2 (real palm) where it has the object.\n\n| model set | object | frames | shape acc. |",
    );
    for &axis in &axes {
        md.push_str(&format!(" {} |", mae_heading(axis)));
    }
    md.push_str(&format!("\n|{}\n", " --- |".repeat(4 + axes.len())));
    for (set, objects) in scores {
        for (object, s) in objects {
            let acc = (set != "Single").then(|| s.shape_correct as f64 / s.frames.max(1) as f64);
            records.push(Table2Record {
                model_set: set.clone(),
                object: object.clone(),
                frames: s.frames,
                shape_accuracy: acc,
                x_mae_mm: s.x_mae_mm,
                y_mae_mm: s.y_mae_mm,
                z_mae_mm: s.z_mae_mm,
                rx_mae_deg: s.rx_mae_deg,
                ry_mae_deg: s.ry_mae_deg,
                yaw_mae_deg: s.yaw_mae_deg,
                sensor: sensor.map(str::to_owned),
            });
            let paper = crate::paper::table2(object, set);
            let theirs = |axis: PoseAxis| match axis {
                PoseAxis::X => paper.and_then(|p| p.x_mm),
                PoseAxis::Y => paper.and_then(|p| p.y_mm),
                PoseAxis::Rz => paper.and_then(|p| p.yaw_deg),
                _ => None,
            };
            let acc = acc.map_or("—".to_string(), |a| format!("{:.0} %", 100.0 * a));
            md.push_str(&format!("| {set} | {object} | {} | {acc} |", s.frames));
            for &axis in &axes {
                let ours = s.mae(axis).map_or("—".to_string(), |v| format!("{v:.2}"));
                match theirs(axis) {
                    Some(p) => md.push_str(&format!(" {ours} ({p:.2}) |")),
                    None => md.push_str(&format!(" {ours} |")),
                }
            }
            md.push('\n');
        }
    }
    write_csv(&out.join("table2.csv"), &records)?;
    write_atomic(&out.join("table2.md"), md.as_bytes())?;
    Ok(())
}

/// The MAE columns of `table2.md`: X, Y and yaw where a set of classes was evaluated, and
/// every other axis some set scored, in column order (X, Y, Z, Rx, Ry, yaw).
fn table_axes(scores: &Scores) -> Vec<PoseAxis> {
    let classified = scores.keys().any(|set| set != "Single");
    PoseAxis::ALL
        .into_iter()
        .filter(|&axis| {
            let paper_axis = matches!(axis, PoseAxis::X | PoseAxis::Y | PoseAxis::Rz);
            let scored = scores
                .values()
                .flat_map(|o| o.values())
                .any(|s| s.mae(axis).is_some());
            (classified && paper_axis) || scored
        })
        .collect()
}

/// An MAE column's heading, with its unit.
fn mae_heading(axis: PoseAxis) -> String {
    let title = axis_title(axis);
    let (name, unit) = title.split_once(' ').unwrap_or((title, ""));
    format!("{name} MAE {unit}")
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::output::read_csv;

    /// The scores a committed `table2.csv` records (shape counts from the accuracy), and the
    /// sensor it names.
    fn scores_of(path: &Path) -> (Scores, Option<String>) {
        let rows: Vec<Table2Record> = read_csv(path).unwrap();
        let sensor = rows.first().and_then(|r| r.sensor.clone());
        let mut scores = Scores::new();
        for r in rows {
            let score = ObjectScore {
                frames: r.frames,
                shape_correct: (r.shape_accuracy.unwrap_or(0.0) * r.frames as f64).round() as usize,
                x_mae_mm: r.x_mae_mm,
                y_mae_mm: r.y_mae_mm,
                yaw_mae_deg: r.yaw_mae_deg,
                z_mae_mm: r.z_mae_mm,
                rx_mae_deg: r.rx_mae_deg,
                ry_mae_deg: r.ry_mae_deg,
            };
            scores
                .entry(r.model_set)
                .or_default()
                .insert(r.object, score);
        }
        (scores, sensor)
    }

    #[test]
    fn the_committed_tables_are_what_their_scores_write() {
        for dir in ["results/table2", "results/table2-mirrored"] {
            let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join(dir);
            let out = tempfile::tempdir().unwrap();
            let (scores, sensor) = scores_of(&dir.join("table2.csv"));
            write_tables(out.path(), &scores, sensor.as_deref()).unwrap();
            for file in ["table2.csv", "table2.md"] {
                let ours = std::fs::read_to_string(out.path().join(file)).unwrap();
                let committed = std::fs::read_to_string(dir.join(file)).unwrap();
                assert_eq!(ours, committed, "{}", dir.join(file).display());
            }
        }
    }

    #[test]
    fn a_single_set_gets_a_column_per_learned_axis_and_no_shape_accuracy() {
        let score = ObjectScore {
            frames: 10,
            y_mae_mm: Some(0.25),
            z_mae_mm: Some(0.125),
            yaw_mae_deg: Some(3.5),
            ..ObjectScore::default()
        };
        let mut scores = Scores::new();
        scores
            .entry("Single".into())
            .or_default()
            .insert(ALL_FRAMES.into(), score);
        let out = tempfile::tempdir().unwrap();
        write_tables(out.path(), &scores, Some("drawn sensor 2")).unwrap();
        let md = std::fs::read_to_string(out.path().join("table2.md")).unwrap();
        assert!(
            md.starts_with("MAE on the held-out frames of the drawn sensor 2;"),
            "{md}"
        );
        assert!(
            md.contains("| shape acc. | Y MAE (mm) | Z MAE (mm) | yaw MAE (°) |\n| --- | --- | --- | --- | --- | --- | --- |\n| Single | all frames | 10 | — | 0.25 | 0.12 | 3.50 |"),
            "{md}"
        );
        let csv = std::fs::read_to_string(out.path().join("table2.csv")).unwrap();
        assert!(
            csv.ends_with("\nSingle,all frames,10,,,0.25,0.125,,,3.5,drawn sensor 2\n"),
            "{csv}"
        );
    }
}
