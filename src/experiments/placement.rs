//! The paper's placement test (§V.E, Fig. 14). Each object
//! stands on a fixture's square peg (7 mm, in an 8 mm slot in its base); the hand grasps it,
//! lifts, carries it by the known offset to a second fixture, sets it down and lets go. It is
//! placed when the peg fits the slot at the pose it ends in — any shift or turn in the hand
//! during the grasp, lift or carry shows there. Two groups from the same random starts:
//! `random` (blind grasp) and `full` (the whole strategy). As in the paper, the random
//! group's rate counts only the trials whose grasp held. Writes `runs.csv`, `summary.json`
//! and `placement.png`.

use std::path::Path;

use anyhow::{Context, Result, bail};
use serde::{Deserialize, Serialize};
use tacpalm_core::wrap_deg;
use tacpalm_sim::PlacedObject;
use tacpalm_sim::hand::Grip;

use crate::experiments::grasp_stability::{
    Group, TrialRow, blind_depth_mm, deepest, per_group, pick_objects, press_depth_mm,
};
use crate::experiments::load_grasp_scene;
use crate::experiments::objects::TrialObject;
use crate::experiments::stats::max_of;
use crate::experiments::trial_args::{TrialArgs, defaults_to};
use crate::output::{cell, write_lines, write_runs_and_summary};
use crate::plot::{BarGroup, grouped_bars};
use crate::runner::Outcome;
use crate::scene::Scene;
use crate::sensor_choice::scene_sensor_name;
use crate::trials::{TrialStart, crossed, random_starts, run_parallel, run_placed};

/// Side of the fixture's square peg, mm (paper: 7).
pub const PEG_MM: f64 = 7.0;
/// Side of the slot in the object's base, mm (paper: 1 mm larger than the peg).
pub const SLOT_MM: f64 = 8.0;

/// Options of `experiment placement`.
#[derive(Debug, Clone, clap::Args)]
#[command(
    mut_arg("scene", |a| defaults_to(a, "scenes/placement.ron")
        .help("Scene with `perception`, `gripper` and `strategy.grasp.place`, its world's hand on a peg (`hand: (peg_clearance_mm: 0.5)`)")),
    mut_arg("runs", |a| defaults_to(a, "30").help("Trials per object and group")),
    mut_arg("out", |a| defaults_to(a, "out/placement")),
)]
pub struct PlacementArgs {
    /// Scene, trials per object and group, seed and output folder.
    #[command(flatten)]
    pub trial: TrialArgs,
    /// Only these objects; default: every held-out test object and every everyday-like one.
    #[arg(long, value_delimiter = ',')]
    pub objects: Vec<String>,
    /// Gap between the palm's start and first touch in the full strategy, mm.
    #[arg(long, default_value_t = 4.0)]
    pub gap: f64,
}

/// One trial (a row of `runs.csv`).
#[derive(Debug, Clone, Serialize)]
pub struct PlacementRow {
    /// `random` or `full`.
    pub group: Group,
    /// Object name.
    pub object: String,
    /// Run index.
    pub run: usize,
    /// The grasp held until the release.
    pub grasped: bool,
    /// The peg fits the slot where the object ended.
    pub placed: bool,
    /// Where the object ended relative to the target, in its own frame: along, across (mm).
    pub error_mm: Option<(f64, f64)>,
    /// Its yaw relative to the target, degrees (mod 90: the slot is square).
    pub yaw_error_deg: Option<f64>,
    /// Why the grasp failed, if it did.
    pub failure: Option<String>,
    /// Deepest true indentation of any frame, mm.
    pub max_indentation_mm: Option<f64>,
}

/// Per object and group (`summary.json`).
#[derive(Debug, Clone, Serialize)]
pub struct PlacementGroupSummary {
    /// The group.
    pub group: Group,
    /// Object name, or `all`.
    pub object: String,
    /// Trials.
    pub runs: usize,
    /// Trials whose grasp held.
    pub grasped: usize,
    /// Trials placed.
    pub placed: usize,
    /// placed / grasped (the paper's rate for the random group).
    pub rate_of_grasped: f64,
    /// placed / runs.
    pub rate_of_all: f64,
    /// Deepest true indentation over the trials, mm.
    pub max_indentation_mm: Option<f64>,
}

/// True if a square peg of side `peg_mm` fits a square slot of side `slot_mm` whose centre is
/// off the peg's by (`along_mm`, `across_mm`) in the slot's frame and turned by `yaw_deg`.
pub fn peg_fits(along_mm: f64, across_mm: f64, yaw_deg: f64, peg_mm: f64, slot_mm: f64) -> bool {
    let (s, c) = yaw_deg.to_radians().sin_cos();
    let reach = peg_mm / 2.0 * (s.abs() + c.abs());
    along_mm.abs() + reach <= slot_mm / 2.0 && across_mm.abs() + reach <= slot_mm / 2.0
}

