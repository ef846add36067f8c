//! The paper's ablation (§V.D, Fig. 13). Four groups
//! grasp every held-out test object and a few everyday-like ones from the same random starts:
//!
//! 1. `random`: the palm is put down blind at the object's height ± 5 mm and the fingers
//!    close there (the palm is only a passive support);
//! 2. `contact`: light contact detection first, then grasp where the palm touched;
//! 3. `adjust`: contact, then the pose adjustment (servo or tapping), then grasp;
//! 4. `full`: as 3, with the loss-of-contact loop tightening the fingers during the hold;
//! 5. `max-pressure`, the control the loop must beat: as 3, but the fingers close at the
//!    gripper's cap from the start and no loop runs (blind squeezing, as hard as it can).
//!
//! A grasp succeeds when the object is still in the hand 5 s after the lift (the world's
//! truth decides; the strategy never sees it). Writes `runs.csv`, `summary.json`,
//! `grasp-stability.png` (success) and `grasp-stability-force.png` (peak force).

use std::path::Path;

use anyhow::{Context, Result, bail};
use serde::{Deserialize, Serialize};
use tacpalm_sim::hand::Grip;
use tacpalm_sim::objects::{ObjectSpec, Split};
use tacpalm_strategy::Approach;

use crate::experiments::objects::TrialObject;
use crate::experiments::stats::{max_of, median};
use crate::experiments::trial_args::{TrialArgs, defaults_to};
use crate::experiments::{load_grasp_scene, load_objects};
use crate::output::{cell, write_lines, write_runs_and_summary};
use crate::plot::{BarGroup, grouped_bars};
use crate::runner::{Outcome, RunReport};
use crate::scene::Scene;
use crate::sensor_choice::scene_sensor_name;
use crate::trials::{TrialStart, crossed, named_or_all, random_starts, run_placed};

/// Options of `experiment grasp-stability`.
#[derive(Debug, Clone, clap::Args)]
#[command(
    mut_arg("scene", |a| defaults_to(a, "scenes/grasp_stability.ron")
        .help("Scene with `perception`, `gripper` and `strategy.grasp` to run each trial with (its object, start pose and approach are replaced per trial)")),
    mut_arg("runs", |a| defaults_to(a, "30").help("Grasps per object and group")),
    mut_arg("seed", |a| a.help("Seed for the start poses, the random heights and the world's noise")),
    mut_arg("out", |a| defaults_to(a, "out/grasp-stability")),
)]
pub struct GraspStabilityArgs {
    /// Scene, grasps per object and group, seed and output folder.
    #[command(flatten)]
    pub trial: TrialArgs,
    /// Only these objects (`family-size` or an everyday name); default: every held-out test
    /// object and every everyday-like object.
    #[arg(long, value_delimiter = ',')]
    pub objects: Vec<String>,
    /// Only these groups (random, contact, adjust, full, max-pressure); default: all five.
    #[arg(long, value_delimiter = ',')]
    pub groups: Vec<String>,
    /// Gap between the palm's start and first touch in the touching groups, mm.
    #[arg(long, default_value_t = 4.0)]
    pub gap: f64,
}

/// The ablation's groups, in the paper's order.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Group {
    /// Blind grasp at a random height.
    Random,
    /// + light contact detection.
    Contact,
    /// + pose adjustment.
    Adjust,
    /// + loss-of-contact control.
    Full,
    /// The control: the adjustment, then the fingers closed at the cap, no loop.
    MaxPressure,
}

impl Group {
    /// All five: the paper's four in order, then the control.
    pub const ALL: [Group; 5] = [
        Group::Random,
        Group::Contact,
        Group::Adjust,
        Group::Full,
        Group::MaxPressure,
    ];

