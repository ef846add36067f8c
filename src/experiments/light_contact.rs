//! The paper's light-contact test (§V.C.1). Each *test*
//! object is placed under the palm at a random Table 1 pose; the palm starts a random gap above
//! it, captures its reference, descends, and stops when SSIM falls below the calibrated
//! threshold. The true indentation at the moment of detection is read from the synthetic
//! world. A descent whose SSIM never crosses the threshold is stopped by the first-touch
//! guard within the indentation limit (a fault, counted as `guard_stops`, never as a
//! detection). Writes `trials.csv`, `summary.json` and `depths.png`.

use std::path::{Path, PathBuf};

use anyhow::{Result, bail};
use serde::{Deserialize, Serialize};
use tacpalm_sim::objects::{ObjectSpec, Pose2, Split};
use tacpalm_sim::rng::SimRng;

use crate::experiments::trial_args::{TrialArgs, defaults_to};
use crate::experiments::{load_objects, load_sim_scene};
use crate::output::{cell, write_csv, write_json};
use crate::plot::depth_histogram;
use crate::runner::Outcome;
use crate::scene::Scene;
use crate::sensor_choice::scene_sensor_name;
use crate::trials::TRIAL_SPACING_S;
use crate::trials::{random_feature, run_parallel, run_placed};

/// The paper's ideal range of contact depth, mm.
pub const IDEAL_DEPTH_MM: (f64, f64) = (2.0, 4.0);

/// What the contact plugin's first-touch guard says when it stops a descent.
const GUARD_FAULT_MARK: &str = "past first touch without SSIM crossing";

/// Options of `experiment light-contact`.
#[derive(Debug, Clone, clap::Args)]
#[command(
    mut_arg("scene", |a| defaults_to(a, "scenes/default.ron")),
    mut_arg("runs", |a| defaults_to(a, "20")
        .long("trials")
        .value_name("TRIALS")
        .help("Trials per test object")),
    mut_arg("seed", |a| a.help("Seed for poses, gaps and sensor noise")),
    mut_arg("out", |a| defaults_to(a, "out/light-contact")),
)]
pub struct LightContactArgs {
    /// Scene, trials per test object (`--trials`), seed and output folder.
    #[command(flatten)]
    pub trial: TrialArgs,
    /// Objects file (RON); its test objects are used. Default: the paper's set.
    #[arg(long)]
    pub objects: Option<PathBuf>,
    /// Smallest and largest start gap above the object, mm.
    #[arg(long, num_args = 2, default_values_t = [3.0, 10.0])]
    pub gap: Vec<f64>,
    /// Range of the edge distance X for edged objects, mm. The default keeps the palm centre
    /// over the object's top ("the contact surface within the perceptual field"); -12 12 is
    /// the full Table 1 range, where the palm may hang mostly off the object.
    #[arg(long, num_args = 2, default_values_t = [0.0, 12.0], allow_hyphen_values = true)]
    pub edge_x: Vec<f64>,
}

/// One trial's result (a row of `trials.csv`).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct TrialRow {
    /// `family-size`.
    pub object: String,
    /// Trial number within the object.
    pub trial: usize,
    /// Relative feature pose X, mm (palm frame).
    #[serde(serialize_with = "cell::fixed::<3, _>")]
    pub x_mm: f64,
    /// Relative feature pose Y, mm.
    #[serde(serialize_with = "cell::fixed::<3, _>")]
    pub y_mm: f64,
    /// Relative yaw, degrees.
    #[serde(serialize_with = "cell::fixed::<2, _>")]
    pub yaw_deg: f64,
    /// Start gap between skin and object, mm.
    #[serde(serialize_with = "cell::fixed::<3, _>")]
    pub start_gap_mm: f64,
    /// Whether contact was declared.
    pub detected: bool,
    /// Whether the first-touch guard stopped the descent at the indentation limit, SSIM never
    /// having crossed the contact threshold.
    pub guard_stopped: bool,
    /// SSIM at detection.
    #[serde(serialize_with = "cell::opt::<4, _>")]
    pub ssim: Option<f64>,
    /// True indentation of the triggering frame, mm (negative would be a false detection).
    #[serde(serialize_with = "cell::opt::<4, _>")]
    pub depth_at_detection_mm: Option<f64>,
    /// True indentation where the palm came to rest after the stop, mm: the contact depth.
    /// For the paper's method it equals the depth at detection; touch-then-press presses on.
    #[serde(serialize_with = "cell::opt::<4, _>")]
    pub rest_depth_mm: Option<f64>,
    /// Deepest true indentation over the whole trial, mm.
    #[serde(serialize_with = "cell::opt::<4, _>")]
    pub max_depth_mm: Option<f64>,
    /// Time from start to detection, s.
    #[serde(serialize_with = "cell::opt::<4, _>")]
    pub time_s: Option<f64>,
}