/// The experiment's summary (`summary.json`): per group, each object and `all`.
#[derive(Debug, Clone, Serialize)]
pub struct PlacementSummary {
    /// The sensor the trials ran on (`nominal sensor`, `drawn sensor 2`).
    pub sensor: String,
    /// Per group and object (or `all`).
    pub groups: Vec<PlacementGroupSummary>,
}

/// Runs the experiment and writes its outputs.
pub fn placement(args: &PlacementArgs) -> Result<(Vec<PlacementRow>, PlacementSummary)> {
    let trial = &args.trial;
    if trial.runs == 0 {
        bail!("--runs must be at least 1");
    }
    let scene = trial.prepare(load_grasp_scene(&trial.scene)?);
    let place = scene
        .strategy
        .and_then(|s| s.grasp)
        .and_then(|g| g.place)
        .with_context(|| {
            format!(
                "{} has no `strategy.grasp.place`; use scenes/placement.ron",
                trial.scene.display()
            )
        })?;
    let objects = pick_objects(&args.objects)?;
    let specs: Vec<_> = objects.iter().map(|o| o.spec).collect();
    let starts = random_starts(&specs, trial.runs, trial.seed);
    let groups = [Group::Random, Group::Full];
    let trials = crossed(&groups, &starts);
    let origin = trial.scene.display().to_string();
    let rows = run_parallel(&trials, "placement", |&(group, start)| {
        let object = &objects[start.object];
        place_once(
            &scene,
            &origin,
            group,
            object,
            start,
            args.gap,
            (place.dx_mm, place.dy_mm),
        )
    })?;
    let summary = PlacementSummary {
        sensor: scene_sensor_name(&scene),
        groups: summarise(&rows, &groups, &objects),
    };
    write_outputs(&trial.out, &rows, &summary)?;
    Ok((rows, summary))
}

fn place_once(
    scene: &Scene,
    origin: &str,
    group: Group,
    object: &TrialObject,
    start: &TrialStart,
    gap_mm: f64,
    offset: (f64, f64),
) -> Result<PlacementRow> {
    let scene = group.configure(scene);
    let gap = blind_depth_mm(group, start, press_depth_mm(&scene)).map_or(gap_mm, |d| -d);
    let (report, at_start) = run_placed(
        &scene,
        origin,
        object.spec,
        Some(object.mass_g),
        start.feature,
        (start.seed, start.session_s),
        gap,
    )?;
    let hold = report.hold.as_ref();
    let end = hold.and_then(|h| h.object);
    // Held: lifted off the first fixture, carried, and let go over the second.
    let released = report.outcome == Outcome::Grasped
        && hold.is_some_and(|h| {
            h.lifted && matches!(h.grip, Some(Grip::Free | Grip::Released { .. }))
        });
    let (error_mm, yaw_error_deg) = match end.filter(|_| released) {
        Some(end) => {
            let (e, yaw) = placement_error(&at_start, &end, offset);
            (Some(e), Some(yaw))
        }
        None => (None, None),
    };
    let placed = match (error_mm, yaw_error_deg) {
        (Some((along, across)), Some(yaw)) => peg_fits(along, across, yaw, PEG_MM, SLOT_MM),
        _ => false,
    };
    let failure = (!released).then(|| match hold.and_then(|h| h.grip) {
        Some(Grip::Fallen { cause, .. }) => format!("fell ({cause:?})"),
        _ if report.outcome == Outcome::Grasped => "not lifted".to_string(),
        _ => format!("{:?}: {}", report.outcome, report.faults.join("; ")),
    });
    Ok(PlacementRow {
        group,
        object: object.name.clone(),
        run: start.run,
        grasped: released,
        placed,
        error_mm,
        yaw_error_deg,
        failure,
        max_indentation_mm: max_of([
            report.max_indentation_mm,
            hold.and_then(|h| h.max_carried_indentation_mm),
        ]),
    })
}

/// Where `end` lies relative to `start` moved by `offset` (robot base x, y, mm), in the
/// object's own frame at the target (along, across, mm), and its turn (degrees, mod 90).
pub fn placement_error(
    start: &PlacedObject,
    end: &PlacedObject,
    offset: (f64, f64),
) -> ((f64, f64), f64) {
    let (dx, dy) = (
        end.x_mm - start.x_mm - offset.0,
        end.y_mm - start.y_mm - offset.1,
    );
    let (s, c) = start.yaw_deg.to_radians().sin_cos();
    (
        (c * dx + s * dy, -s * dx + c * dy),
        wrap_deg(end.yaw_deg - start.yaw_deg, 90.0),
    )
}

impl TrialRow for PlacementRow {
    fn group(&self) -> Group {
        self.group
    }
    fn object(&self) -> &str {
        &self.object
    }
}