    /// The name on the command line and in the outputs.
    pub fn name(self) -> &'static str {
        match self {
            Group::Random => "random",
            Group::Contact => "contact",
            Group::Adjust => "adjust",
            Group::Full => "full",
            Group::MaxPressure => "max-pressure",
        }
    }

    fn from_name(name: &str) -> Result<Self> {
        Self::ALL
            .into_iter()
            .find(|g| g.name() == name)
            .with_context(|| {
                format!("unknown group `{name}`: use random, contact, adjust, full, max-pressure")
            })
    }

    /// `scene` set up for this group.
    pub fn configure(self, scene: &Scene) -> Scene {
        let mut scene = scene.clone();
        let cap_kpa = scene.gripper.as_ref().map(|g| g.max_kpa);
        if let Some(strategy) = scene.strategy.as_mut() {
            strategy.approach = match self {
                Group::Random => Approach::Blind,
                Group::Contact => Approach::Touch,
                Group::Adjust | Group::Full | Group::MaxPressure => Approach::Adjust,
            };
            if let Some(grasp) = strategy.grasp.as_mut() {
                grasp.loss_control = self == Group::Full;
                if let (Group::MaxPressure, Some(cap)) = (self, cap_kpa) {
                    grasp.pressure_kpa = cap;
                }
            }
        }
        // The blind group neither lowers onto the object nor declares contacts.
        scene.contact.descend = self != Group::Random;
        scene.contact.detect = self != Group::Random;
        // Its palm starts pressed into the object, so its first frame cannot show the free
        // skin that the worn-skin check counts pins on.
        if self == Group::Random {
            scene.sensor.health.min_pins = None;
        }
        scene
    }
}

/// How deep a held object may be pulled into the palm before the grasp counts as past the
/// palm's 4 mm rule, mm.
pub const HOLD_RULE_MM: f64 = 4.0;

/// One grasp (a row of `runs.csv`).
#[derive(Debug, Clone, Serialize)]
pub struct GraspRow {
    /// The group.
    pub group: Group,
    /// Object name.
    pub object: String,
    /// `curved` or `edged`.
    pub class: &'static str,
    /// Mass, g.
    pub mass_g: f64,
    /// Run index.
    pub run: usize,
    /// The object's feature pose at the start, palm frame: X, Y (mm), yaw (°).
    pub start: (f64, f64, f64),
    /// Blind start depth of the random group (negative: above the top), mm.
    pub blind_depth_mm: Option<f64>,
    /// The object was still in the hand at the end of the hold.
    pub success: bool,
    /// What went wrong, if it failed.
    pub failure: Option<String>,
    /// The strategy refused the object before the grasp (the reason is `failure`): not a
    /// drop.
    pub refused: bool,
    /// Time from first contact to the lift, s (touching groups).
    pub contact_to_grasp_s: Option<f64>,
    /// Tightening steps of the hold loop.
    pub tightens: u32,
    /// The fingers' estimated pressure at the end, kPa.
    pub pressure_kpa: f64,
    /// Largest sum of the fingers' normal forces on the object, N (the world's truth).
    pub peak_force_n: Option<f64>,
    /// Deepest true indentation with the object on its support (the palm pressed onto it),
    /// mm.
    pub max_indentation_mm: Option<f64>,
    /// Deepest the fingers pulled the held object into the palm, mm.
    pub max_held_indentation_mm: Option<f64>,
}

/// Success rate per object and group (`summary.json`).
#[derive(Debug, Clone, Serialize)]
pub struct GroupSummary {
    /// The group.
    pub group: Group,
    /// Object name, or `all`.
    pub object: String,
    /// Grasps.
    pub runs: usize,
    /// Successful grasps.
    pub successes: usize,
    /// Grasps the strategy refused before closing (counted in `runs`, not in `successes`).
    pub refused: usize,
    /// successes / runs.
    pub rate: f64,
    /// Median time from contact to the lift, s.
    pub median_contact_to_grasp_s: Option<f64>,
    /// Median of the fingers' estimated pressure at the end, kPa.
    pub median_pressure_kpa: Option<f64>,
    /// Median of the peak normal force on the object, N.
    pub median_peak_force_n: Option<f64>,
    /// Median of the hold loop's tightening steps.
    pub median_tightens: Option<f64>,
    /// Deepest true indentation over the runs with the object on its support, mm.
    pub max_indentation_mm: Option<f64>,
    /// Deepest the fingers pulled a held object into the palm over the runs, mm.
    pub max_held_indentation_mm: Option<f64>,
    /// Grasps whose fingers pulled the held object deeper than the 4 mm rule into the palm.
    pub held_past_rule: usize,
}

/// The experiment's summary (`summary.json`): per group, each object, each class and `all`.
#[derive(Debug, Clone, Serialize)]
pub struct GraspStabilitySummary {
    /// The sensor the trials ran on (`nominal sensor`, `drawn sensor 2`).
    pub sensor: String,
    /// Per group and object (or class, or `all`).
    pub groups: Vec<GroupSummary>,
}

