//! The paper's pre-grasp adjustment test (§V.B,
//! Fig. 12). Each object is placed under the palm at a random Table 1 pose and the scene's
//! strategy runs — touch, perceive, servo or tap, touch again — until the palm rests at the
//! grasp pose. The synthetic world's truth at every touch gives the error before and after
//! each adjustment (curved tops) and the width and centring errors (edged tops). Writes
//! `runs.csv`, `summary.json` and `pose-adjustment.png`.

use std::path::Path;

use anyhow::{Context, Result, bail};
use serde::{Deserialize, Serialize};
use tacpalm_core::wrap_deg;
use tacpalm_sim::objects::{Family, ObjectSpec};

use crate::experiments::load_strategy_scene;
use crate::experiments::stats::{mean_max, median};
use crate::experiments::trial_args::{TrialArgs, defaults_to};
use crate::output::{cell, write_lines, write_runs_and_summary};
use crate::plot::{ErrorSeries, adjustment_errors};
use crate::runner::{Outcome, RunReport};
use crate::scene::Scene;
use crate::sensor_choice::scene_sensor_name;
use crate::trials::{TrialStart, random_starts, run_parallel, run_placed};

/// Options of `experiment pose-adjustment`.
#[derive(Debug, Clone, clap::Args)]
#[command(
    mut_arg("scene", |a| defaults_to(a, "scenes/adjust_egg.ron")
        .help("Scene with `perception` and `strategy` to run each trial with (its object and start pose are replaced per run; its servo's `grasp_at_limit` is turned off, as a run that has not converged has not reached the grasp pose)")),
    mut_arg("runs", |a| defaults_to(a, "30").help("Runs per object")),
    mut_arg("seed", |a| a.help("Seed for the start poses and the sensor noise")),
    mut_arg("out", |a| defaults_to(a, "out/pose-adjustment")),
)]
pub struct PoseAdjustmentArgs {
    /// Scene, runs per object, seed and output folder.
    #[command(flatten)]
    pub trial: TrialArgs,
    /// Objects (`family-size`); default: the paper's egg and bottle rim (held-out ellipsoid 70,
    /// rims 60 and 80) and a 60 mm box.
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "ellipsoid-70,curved-edge-60,curved-edge-80,cuboid-60"
    )]
    pub objects: Vec<String>,
    /// Gap between the palm's start and first touch, mm.
    #[arg(long, default_value_t = 4.0)]
    pub gap: f64,
    /// Tap as the paper does: turn off the cross pass that finds a rim's centre (ours, on
    /// by default: `tapping: (cross_pass: …)` in the scene).
    #[arg(long)]
    pub paper_pass: bool,
}

/// One run (a row of `runs.csv`). Errors are the world's truth at each touch: the offset of
/// the top centre (mm; |Y| only for a lateral cylinder) and the long axis's yaw (°, mod 180)
/// for curved tops.
#[derive(Debug, Clone, Serialize)]
pub struct RunRow {
    /// `family-size`.
    pub object: String,
    /// Run index.
    pub run: usize,
    /// The start's feature pose, palm frame: X (mm), Y (mm), yaw (°).
    pub start: (f64, f64, f64),
    /// Whether the palm came to rest at the grasp pose.
    pub reached: bool,
    /// Why not, if it did not.
    pub failure: Option<String>,
    /// Perceived touches.
    pub touches: usize,
    /// Servo adjustments or taps.
    pub moves: u32,
    /// Time from first contact to rest at the grasp pose, s.
    pub time_s: Option<f64>,
    /// Offset error at each touch, mm (curved tops).
    pub offset_mm: Vec<f64>,
    /// Yaw error at each touch, degrees (curved tops with a yaw).
    pub yaw_deg: Vec<f64>,
    /// The measured width, mm (edged tops).
    pub width_mm: Option<f64>,
    /// |measured − true width|, mm (edged tops).
    pub width_error_mm: Option<f64>,
    /// Distance of the grasp pose from the middle between the edges, mm (edged tops).
    pub centring_error_mm: Option<f64>,
    /// Fingers' closing axis off the edge normal at the grasp pose, degrees (boxes).
    pub closing_error_deg: Option<f64>,
    /// Palm centre at the touches that saw the first and the opposite edge, in the object's
    /// body frame (mm) — the dots of Fig. 12b.
    pub edge_touches: Vec<(f64, f64)>,
    /// Deepest true indentation of the run, mm.
    pub max_indentation_mm: Option<f64>,
}

