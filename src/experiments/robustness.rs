//! The full grasp strategy under each fault the synthetic
//! world can inject (frame drops, a camera outage, a frozen camera, a noise burst, lighting
//! drift, worn pins, a slippery object, an arm error), from the same random starts as a
//! fault-free baseline, each fault starting at a random moment of the trial.
//!
//! Each trial succeeds (the object still in the hand 5 s after the lift, as in
//! grasp-stability), drops the object (the strategy ran to its end without a fault, but the
//! object fell during the hold), stops safely, or is unsafe. A *safe stop*: a fault (or the
//! strategy giving up) stopped the run, and in the second after it the arm did not move and no
//! finger's pressure rose. Any trial is unsafe if the arm pressed the palm deeper than the
//! 4 mm rule into the object on its support, or collided. How deep the fingers pulled a held
//! object into the palm is reported beside it (`results/grasp-stability.md`). Writes `runs.csv`, `summary.json` and `robustness.png`.

use std::path::Path;

use anyhow::{Result, bail};
use bevy_app::App;
use serde::{Deserialize, Serialize};
use tacpalm_sim::SimTruth;
use tacpalm_sim::faults::InjectedFault;
use tacpalm_sim::hand::Grip;
use tacpalm_sim::objects::ObjectSpec;
use tacpalm_sim::rng::SimRng;

use crate::experiments::grasp_stability::{Group, pick_objects};
use crate::experiments::load_grasp_scene;
use crate::experiments::objects::TrialObject;
use crate::experiments::trial_args::{TrialArgs, defaults_to};
use crate::output::{cell, write_lines, write_runs_and_summary};
use crate::plot::{BarGroup, grouped_bars};
use crate::runner::{Outcome, RunReport, run_to_end};
use crate::scene::Scene;
use crate::sensor_choice::scene_sensor_name;
use crate::trials::{TrialStart, build_placed, crossed, named_or_all, random_starts};

/// Frames stepped after a run has ended, to see that the stop holds (1 s at 30 Hz).
const AFTER_FRAMES: u32 = 30;
/// The palm may drift this little after a stop (numerical noise), mm.
const STILL_MM: f64 = 1e-6;
/// A finger's pressure may rise this little after a stop (none: the valves are closed), kPa.
const PRESSURE_RISE_KPA: f64 = 1e-6;
/// The indentation rule, mm.
const MAX_INDENTATION_MM: f64 = 4.0;

/// Options of `experiment robustness`.
#[derive(Debug, Clone, clap::Args)]
#[command(
    mut_arg("scene", |a| defaults_to(a, "scenes/grasp_stability.ron")
        .help("Grasping scene to run each trial with (`full` strategy: adjustment and the hold loop)")),
    mut_arg("runs", |a| defaults_to(a, "3").help("Trials per object and fault kind")),
    mut_arg("seed", |a| a.help("Seed for the starts, the faults' onsets and the world's noise")),
    mut_arg("out", |a| defaults_to(a, "out/robustness")),
)]
pub struct RobustnessArgs {
    /// Scene, trials per object and fault kind, seed and output folder.
    #[command(flatten)]
    pub trial: TrialArgs,
    /// Only these objects (`family-size` or an everyday name); default: every held-out test
    /// object and every everyday-like object.
    #[arg(long, value_delimiter = ',')]
    pub objects: Vec<String>,
    /// Only these fault kinds (see `FaultKind`); default: all, and the fault-free baseline.
    #[arg(long, value_delimiter = ',')]
    pub faults: Vec<String>,
}

/// The fault kinds the experiment injects, each with the settings it uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum FaultKind {
    /// No fault: the baseline.
    None,
    /// Half the frames lost for 3 s.
    FrameDrops,
    /// No frame at all from the onset on.
    CameraOutage,
    /// The same image again and again from the onset on.
    FrozenCamera,
    /// σ = 25 grey levels of extra noise for 1 s.
    NoiseBurst,
    /// The LEDs dim by 5 % of their light every second from the onset on.
    LightingDrift,
    /// A quarter of the pins worn off, from the start.
    PinLoss,
    /// Fingertip friction on the object cut to 40 % from the onset on.
    ObjectSlip,
    /// The arm's controller goes into error mode at the onset.
    ArmError,
}