fn summarise(
    rows: &[PlacementRow],
    groups: &[Group],
    objects: &[TrialObject],
) -> Vec<PlacementGroupSummary> {
    per_group(rows, groups, objects, &[], |group, object, mine| {
        let grasped = mine.iter().filter(|r| r.grasped).count();
        let placed = mine.iter().filter(|r| r.placed).count();
        PlacementGroupSummary {
            group,
            object: object.to_string(),
            runs: mine.len(),
            grasped,
            placed,
            rate_of_grasped: placed as f64 / grasped.max(1) as f64,
            rate_of_all: placed as f64 / mine.len().max(1) as f64,
            max_indentation_mm: max_of(mine.iter().map(|r| r.max_indentation_mm)),
        }
    })
}

/// A row of `runs.csv`: a [`PlacementRow`] flattened.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct PlacementRecord {
    /// `random` or `full`.
    pub group: Group,
    /// Object name.
    pub object: String,
    /// Run index.
    pub run: usize,
    /// The grasp held until the release.
    pub grasped: bool,
    /// The peg fits the slot where the object ended.
    pub placed: bool,
    /// Where the object ended along its own axis from the target, mm.
    #[serde(serialize_with = "cell::opt::<3, _>")]
    pub error_along_mm: Option<f64>,
    /// … and across it, mm.
    #[serde(serialize_with = "cell::opt::<3, _>")]
    pub error_across_mm: Option<f64>,
    /// Its yaw relative to the target, degrees (mod 90).
    #[serde(serialize_with = "cell::opt::<3, _>")]
    pub yaw_error_deg: Option<f64>,
    /// Deepest true indentation, mm.
    #[serde(serialize_with = "cell::opt::<3, _>")]
    pub max_indentation_mm: Option<f64>,
    /// Why the grasp failed; empty if it held.
    pub failure: String,
}

impl From<&PlacementRow> for PlacementRecord {
    fn from(r: &PlacementRow) -> Self {
        Self {
            group: r.group,
            object: r.object.clone(),
            run: r.run,
            grasped: r.grasped,
            placed: r.placed,
            error_along_mm: r.error_mm.map(|e| e.0),
            error_across_mm: r.error_mm.map(|e| e.1),
            yaw_error_deg: r.yaw_error_deg,
            max_indentation_mm: r.max_indentation_mm,
            failure: r.failure.clone().unwrap_or_default(),
        }
    }
}

fn write_outputs(out: &Path, rows: &[PlacementRow], summary: &PlacementSummary) -> Result<()> {
    let records: Vec<PlacementRecord> = rows.iter().map(PlacementRecord::from).collect();
    write_runs_and_summary(out, &records, summary)?;
    let summaries = &summary.groups;
    let bars = BarGroup::collect(summaries.iter().map(|s| {
        (
            s.object.clone(),
            s.group.name().to_string(),
            100.0 * s.rate_of_grasped,
        )
    }));
    grouped_bars(
        &out.join("placement.png"),
        "placed on the 7 mm peg, % of held grasps",
        "placed (%)",
        &bars,
    )
}

impl std::fmt::Display for PlacementSummary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write_lines(
            f,
            self.groups.iter().filter(|s| s.object == "all"),
            |f, s| {
                write!(
                    f,
                    "  {:<8} placed {:>4}/{:<4} held grasps = {:5.1} % ({:5.1} % of all {} trials; deepest indentation {})",
                    s.group.name(),
                    s.placed,
                    s.grasped,
                    100.0 * s.rate_of_grasped,
                    100.0 * s.rate_of_all,
                    s.runs,
                    deepest(s.max_indentation_mm)
                )
            },
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_7_mm_peg_fits_an_8_mm_slot_within_half_a_millimetre_and_a_few_degrees() {
        assert!(peg_fits(0.0, 0.0, 0.0, PEG_MM, SLOT_MM));
        assert!(peg_fits(0.49, -0.49, 0.0, PEG_MM, SLOT_MM));
        assert!(!peg_fits(0.51, 0.0, 0.0, PEG_MM, SLOT_MM));
        // Centred, a square peg turns until its half-diagonal reach meets the slot.
        assert!(peg_fits(0.0, 0.0, 7.0, PEG_MM, SLOT_MM));
        assert!(!peg_fits(0.0, 0.0, 9.0, PEG_MM, SLOT_MM));
    }

    #[test]
    fn the_error_is_taken_in_the_objects_own_frame() {
        let start = PlacedObject {
            family: tacpalm_sim::objects::Family::Cuboid,
            size_mm: 60.0,
            x_mm: 300.0,
            y_mm: 0.0,
            yaw_deg: 90.0,
            mass_g: None,
        };
        let end = PlacedObject {
            x_mm: 301.0,
            y_mm: -80.0,
            yaw_deg: 92.0,
            ..start
        };
        let ((along, across), yaw) = placement_error(&start, &end, (0.0, -80.0));
        assert!(
            along.abs() < 1e-9 && (across + 1.0).abs() < 1e-9,
            "{along} {across}"
        );
        assert!((yaw - 2.0).abs() < 1e-9);
    }
}