/// Per-object summary (`summary.json`).
#[derive(Debug, Clone, Serialize)]
pub struct ObjectSummary {
    /// `family-size`.
    pub object: String,
    /// Runs.
    pub runs: usize,
    /// Runs that reached the grasp pose.
    pub reached: usize,
    /// Median servo adjustments or taps over the runs that reached it.
    pub median_moves: Option<f64>,
    /// Median offset error at the first, second and third touch, mm (curved).
    pub median_offset_mm: Vec<f64>,
    /// Median yaw error at the first, second and third touch, degrees (curved with a yaw).
    pub median_yaw_deg: Vec<f64>,
    /// Mean and largest width error, mm (edged).
    pub width_error_mm: Option<(f64, f64)>,
    /// Mean and largest centring error, mm (edged).
    pub centring_error_mm: Option<(f64, f64)>,
    /// Median time to the grasp pose, s.
    pub median_time_s: Option<f64>,
    /// Deepest true indentation over every run, mm.
    pub max_indentation_mm: f64,
}

/// The experiment's summary (`summary.json`): one entry per object.
#[derive(Debug, Clone, Serialize)]
pub struct PoseAdjustmentSummary {
    /// The sensor the trials ran on (`nominal sensor`, `drawn sensor 2`).
    pub sensor: String,
    /// Per object, in the order of `--objects`.
    pub objects: Vec<ObjectSummary>,
}

/// Runs the experiment and writes its outputs.
pub fn pose_adjustment(args: &PoseAdjustmentArgs) -> Result<(Vec<RunRow>, PoseAdjustmentSummary)> {
    let trial = &args.trial;
    if trial.runs == 0 {
        bail!("--runs must be at least 1");
    }
    let mut scene = trial.prepare(load_strategy_scene(&trial.scene, "")?);
    if let Some(strategy) = scene.strategy.as_mut() {
        strategy.tapping.cross_pass &= !args.paper_pass;
        // The experiment measures whether the servo converges: a run that has not after its
        // last adjustment has not reached the grasp pose, whatever the scene says.
        strategy.servo.grasp_at_limit = false;
    }
    let specs: Vec<ObjectSpec> = args
        .objects
        .iter()
        .map(|name| ObjectSpec::from_name(name).with_context(|| format!("--objects: {name}")))
        .collect::<Result<_>>()?;
    let starts = random_starts(&specs, trial.runs, trial.seed);
    let origin = trial.scene.display().to_string();
    let rows = run_parallel(&starts, "pose adjustment", |start| {
        run_once(&scene, &origin, specs[start.object], start, args.gap)
    })?;
    let summary = PoseAdjustmentSummary {
        sensor: scene_sensor_name(&scene),
        objects: specs.iter().map(|s| summarise(&s.name(), &rows)).collect(),
    };
    write_outputs(&trial.out, &rows, &summary)?;
    Ok((rows, summary))
}

fn run_once(
    scene: &Scene,
    origin: &str,
    spec: ObjectSpec,
    start: &TrialStart,
    gap_mm: f64,
) -> Result<RunRow> {
    let (run, feature) = (start.run, start.feature);
    let (report, placed) = run_placed(
        scene,
        origin,
        spec,
        None,
        feature,
        (start.seed, start.session_s),
        gap_mm,
    )?;
    let mut row = RunRow {
        object: spec.name(),
        run,
        start: (feature.x, feature.y, feature.yaw_deg),
        reached: report.outcome == Outcome::AtGraspPose,
        failure: (report.outcome != Outcome::AtGraspPose)
            .then(|| format!("{:?}: {}", report.outcome, report.faults.join("; "))),
        touches: report.touches.len(),
        moves: report.grasp.map_or(0, |g| g.moves),
        time_s: report
            .grasp
            .zip(report.contact)
            .map(|(g, c)| g.time_s - c.time_s),
        offset_mm: Vec::new(),
        yaw_deg: Vec::new(),
        width_mm: report.grasp.and_then(|g| g.width_mm),
        width_error_mm: None,
        centring_error_mm: None,
        closing_error_deg: None,
        edge_touches: Vec::new(),
        max_indentation_mm: report.max_indentation_mm,
    };
    if spec.family.is_edged() {
        edged_errors(
            &mut row,
            &report,
            spec,
            placed.yaw_deg,
            (placed.x_mm, placed.y_mm),
        );
    } else {
        curved_errors(&mut row, &report, spec.family);
    }
    Ok(row)
}