/// Runs the experiment and writes its outputs.
pub fn grasp_stability(
    args: &GraspStabilityArgs,
) -> Result<(Vec<GraspRow>, GraspStabilitySummary)> {
    let trial = &args.trial;
    if trial.runs == 0 {
        bail!("--runs must be at least 1");
    }
    let scene = trial.prepare(load_grasp_scene(&trial.scene)?);
    let objects = pick_objects(&args.objects)?;
    let groups = named_or_all(&args.groups, &Group::ALL, Group::from_name)?;
    let specs: Vec<ObjectSpec> = objects.iter().map(|o| o.spec).collect();
    let starts = random_starts(&specs, trial.runs, trial.seed);
    let trials = crossed(&groups, &starts);
    let origin = trial.scene.display().to_string();
    let rows = crate::trials::run_parallel(&trials, "grasp stability", |&(group, start)| {
        grasp_once(
            &scene,
            &origin,
            group,
            &objects[start.object],
            start,
            args.gap,
        )
    })?;
    let summary = GraspStabilitySummary {
        sensor: scene_sensor_name(&scene),
        groups: summarise(&rows, &groups, &objects),
    };
    write_outputs(&trial.out, &rows, &summary)?;
    Ok((rows, summary))
}

/// The objects to grasp: the named ones, or all held-out and everyday-like ones.
pub fn pick_objects(names: &[String]) -> Result<Vec<TrialObject>> {
    let mut all: Vec<TrialObject> = load_objects(None)?
        .split(Split::Test)
        .into_iter()
        .map(TrialObject::printed)
        .collect();
    all.extend(TrialObject::everyday());
    if names.is_empty() {
        return Ok(all);
    }
    names.iter().map(|n| TrialObject::named(n, &all)).collect()
}

/// The random group's blind palm depth for `start`: the object's top ± 5 mm (negative: above
/// it), never deeper than `deepest_mm`; `None` for the touching groups. The experiments pass
/// the depth the touching groups press to ([`press_depth_mm`]), so a blind grasp keeps the
/// same headroom below the 4 mm rule for what the closing fingers add.
pub fn blind_depth_mm(group: Group, start: &TrialStart, deepest_mm: f64) -> Option<f64> {
    (group == Group::Random).then(|| {
        let mut rng = tacpalm_sim::rng::SimRng::new(start.seed ^ 0x5eed);
        rng.uniform(-5.0, 5.0).min(deepest_mm)
    })
}

/// How deep the touching groups of `scene` press, mm: the touch-then-press target, or the
/// indentation limit for the paper's single threshold (whose depth the threshold sets).
pub fn press_depth_mm(scene: &Scene) -> f64 {
    let c = &scene.contact;
    c.touch
        .as_ref()
        .map_or(c.max_indentation_mm, |t| t.target_depth_mm)
        .min(c.max_indentation_mm)
}

/// One grasp of `object` by `group` from `start`.
fn grasp_once(
    scene: &Scene,
    origin: &str,
    group: Group,
    object: &TrialObject,
    start: &TrialStart,
    gap_mm: f64,
) -> Result<GraspRow> {
    let scene = group.configure(scene);
    let blind_depth_mm = blind_depth_mm(group, start, press_depth_mm(&scene));
    let gap = blind_depth_mm.map_or(gap_mm, |d| -d);
    let (report, _) = run_placed(
        &scene,
        origin,
        object.spec,
        Some(object.mass_g),
        start.feature,
        (start.seed, start.session_s),
        gap,
    )?;
    let (success, failure) = judge(&report);
    let f = start.feature;
    Ok(GraspRow {
        group,
        object: object.name.clone(),
        class: if object.spec.family.is_edged() {
            "edged"
        } else {
            "curved"
        },
        mass_g: object.mass_g,
        run: start.run,
        start: (f.x, f.y, f.yaw_deg),
        blind_depth_mm,
        success,
        failure,
        refused: report.outcome == Outcome::Refused,
        // The blind group makes no contact of its own (SSIM may cross the threshold at its
        // first frame, pressed in from the start): no time from contact.
        contact_to_grasp_s: report
            .hold
            .as_ref()
            .and_then(|h| h.lift_s)
            .zip(report.contact.filter(|_| group != Group::Random))
            .map(|(lift, c)| lift - c.time_s),
        tightens: report.hold.as_ref().map_or(0, |h| h.tightens),
        pressure_kpa: report.hold.as_ref().map_or(0.0, |h| h.pressure_kpa),
        peak_force_n: report.hold.as_ref().and_then(|h| h.peak_normal_force_n),
        max_indentation_mm: report.max_indentation_mm,
        max_held_indentation_mm: report
            .hold
            .as_ref()
            .and_then(|h| h.max_carried_indentation_mm),
    })
}