/// Per-object statistics.
#[derive(Debug, Clone, Serialize)]
pub struct ObjectSummary {
    /// `family-size`.
    pub object: String,
    /// Trials run.
    pub trials: usize,
    /// Trials with a detection.
    pub detected: usize,
    /// Trials the first-touch guard stopped without a detection.
    pub guard_stops: usize,
    /// Mean contact (rest) depth, mm.
    pub mean_depth_mm: f64,
    /// Shallowest, mm.
    pub min_depth_mm: f64,
    /// Deepest, mm.
    pub max_depth_mm: f64,
}

/// The experiment's summary (`summary.json`).
#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    /// The sensor the trials ran on (`nominal sensor`, `drawn sensor 2`).
    pub sensor: String,
    /// Threshold used.
    pub threshold: f64,
    /// Scene file.
    pub scene: String,
    /// Seed.
    pub seed: u64,
    /// Trials run.
    pub trials: usize,
    /// Trials with a detection.
    pub detected: usize,
    /// Detections whose true depth was ≤ 0 (no touch yet).
    pub false_detections: usize,
    /// Descents the first-touch guard stopped at the indentation limit without a detection.
    pub guard_stops: usize,
    /// Mean true depth at the moment of detection, mm.
    pub mean_detection_depth_mm: f64,
    /// Contacts whose rest depth lies in the ideal 2–4 mm.
    pub within_ideal: usize,
    /// Mean contact (rest) depth, mm.
    pub mean_depth_mm: f64,
    /// Shallowest contact depth, mm.
    pub min_depth_mm: f64,
    /// Deepest contact depth, mm.
    pub max_depth_mm: f64,
    /// Deepest indentation of any frame of any trial, mm (the 4 mm rule).
    pub max_indentation_mm: f64,
    /// Per object.
    pub per_object: Vec<ObjectSummary>,
    /// The paper's figures for comparison.
    pub paper: PaperFigures,
}

/// The paper's light-contact result.
#[derive(Debug, Clone, Serialize)]
pub struct PaperFigures {
    /// Mean contact depth, mm.
    pub mean_depth_mm: f64,
    /// Every depth lay in this range, mm.
    pub depth_range_mm: (f64, f64),
    /// SSIM threshold used.
    pub threshold: f64,
}

struct TrialPlan {
    spec: ObjectSpec,
    trial: usize,
    feature: Pose2,
    gap_mm: f64,
    seed: u64,
    /// How far into the sensor's session the trial starts, s.
    session_s: f64,
}

/// Runs the experiment and writes its files; returns the rows and the summary.
pub fn light_contact(args: &LightContactArgs) -> Result<(Vec<TrialRow>, Summary)> {
    let (scene, _) = load_sim_scene(&args.trial.scene)?;
    let scene = args.trial.prepare(scene);
    let origin = args.trial.scene.display().to_string();
    let threshold = scene.contact_config(&origin)?.threshold.get();
    let objects = load_objects(args.objects.as_deref())?.split(Split::Test);
    if objects.is_empty() || args.trial.runs == 0 {
        bail!(
            "nothing to run: the objects file has no test objects (split: Test) or --trials is 0"
        );
    }
    let (gap_lo, gap_hi) = (args.gap[0], args.gap[1]);
    if !(gap_lo > 0.0 && gap_hi >= gap_lo) {
        bail!("--gap takes two increasing positive distances in mm, e.g. --gap 3 10");
    }

    let edge_x = (args.edge_x[0], args.edge_x[1]);
    if !(edge_x.0 <= edge_x.1 && edge_x.0 >= -12.0 && edge_x.1 <= 12.0) {
        bail!("--edge-x takes two increasing distances within [-12, 12] mm");
    }
    let mut rng = SimRng::new(args.trial.seed);
    let plans: Vec<TrialPlan> = objects
        .iter()
        .flat_map(|spec| (0..args.trial.runs).map(move |trial| (spec, trial)))
        .enumerate()
        .map(|(k, (spec, trial))| TrialPlan {
            spec: *spec,
            trial,
            feature: trial_feature(spec, edge_x, &mut rng),
            gap_mm: rng.uniform(gap_lo, gap_hi),
            seed: rng.next_u64(),
            session_s: k as f64 * TRIAL_SPACING_S,
        })
        .collect();

    let rows = run_parallel(&plans, "light-contact trials", |plan| {
        run_trial(&scene, &origin, plan)
    })?;

    let mut summary = summarise(&rows, threshold, &origin, args.trial.seed);
    summary.sensor = scene_sensor_name(&scene);
    write_outputs(&args.trial.out, &rows, &summary)?;
    Ok((rows, summary))
}

/// A Table 1 pose, with the edge distance of edged objects drawn from `edge_x` instead.
fn trial_feature(spec: &ObjectSpec, edge_x: (f64, f64), rng: &mut SimRng) -> Pose2 {
    let mut feature = random_feature(spec, rng);
    if spec.family.is_edged() {
        feature.x = rng.uniform(edge_x.0, edge_x.1);
    }
    feature
}