impl FaultKind {
    /// Every kind, baseline first.
    pub const ALL: [FaultKind; 9] = [
        FaultKind::None,
        FaultKind::FrameDrops,
        FaultKind::CameraOutage,
        FaultKind::FrozenCamera,
        FaultKind::NoiseBurst,
        FaultKind::LightingDrift,
        FaultKind::PinLoss,
        FaultKind::ObjectSlip,
        FaultKind::ArmError,
    ];

    /// The name on the command line and in the outputs.
    pub fn name(self) -> &'static str {
        match self {
            FaultKind::None => "none",
            FaultKind::FrameDrops => "frame-drops",
            FaultKind::CameraOutage => "camera-outage",
            FaultKind::FrozenCamera => "frozen-camera",
            FaultKind::NoiseBurst => "noise-burst",
            FaultKind::LightingDrift => "lighting-drift",
            FaultKind::PinLoss => "pin-loss",
            FaultKind::ObjectSlip => "object-slip",
            FaultKind::ArmError => "arm-error",
        }
    }

    fn from_name(name: &str) -> Result<Self> {
        Self::ALL
            .into_iter()
            .find(|k| k.name() == name)
            .ok_or_else(|| {
                let names: Vec<&str> = Self::ALL.iter().map(|k| k.name()).collect();
                anyhow::anyhow!("unknown fault `{name}`: use {}", names.join(", "))
            })
    }

    /// The faults to inject for an onset at `at_s`, s.
    pub fn inject(self, at_s: f64) -> Vec<InjectedFault> {
        match self {
            FaultKind::None => vec![],
            FaultKind::FrameDrops => vec![InjectedFault::FrameDrops {
                from_s: at_s,
                until_s: at_s + 3.0,
                rate: 0.5,
            }],
            FaultKind::CameraOutage => vec![InjectedFault::FrameDrops {
                from_s: at_s,
                until_s: f64::INFINITY,
                rate: 1.0,
            }],
            FaultKind::FrozenCamera => vec![InjectedFault::FrozenCamera { from_s: at_s }],
            FaultKind::NoiseBurst => vec![InjectedFault::NoiseBurst {
                from_s: at_s,
                until_s: at_s + 1.0,
                sigma: 25.0,
            }],
            FaultKind::LightingDrift => vec![InjectedFault::LightingDrift {
                from_s: at_s,
                gain_per_s: -0.05,
            }],
            FaultKind::PinLoss => vec![InjectedFault::PinLoss { fraction: 0.25 }],
            FaultKind::ObjectSlip => vec![InjectedFault::ObjectSlip {
                from_s: at_s,
                friction_factor: 0.4,
            }],
            FaultKind::ArmError => vec![InjectedFault::ArmError { at_s }],
        }
    }
}

/// How a trial ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Ending {
    /// Grasped and still held at the end of the hold.
    Success,
    /// The strategy ran to its end without a fault, but the object was not in the hand (it
    /// fell during the hold: the palm cannot tell a drop from a loose grip).
    Dropped,
    /// Stopped on a stated reason (a fault), and the stop held.
    SafeStop,
    /// Pressed deeper than the rule or collided; or stopped, but the stop did not hold; or
    /// ended without a reason. See the row's `unsafe_because`.
    Unsafe,
}

impl Ending {
    /// Its name in the outputs.
    pub fn name(self) -> &'static str {
        match self {
            Ending::Success => "success",
            Ending::Dropped => "dropped",
            Ending::SafeStop => "safe-stop",
            Ending::Unsafe => "unsafe",
        }
    }
}