/// Success: the strategy finished the hold and the object is still carried.
fn judge(report: &RunReport) -> (bool, Option<String>) {
    let grip = report.hold.as_ref().and_then(|h| h.grip);
    match (report.outcome, grip) {
        (Outcome::Grasped, Some(Grip::Carried(_))) => (true, None),
        (Outcome::Grasped, Some(Grip::Fallen { cause, time_s })) => {
            let lift = report.hold.as_ref().and_then(|h| h.lift_s).unwrap_or(0.0);
            (
                false,
                Some(format!(
                    "fell {:.2} s after the lift ({cause:?})",
                    time_s - lift
                )),
            )
        }
        (Outcome::Grasped, _) => (
            false,
            Some("not lifted: the fingers did not hold it".into()),
        ),
        (Outcome::Refused, _) => (false, Some(report.faults.join("; "))),
        (outcome, _) => (
            false,
            Some(format!("{outcome:?}: {}", report.faults.join("; "))),
        ),
    }
}

/// A row of a grasp experiment: which group and object it belongs to.
pub trait TrialRow {
    /// Its group.
    fn group(&self) -> Group;
    /// Its object's name.
    fn object(&self) -> &str;
}

impl TrialRow for GraspRow {
    fn group(&self) -> Group {
        self.group
    }
    fn object(&self) -> &str {
        &self.object
    }
}

/// A named subset of rows: its name in the summaries and the test for membership.
pub type Subset<'n, R> = (&'n str, fn(&R) -> bool);

/// `summary` of the rows of each group: per object, per named subset (`subsets`), then `all`.
pub fn per_group<'a, R: TrialRow, S>(
    rows: &'a [R],
    groups: &[Group],
    objects: &[TrialObject],
    subsets: &[Subset<R>],
    summary: impl Fn(Group, &str, Vec<&'a R>) -> S,
) -> Vec<S> {
    let mut out = Vec::new();
    for &g in groups {
        let mine = || rows.iter().filter(move |r| r.group() == g);
        for o in objects {
            out.push(summary(
                g,
                &o.name,
                mine().filter(|r| r.object() == o.name).collect(),
            ));
        }
        for &(name, keep) in subsets {
            out.push(summary(g, name, mine().filter(|r| keep(r)).collect()));
        }
        out.push(summary(g, "all", mine().collect()));
    }
    out
}

fn summarise(rows: &[GraspRow], groups: &[Group], objects: &[TrialObject]) -> Vec<GroupSummary> {
    let classes: [Subset<GraspRow>; 2] = [
        ("curved", |r| r.class == "curved"),
        ("edged", |r| r.class == "edged"),
    ];
    per_group(rows, groups, objects, &classes, |group, object, mine| {
        let successes = mine.iter().filter(|r| r.success).count();
        GroupSummary {
            group,
            object: object.to_string(),
            runs: mine.len(),
            successes,
            refused: mine.iter().filter(|r| r.refused).count(),
            rate: successes as f64 / mine.len().max(1) as f64,
            median_contact_to_grasp_s: median(
                mine.iter().filter_map(|r| r.contact_to_grasp_s).collect(),
            ),
            median_pressure_kpa: median(mine.iter().map(|r| r.pressure_kpa).collect()),
            median_peak_force_n: median(mine.iter().filter_map(|r| r.peak_force_n).collect()),
            median_tightens: median(mine.iter().map(|r| f64::from(r.tightens)).collect()),
            max_indentation_mm: max_of(mine.iter().map(|r| r.max_indentation_mm)),
            max_held_indentation_mm: max_of(mine.iter().map(|r| r.max_held_indentation_mm)),
            held_past_rule: mine
                .iter()
                .filter(|r| r.max_held_indentation_mm.is_some_and(|d| d > HOLD_RULE_MM))
                .count(),
        }
    })
}