fn run_trial(scene: &Scene, origin: &str, plan: &TrialPlan) -> Result<TrialRow> {
    let (report, _) = run_placed(
        scene,
        origin,
        plan.spec,
        None,
        plan.feature,
        (plan.seed, plan.session_s),
        plan.gap_mm,
    )?;
    let contact = report
        .contact
        .filter(|_| report.outcome == Outcome::Contact);
    Ok(TrialRow {
        object: plan.spec.name(),
        trial: plan.trial,
        x_mm: plan.feature.x,
        y_mm: plan.feature.y,
        yaw_deg: plan.feature.yaw_deg,
        start_gap_mm: plan.gap_mm,
        detected: contact.is_some(),
        guard_stopped: report.faults.iter().any(|f| f.contains(GUARD_FAULT_MARK)),
        ssim: contact.map(|c| c.ssim),
        depth_at_detection_mm: contact.and_then(|c| c.true_indentation_mm),
        rest_depth_mm: contact.and(report.final_indentation_mm),
        max_depth_mm: report.max_indentation_mm,
        time_s: contact.map(|c| c.time_s),
    })
}

fn summarise(rows: &[TrialRow], threshold: f64, scene: &str, seed: u64) -> Summary {
    let depths =
        |rows: &[&TrialRow]| -> Vec<f64> { rows.iter().filter_map(|r| r.rest_depth_mm).collect() };
    // Mean, min, max; none of them (NaN, ±inf: `null` in the JSON) without any depth.
    let stats = |d: &[f64]| {
        let n = d.len() as f64;
        (
            if d.is_empty() {
                f64::NAN
            } else {
                d.iter().sum::<f64>() / n
            },
            d.iter().copied().fold(f64::INFINITY, f64::min),
            d.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        )
    };
    let mut names: Vec<String> = rows.iter().map(|r| r.object.clone()).collect();
    names.dedup();
    let per_object = names
        .iter()
        .map(|name| {
            let mine: Vec<&TrialRow> = rows.iter().filter(|r| &r.object == name).collect();
            let d = depths(&mine);
            let (mean, min, max) = stats(&d);
            ObjectSummary {
                object: name.clone(),
                trials: mine.len(),
                detected: mine.iter().filter(|r| r.detected).count(),
                guard_stops: mine.iter().filter(|r| r.guard_stopped).count(),
                mean_depth_mm: mean,
                min_depth_mm: min,
                max_depth_mm: max,
            }
        })
        .collect();
    let all: Vec<&TrialRow> = rows.iter().collect();
    let d = depths(&all);
    let (mean, min, max) = stats(&d);
    Summary {
        sensor: String::new(),
        threshold,
        scene: scene.to_string(),
        seed,
        trials: rows.len(),
        detected: rows.iter().filter(|r| r.detected).count(),
        false_detections: rows
            .iter()
            .filter_map(|r| r.depth_at_detection_mm)
            .filter(|&x| x <= 0.0)
            .count(),
        guard_stops: rows.iter().filter(|r| r.guard_stopped).count(),
        mean_detection_depth_mm: stats(
            &rows
                .iter()
                .filter_map(|r| r.depth_at_detection_mm)
                .collect::<Vec<_>>(),
        )
        .0,
        within_ideal: d
            .iter()
            .filter(|&&x| (IDEAL_DEPTH_MM.0..=IDEAL_DEPTH_MM.1).contains(&x))
            .count(),
        mean_depth_mm: mean,
        min_depth_mm: min,
        max_depth_mm: max,
        max_indentation_mm: rows
            .iter()
            .filter_map(|r| r.max_depth_mm)
            .fold(f64::NEG_INFINITY, f64::max),
        per_object,
        paper: PaperFigures {
            mean_depth_mm: 2.9,
            depth_range_mm: IDEAL_DEPTH_MM,
            threshold: 0.6,
        },
    }
}

fn write_outputs(out: &Path, rows: &[TrialRow], summary: &Summary) -> Result<()> {
    write_csv(&out.join("trials.csv"), rows)?;
    write_json(&out.join("summary.json"), summary)?;
    let depths: Vec<f64> = rows.iter().filter_map(|r| r.rest_depth_mm).collect();
    depth_histogram(
        &out.join("depths.png"),
        &depths,
        rows.len(),
        IDEAL_DEPTH_MM,
        summary.mean_depth_mm,
    )?;
    Ok(())
}

impl std::fmt::Display for Summary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(
            f,
            "light contact, threshold {:.4}, {} trials:",
            self.threshold, self.trials
        )?;
        for o in &self.per_object {
            writeln!(
                f,
                "  {:<22} detected {:>2}/{:<2}  contact depth mean {:.2} mm  range {:.2}–{:.2} mm",
                o.object, o.detected, o.trials, o.mean_depth_mm, o.min_depth_mm, o.max_depth_mm
            )?;
        }
        write!(
            f,
            "  all: detected {}/{}, false detections {}, mean depth at detection {:.2} mm; contact depth within {}–{} mm {}/{}, mean {:.2} mm (paper 2.9); deepest indentation {:.2} mm",
            self.detected,
            self.trials,
            self.false_detections,
            self.mean_detection_depth_mm,
            IDEAL_DEPTH_MM.0,
            IDEAL_DEPTH_MM.1,
            self.within_ideal,
            self.detected,
            self.mean_depth_mm,
            self.max_indentation_mm
        )
    }
}