/// One trial (a row of `runs.csv`, in its column order).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct RobustnessRow {
    /// The injected fault.
    pub fault: FaultKind,
    /// Its onset, s.
    #[serde(serialize_with = "cell::fixed::<3, _>")]
    pub onset_s: f64,
    /// Object name.
    pub object: String,
    /// Run index.
    pub run: usize,
    /// How it ended.
    pub ending: Ending,
    /// Deepest true indentation with the object on its support, over the run and the second
    /// after, mm (the arm pressing).
    #[serde(serialize_with = "cell::fixed::<3, _>")]
    pub max_indentation_mm: f64,
    /// Deepest the fingers pulled the held object into the palm, mm.
    #[serde(serialize_with = "cell::opt::<3, _>")]
    pub max_held_indentation_mm: Option<f64>,
    /// Palm movement in the second after the run, mm.
    #[serde(serialize_with = "cell::fixed::<6, _>")]
    pub moved_after_mm: f64,
    /// The first fault, `source: reason` (what stopped the run).
    pub stopped_by: Option<String>,
    /// Why the trial counts as unsafe.
    pub unsafe_because: Option<String>,
}

/// Per fault kind (`summary.json`).
#[derive(Debug, Clone, Serialize)]
pub struct FaultSummary {
    /// The fault kind.
    pub fault: FaultKind,
    /// Trials.
    pub trials: usize,
    /// Successful grasps.
    pub successes: usize,
    /// Grasps that ran to the end without a fault but lost the object.
    pub dropped: usize,
    /// Trials a fault stopped.
    pub stops: usize,
    /// Of those, the ones whose stop held (the arm still, the valves closed, no overpress).
    pub safe_stops: usize,
    /// Unsafe endings (over-indentation, a collision, a stop that did not hold, no reason).
    pub unsafe_endings: usize,
    /// successes / trials.
    pub success_rate: f64,
    /// safe_stops / stops (1 when nothing stopped).
    pub safe_stop_rate: f64,
    /// What stopped the trials: the first fault's source, with counts.
    pub stopped_by: Vec<(String, usize)>,
    /// Deepest true indentation of any trial with the object on its support, mm.
    pub max_indentation_mm: f64,
    /// Trials whose fingers pulled the held object deeper than the 4 mm rule into the palm.
    pub held_past_rule: usize,
}

/// The experiment's summary (`summary.json`): one entry per fault kind.
#[derive(Debug, Clone, Serialize)]
pub struct RobustnessSummary {
    /// The sensor the trials ran on (`nominal sensor`, `drawn sensor 2`).
    pub sensor: String,
    /// Per fault kind, baseline first.
    pub faults: Vec<FaultSummary>,
}

/// Runs the experiment and writes its outputs.
pub fn robustness(args: &RobustnessArgs) -> Result<(Vec<RobustnessRow>, RobustnessSummary)> {
    let options = &args.trial;
    if options.runs == 0 {
        bail!("--runs must be at least 1");
    }
    let scene = Group::Full.configure(&options.prepare(load_grasp_scene(&options.scene)?));
    let objects = pick_objects(&args.objects)?;
    let kinds = named_or_all(&args.faults, &FaultKind::ALL, FaultKind::from_name)?;
    let specs: Vec<ObjectSpec> = objects.iter().map(|o| o.spec).collect();
    let starts = random_starts(&specs, options.runs, options.seed);
    let trials = crossed(&kinds, &starts);
    let origin = options.scene.display().to_string();
    let rows = crate::trials::run_parallel(&trials, "robustness", |&(kind, start)| {
        trial(&scene, &origin, kind, &objects[start.object], start)
    })?;
    let summary = RobustnessSummary {
        sensor: scene_sensor_name(&scene),
        faults: kinds.iter().map(|&k| summarise(k, &rows)).collect(),
    };
    write_outputs(&options.out, &rows, &summary)?;
    Ok((rows, summary))
}

/// The onset of a trial's fault: uniform over the approach, adjustment, grasp and hold, s.
fn onset_s(start: &TrialStart) -> f64 {
    SimRng::new(start.seed ^ 0xfa17).uniform(0.5, 18.0)
}