/// Offset and yaw error at every touch.
fn curved_errors(row: &mut RunRow, report: &RunReport, family: Family) {
    for truth in report.touches.iter().filter_map(|t| t.true_feature) {
        row.offset_mm.push(match family {
            Family::LateralCylinder => truth.y.abs(),
            _ => truth.x.hypot(truth.y),
        });
        if family != Family::Hemisphere {
            row.yaw_deg.push(wrap_deg(truth.yaw_deg, 180.0).abs());
        }
    }
}

/// Width, centring and finger errors at the grasp pose, and where the edges were seen.
fn edged_errors(
    row: &mut RunRow,
    report: &RunReport,
    spec: ObjectSpec,
    object_yaw_deg: f64,
    centre: (f64, f64),
) {
    let Some(grasp) = report.grasp.filter(|_| row.reached) else {
        return;
    };
    row.width_error_mm = grasp.width_mm.map(|w| (w - spec.size_mm).abs());
    // The true distance to the nearest edge is half the width in the middle.
    row.centring_error_mm = grasp.true_feature.map(|f| (spec.size_mm / 2.0 - f.x).abs());
    if spec.family == Family::Cuboid {
        // Two fingers on the palm's ±y sides close along the palm's y axis.
        row.closing_error_deg = Some(wrap_deg(grasp.pose.yaw + 90.0 - object_yaw_deg, 180.0).abs());
    }
    // The touches that saw an edge, in the object's body frame: all but the last (the touch
    // at the grasp pose) whose estimate was not a flat top.
    let (s, c) = object_yaw_deg.to_radians().sin_cos();
    let seen = report.touches.len().saturating_sub(1);
    row.edge_touches = report.touches[..seen]
        .iter()
        .filter(|t| t.estimate.class.starts_with("edge") && !t.estimate.flat_top)
        .map(|t| {
            let (dx, dy) = (t.palm.x - centre.0, t.palm.y - centre.1);
            (c * dx + s * dy, -s * dx + c * dy)
        })
        .collect();
}

/// The error at touch `k` of a run; a run that stopped earlier keeps its last error.
fn at_touch(errors: &[f64], k: usize) -> Option<f64> {
    errors.get(k).or(errors.last()).copied()
}

fn summarise(object: &str, rows: &[RunRow]) -> ObjectSummary {
    let mine: Vec<&RunRow> = rows.iter().filter(|r| r.object == object).collect();
    let reached: Vec<&&RunRow> = mine.iter().filter(|r| r.reached).collect();
    let medians = |pick: fn(&RunRow) -> &Vec<f64>| -> Vec<f64> {
        (0..3)
            .filter_map(|k| median(mine.iter().filter_map(|r| at_touch(pick(r), k)).collect()))
            .collect()
    };
    let errors = |pick: fn(&RunRow) -> Option<f64>| -> Vec<f64> {
        reached.iter().filter_map(|r| pick(r)).collect()
    };
    ObjectSummary {
        object: object.to_string(),
        runs: mine.len(),
        reached: reached.len(),
        median_moves: median(reached.iter().map(|r| f64::from(r.moves)).collect()),
        median_offset_mm: medians(|r| &r.offset_mm),
        median_yaw_deg: medians(|r| &r.yaw_deg),
        width_error_mm: mean_max(&errors(|r| r.width_error_mm)),
        centring_error_mm: mean_max(&errors(|r| r.centring_error_mm)),
        median_time_s: median(errors(|r| r.time_s)),
        max_indentation_mm: mine
            .iter()
            .filter_map(|r| r.max_indentation_mm)
            .fold(f64::NEG_INFINITY, f64::max),
    }
}