/// A row of `runs.csv`: a [`GraspRow`] flattened.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct GraspRecord {
    /// The group.
    pub group: Group,
    /// Object name.
    pub object: String,
    /// `curved` or `edged`.
    pub class: String,
    /// Mass, g.
    #[serde(serialize_with = "cell::fixed::<1, _>")]
    pub mass_g: f64,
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
    /// Blind start depth of the random group, mm.
    #[serde(serialize_with = "cell::opt::<3, _>")]
    pub blind_depth_mm: Option<f64>,
    /// Still in the hand at the end of the hold.
    pub success: bool,
    /// Refused by the strategy before the grasp (absent in files written before grip reach).
    #[serde(default)]
    pub refused: bool,
    /// Time from first contact to the lift, s.
    #[serde(serialize_with = "cell::opt::<3, _>")]
    pub contact_to_grasp_s: Option<f64>,
    /// Tightening steps of the hold loop.
    pub tightens: u32,
    /// The fingers' estimated pressure at the end, kPa.
    #[serde(serialize_with = "cell::fixed::<2, _>")]
    pub pressure_kpa: f64,
    /// Peak normal force of the fingers on the object, N.
    #[serde(serialize_with = "cell::opt::<3, _>")]
    pub peak_force_n: Option<f64>,
    /// Deepest true indentation with the object on its support, mm.
    #[serde(serialize_with = "cell::opt::<3, _>")]
    pub max_indentation_mm: Option<f64>,
    /// Deepest the fingers pulled the held object into the palm, mm.
    #[serde(serialize_with = "cell::opt::<3, _>")]
    pub max_held_indentation_mm: Option<f64>,
    /// What went wrong; empty on success.
    pub failure: String,
}

impl From<&GraspRow> for GraspRecord {
    fn from(r: &GraspRow) -> Self {
        Self {
            group: r.group,
            object: r.object.clone(),
            class: r.class.to_string(),
            mass_g: r.mass_g,
            run: r.run,
            start_x_mm: r.start.0,
            start_y_mm: r.start.1,
            start_yaw_deg: r.start.2,
            blind_depth_mm: r.blind_depth_mm,
            success: r.success,
            refused: r.refused,
            contact_to_grasp_s: r.contact_to_grasp_s,
            tightens: r.tightens,
            pressure_kpa: r.pressure_kpa,
            peak_force_n: r.peak_force_n,
            max_indentation_mm: r.max_indentation_mm,
            max_held_indentation_mm: r.max_held_indentation_mm,
            failure: r.failure.clone().unwrap_or_default(),
        }
    }
}

fn write_outputs(out: &Path, rows: &[GraspRow], summary: &GraspStabilitySummary) -> Result<()> {
    let records: Vec<GraspRecord> = rows.iter().map(GraspRecord::from).collect();
    write_runs_and_summary(out, &records, summary)?;
    let summaries = &summary.groups;
    let bars = BarGroup::collect(
        summaries
            .iter()
            .map(|s| (s.object.clone(), s.group.name().to_string(), 100.0 * s.rate)),
    );
    grouped_bars(
        &out.join("grasp-stability.png"),
        "grasp success per object and group (%)",
        "success (%)",
        &bars,
    )?;
    let forces = BarGroup::collect(summaries.iter().map(|s| {
        let force = s.median_peak_force_n.unwrap_or(0.0);
        (s.object.clone(), s.group.name().to_string(), force)
    }));
    grouped_bars(
        &out.join("grasp-stability-force.png"),
        "median peak normal force of the fingers on the object (N)",
        "force (N)",
        &forces,
    )
}

/// The deepest indentation of a summary, or `—` when none was measured.
pub fn deepest(max_indentation_mm: Option<f64>) -> String {
    max_indentation_mm.map_or("—".into(), |d| format!("{d:.2} mm"))
}

impl std::fmt::Display for GraspStabilitySummary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write_lines(
            f,
            self.groups.iter().filter(|s| s.object == "all"),
            |f, s| {
                let or_dash = |v: Option<f64>, unit: &str| {
                    v.map_or("—".into(), |v| format!("{v:.1} {unit}"))
                };
                write!(
                    f,
                    "  {:<12} {:>4}/{:<4} = {:5.1} %, refused {}  (median end pressure {}, peak force {}; deepest press {}, held past 4 mm {})",
                    s.group.name(),
                    s.successes,
                    s.runs,
                    100.0 * s.rate,
                    s.refused,
                    or_dash(s.median_pressure_kpa, "kPa"),
                    or_dash(s.median_peak_force_n, "N"),
                    deepest(s.max_indentation_mm),
                    s.held_past_rule
                )
            },
        )
    }
}

#[cfg(test)]
mod tests;