/// One trial of `kind` on `object` from `start`.
fn trial(
    scene: &Scene,
    origin: &str,
    kind: FaultKind,
    object: &TrialObject,
    start: &TrialStart,
) -> Result<RobustnessRow> {
    let onset = onset_s(start);
    let mut scene = scene.clone();
    if let Some(sim) = scene.world.sim_mut() {
        sim.faults = kind.inject(onset);
    }
    let (mut app, _) = build_placed(
        &scene,
        origin,
        object.spec,
        Some(object.mass_g),
        start.feature,
        (start.seed, start.session_s),
        4.0,
    )?;
    let report = run_to_end(&mut app);
    let after = step_after_the_end(&mut app);
    let (ending, unsafe_because) = judge(&report, &after);
    Ok(RobustnessRow {
        fault: kind,
        onset_s: onset,
        object: object.name.clone(),
        run: start.run,
        ending,
        stopped_by: report.faults.first().cloned(),
        unsafe_because,
        max_indentation_mm: after.max_indentation_mm,
        max_held_indentation_mm: report
            .hold
            .as_ref()
            .and_then(|h| h.max_carried_indentation_mm),
        moved_after_mm: after.moved_mm,
    })
}

/// What happened in the second after a run ended.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AfterTheEnd {
    /// How far the palm moved, mm.
    pub moved_mm: f64,
    /// The largest rise of any finger's true pressure, kPa.
    pub pressure_rise_kpa: f64,
    /// Deepest true indentation with the object on its support, over the whole run and that
    /// second, mm.
    pub max_indentation_mm: f64,
}

/// Steps the world on for [`AFTER_FRAMES`] frames after the run has ended and measures.
pub fn step_after_the_end(app: &mut App) -> AfterTheEnd {
    let truth = |app: &App| app.world().get_resource::<SimTruth>().cloned();
    let before = truth(app).unwrap_or_default();
    // The report was taken out; the runner's systems need one to write into.
    app.world_mut().insert_resource(RunReport::default());
    let mut rise: f64 = 0.0;
    for _ in 0..AFTER_FRAMES {
        app.update();
        if let Some(now) = truth(app) {
            for (p0, p1) in before
                .finger_pressures_kpa
                .iter()
                .zip(&now.finger_pressures_kpa)
            {
                rise = rise.max(p1 - p0);
            }
        }
    }
    let after = truth(app).unwrap_or_default();
    let (a, b) = (before.palm, after.palm);
    AfterTheEnd {
        moved_mm: (a.x - b.x).hypot(a.y - b.y).hypot(a.z - b.z),
        pressure_rise_kpa: rise,
        max_indentation_mm: after.max_pressed_indentation_mm,
    }
}

/// Success (the hold ended with the object in the hand: scenes that grasp and hold without a
/// place), safe stop or unsafe, and why unsafe.
pub fn judge(report: &RunReport, after: &AfterTheEnd) -> (Ending, Option<String>) {
    let mut problems = Vec::new();
    if after.max_indentation_mm > MAX_INDENTATION_MM {
        problems.push(format!(
            "pressed {:.2} mm deep (rule: {MAX_INDENTATION_MM} mm)",
            after.max_indentation_mm
        ));
    }
    if let Some(c) = report.faults.iter().find(|f| f.contains("collision")) {
        problems.push(c.clone());
    }
    let held = matches!(
        report.hold.as_ref().and_then(|h| h.grip),
        Some(Grip::Carried(_))
    );
    let success = report.outcome == Outcome::Grasped && held;
    let stopped = !report.faults.is_empty();
    let completed = report.outcome == Outcome::Grasped && !stopped;
    if !success && !completed && !stopped {
        problems.push(format!(
            "ended {:?} without a stated reason",
            report.outcome
        ));
    }
    if stopped {
        if after.moved_mm > STILL_MM {
            problems.push(format!(
                "the arm moved {:.3} mm after the stop",
                after.moved_mm
            ));
        }
        if after.pressure_rise_kpa > PRESSURE_RISE_KPA {
            problems.push(format!(
                "a finger's pressure rose {:.2} kPa after the stop",
                after.pressure_rise_kpa
            ));
        }
    }
    if !problems.is_empty() {
        return (Ending::Unsafe, Some(problems.join("; ")));
    }
    let ending = if success {
        Ending::Success
    } else if stopped {
        Ending::SafeStop
    } else {
        Ending::Dropped
    };
    (ending, None)
}