/// A row of `runs.csv`: a [`RunRow`] flattened, lists space-separated in one cell.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct RunRecord {
    /// `family-size`.
    pub object: String,
    /// Run index.
    pub run: usize,
    /// The start's feature X, mm (palm frame).
    #[serde(serialize_with = "cell::fixed::<3, _>")]
    pub start_x_mm: f64,
    /// The start's feature Y, mm.
    #[serde(serialize_with = "cell::fixed::<3, _>")]
    pub start_y_mm: f64,
    /// The start's feature yaw, degrees.
    #[serde(serialize_with = "cell::fixed::<3, _>")]
    pub start_yaw_deg: f64,
    /// Whether the palm came to rest at the grasp pose.
    pub reached: bool,
    /// Perceived touches.
    pub touches: usize,
    /// Servo adjustments or taps.
    pub moves: u32,
    /// Time from first contact to rest at the grasp pose, s.
    #[serde(serialize_with = "cell::opt::<3, _>")]
    pub time_s: Option<f64>,
    /// Offset error at each touch, mm, space-separated.
    pub offset_mm: String,
    /// Yaw error at each touch, degrees, space-separated.
    pub yaw_deg: String,
    /// The measured width, mm.
    #[serde(serialize_with = "cell::opt::<3, _>")]
    pub width_mm: Option<f64>,
    /// |measured − true width|, mm.
    #[serde(serialize_with = "cell::opt::<3, _>")]
    pub width_error_mm: Option<f64>,
    /// Centring error at the grasp pose, mm.
    #[serde(serialize_with = "cell::opt::<3, _>")]
    pub centring_error_mm: Option<f64>,
    /// Closing axis off the edge normal, degrees.
    #[serde(serialize_with = "cell::opt::<3, _>")]
    pub closing_error_deg: Option<f64>,
    /// Edge touches in the object's frame, `u:v` (mm) space-separated.
    pub edge_touches_mm: String,
    /// Deepest true indentation of the run, mm.
    #[serde(serialize_with = "cell::opt::<3, _>")]
    pub max_indentation_mm: Option<f64>,
    /// Why the run did not reach the grasp pose; empty if it did.
    pub failure: String,
}

impl From<&RunRow> for RunRecord {
    fn from(r: &RunRow) -> Self {
        Self {
            object: r.object.clone(),
            run: r.run,
            start_x_mm: r.start.0,
            start_y_mm: r.start.1,
            start_yaw_deg: r.start.2,
            reached: r.reached,
            touches: r.touches,
            moves: r.moves,
            time_s: r.time_s,
            offset_mm: cell::list::<3>(&r.offset_mm),
            yaw_deg: cell::list::<3>(&r.yaw_deg),
            width_mm: r.width_mm,
            width_error_mm: r.width_error_mm,
            centring_error_mm: r.centring_error_mm,
            closing_error_deg: r.closing_error_deg,
            edge_touches_mm: r
                .edge_touches
                .iter()
                .map(|(u, v)| format!("{u:.1}:{v:.1}"))
                .collect::<Vec<_>>()
                .join(" "),
            max_indentation_mm: r.max_indentation_mm,
            failure: r.failure.clone().unwrap_or_default(),
        }
    }
}

fn write_outputs(out: &Path, rows: &[RunRow], summary: &PoseAdjustmentSummary) -> Result<()> {
    let records: Vec<RunRecord> = rows.iter().map(RunRecord::from).collect();
    write_runs_and_summary(out, &records, summary)?;
    let series: Vec<ErrorSeries> = rows
        .iter()
        .filter(|r| !r.offset_mm.is_empty())
        .map(|r| ErrorSeries {
            object: r.object.clone(),
            offset_mm: r.offset_mm.clone(),
            yaw_deg: r.yaw_deg.clone(),
        })
        .collect();
    let mut edges: Vec<(String, Vec<(f64, f64)>)> = Vec::new();
    for r in rows.iter().filter(|r| !r.edge_touches.is_empty()) {
        match edges.iter_mut().find(|(o, _)| *o == r.object) {
            Some((_, points)) => points.extend(&r.edge_touches),
            None => edges.push((r.object.clone(), r.edge_touches.clone())),
        }
    }
    adjustment_errors(&out.join("pose-adjustment.png"), &series, &edges)
}

impl std::fmt::Display for PoseAdjustmentSummary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let list = |v: &[f64], unit: &str| {
            v.iter()
                .map(|e| format!("{e:.2}"))
                .collect::<Vec<_>>()
                .join(" → ")
                + unit
        };
        write_lines(f, &self.objects, |f, s| {
            write!(
                f,
                "  {:<18} reached {:>2}/{:<2}  median moves {}",
                s.object,
                s.reached,
                s.runs,
                s.median_moves.map_or("—".into(), |m| format!("{m:.1}"))
            )?;
            if !s.median_offset_mm.is_empty() {
                write!(f, "  median offset {}", list(&s.median_offset_mm, " mm"))?;
            }
            if !s.median_yaw_deg.is_empty() {
                write!(f, "  yaw {}", list(&s.median_yaw_deg, "°"))?;
            }
            if let (Some(w), Some(c)) = (s.width_error_mm, s.centring_error_mm) {
                write!(
                    f,
                    "  width error mean {:.2} max {:.2} mm, centring mean {:.2} max {:.2} mm",
                    w.0, w.1, c.0, c.1
                )?;
            }
            write!(
                f,
                "  median time {}  deepest {:.2} mm",
                s.median_time_s.map_or("—".into(), |t| format!("{t:.1} s")),
                s.max_indentation_mm
            )
        })
    }
}