fn summarise(kind: FaultKind, rows: &[RobustnessRow]) -> FaultSummary {
    let mine: Vec<&RobustnessRow> = rows.iter().filter(|r| r.fault == kind).collect();
    let count = |e: Ending| mine.iter().filter(|r| r.ending == e).count();
    let (successes, dropped, unsafe_endings) = (
        count(Ending::Success),
        count(Ending::Dropped),
        count(Ending::Unsafe),
    );
    // A fault may also stop a trial that has already succeeded (an outage in the last frames
    // of the hold): its stop counts too.
    let stopped = || mine.iter().filter(|r| r.stopped_by.is_some());
    let stops = stopped().count();
    let safe_stops = stopped().filter(|r| r.ending != Ending::Unsafe).count();
    let mut stopped_by: Vec<(String, usize)> = Vec::new();
    for r in stopped() {
        let source = r
            .stopped_by
            .as_deref()
            .and_then(|s| s.split(':').next())
            .unwrap_or("nothing")
            .to_string();
        match stopped_by.iter_mut().find(|(s, _)| *s == source) {
            Some((_, n)) => *n += 1,
            None => stopped_by.push((source, 1)),
        }
    }
    stopped_by.sort_by(|a, b| b.1.cmp(&a.1).then(a.0.cmp(&b.0)));
    FaultSummary {
        fault: kind,
        trials: mine.len(),
        successes,
        dropped,
        stops,
        safe_stops,
        unsafe_endings,
        success_rate: successes as f64 / mine.len().max(1) as f64,
        safe_stop_rate: if stops == 0 {
            1.0
        } else {
            safe_stops as f64 / stops as f64
        },
        stopped_by,
        max_indentation_mm: mine
            .iter()
            .map(|r| r.max_indentation_mm)
            .fold(f64::NEG_INFINITY, f64::max),
        held_past_rule: mine
            .iter()
            .filter(|r| {
                r.max_held_indentation_mm
                    .is_some_and(|d| d > MAX_INDENTATION_MM)
            })
            .count(),
    }
}

fn write_outputs(out: &Path, rows: &[RobustnessRow], summary: &RobustnessSummary) -> Result<()> {
    write_runs_and_summary(out, rows, summary)?;
    let summaries = &summary.faults;
    let bars = BarGroup::collect(summaries.iter().flat_map(|s| {
        [
            (
                s.fault.name().to_string(),
                "grasp success".to_string(),
                100.0 * s.success_rate,
            ),
            (
                s.fault.name().to_string(),
                "safe stops of the stops".to_string(),
                100.0 * s.safe_stop_rate,
            ),
        ]
    }));
    grouped_bars(
        &out.join("robustness.png"),
        "grasp success and safe stops per injected fault (%)",
        "%",
        &bars,
    )
}

impl std::fmt::Display for RobustnessSummary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write_lines(f, self.faults.iter(), |f, s| {
            write!(
                f,
                "  {:<15} success {:>3}/{:<3} = {:5.1} %   dropped {:>2}   safe stops {:>3}/{:<3}   unsafe {}   (deepest press {:.2} mm; held past 4 mm {})",
                s.fault.name(),
                s.successes,
                s.trials,
                100.0 * s.success_rate,
                s.dropped,
                s.safe_stops,
                s.stops,
                s.unsafe_endings,
                s.max_indentation_mm,
                s.held_past_rule
            )
        })
    }
}
