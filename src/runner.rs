//! The headless runner: steps an app until its job is done, and what it found.

use bevy_app::{App, AppExit, Plugin, Update};
use bevy_ecs::prelude::*;
use tacpalm_contact::Descent;
use tacpalm_core::{
    Clock, ContactDetected, ContactSettled, Fault, FingerState, Gripper, Palm, Pose, PoseEstimate,
    PoseEstimated, Similarity, TacPalmSet,
};
use tacpalm_sim::hand::Grip;
use tacpalm_sim::objects::Pose2;
use tacpalm_sim::{PlacedObject, SimTruth};
use tacpalm_strategy::{GraspPhase, StrategyLog, TopKind};

/// Frames the app keeps running after the descent stops, to show the arm holds.
const LINGER_FRAMES: u32 = 10;

/// What a run found.
#[derive(Resource, Debug, Clone, Default, PartialEq)]
pub struct RunReport {
    /// The contact, if one was declared.
    pub contact: Option<ContactRecord>,
    /// Every fault raised, in order.
    pub faults: Vec<String>,
    /// Frames run.
    pub frames: u64,
    /// Application time at the end, s.
    pub duration_s: f64,
    /// Deepest true indentation of any frame with the object on its support: the palm
    /// pressed onto it (synthetic world only), mm. A held object pulled into the palm by the
    /// fingers is [`HoldRecord::max_carried_indentation_mm`].
    pub max_indentation_mm: Option<f64>,
    /// True indentation of the last frame, where the arm came to rest (synthetic world only), mm.
    pub final_indentation_mm: Option<f64>,
    /// Every perceived touch, in order (scenes with perception).
    pub touches: Vec<TouchRecord>,
    /// Where the strategy left the palm, if the scene has one and it got there.
    pub grasp: Option<GraspRecord>,
    /// The grasp, lift, hold and place, if the strategy went on to grasp.
    pub hold: Option<HoldRecord>,
    /// How the run ended.
    pub outcome: Outcome,
}

/// One perceived touch: where the palm was, what perception said, what was true.
#[derive(Debug, Clone, PartialEq)]
pub struct TouchRecord {
    /// Application time of the estimate, s.
    pub time_s: f64,
    /// The palm pose it settled at (robot base frame).
    pub palm: Pose,
    /// The estimate.
    pub estimate: PoseEstimate,
    /// The object's true feature pose in the palm frame (synthetic world only).
    pub true_feature: Option<Pose2>,
}

/// The end of a pre-grasp adjustment.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GraspRecord {
    /// Application time when the palm came to rest at the grasp pose, s.
    pub time_s: f64,
    /// The grasp pose (robot base frame).
    pub pose: Pose,
    /// The kind of top the adjustment settled on.
    pub kind: Option<TopKind>,
    /// The width between the edges the tapping measured, mm (edged tops).
    pub width_mm: Option<f64>,
    /// Touches perceived, first included.
    pub touches: u32,
    /// Servo adjustments or taps made.
    pub moves: u32,
    /// The object's true feature pose in the palm frame there (synthetic world only).
    pub true_feature: Option<Pose2>,
    /// SSIM of the palm's frame there to the free reference.
    pub ssim: Option<f64>,
}

/// What happened after the grasp pose: the fingers, the object, the hold loop.
#[derive(Debug, Clone, PartialEq)]
pub struct HoldRecord {
    /// The last phase the strategy reached.
    pub phase: GraspPhase,
    /// Application time the lift began, s.
    pub lift_s: Option<f64>,
    /// Application time the hold began (lift finished), s.
    pub hold_s: Option<f64>,
    /// Tightening steps of the hold loop.
    pub tightens: u32,
    /// The fingers' estimated pressure at the end, kPa.
    pub pressure_kpa: f64,
    /// What the fingers were doing with the object at the end (synthetic world only).
    pub grip: Option<Grip>,
    /// Each finger's true pressure at the end, kPa (synthetic world only).
    pub finger_pressures_kpa: Vec<f64>,
    /// Where the object ended up (synthetic world only).
    pub object: Option<PlacedObject>,
    /// Deepest the palm pressed into the carried object, mm (synthetic world only).
    pub max_carried_indentation_mm: Option<f64>,
    /// The hand lifted the object off its support at some point (synthetic world only).
    pub lifted: bool,
    /// Largest sum of the fingers' normal forces on the object, N (synthetic world only).
    pub peak_normal_force_n: Option<f64>,
}

/// How a run ended.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum Outcome {
    /// Still running.
    #[default]
    Running,
    /// The strategy brought the palm to rest at the grasp pose.
    AtGraspPose,
    /// The strategy grasped (and placed, if asked) and is done; whether the object stayed in
    /// the hand is in [`RunReport::hold`].
    Grasped,
    /// Contact declared and the arm stopped (scenes without a strategy).
    Contact,
    /// The descent reached the floor without contact, or a fault stopped it.
    Failed,
    /// The strategy refused the object before the grasp (`GraspPhase::Refused`): the hand
    /// cannot hold it; the reason is in [`RunReport::faults`].
    Refused,
    /// The scene's time limit passed.
    TimedOut,
    /// Ctrl-C or SIGTERM asked the run to stop.
    Interrupted,
}

/// A declared contact.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactRecord {
    /// SSIM of the triggering frame.
    pub ssim: f64,
    /// Application time, s.
    pub time_s: f64,
    /// Arm pose at declaration (robot base frame).
    pub pose: Pose,
    /// True indentation of the triggering frame (synthetic world only), mm.
    pub true_indentation_mm: Option<f64>,
}

/// Records the report and ends the app when the descent is over or time runs out.
#[derive(Debug, Clone)]
pub struct RunPlugin {
    max_duration_s: f64,
}

impl RunPlugin {
    /// Ends runs after `max_duration_s` of application time.
    pub fn new(max_duration_s: f64) -> Self {
        Self { max_duration_s }
    }
}

#[derive(Resource, Debug, Clone, Copy)]
struct TimeLimit(f64);

impl Plugin for RunPlugin {
    fn build(&self, app: &mut App) {
        app.init_resource::<RunReport>()
            .insert_resource(TimeLimit(self.max_duration_s))
            .add_systems(
                Update,
                (
                    record_contact,
                    record_touches,
                    record_faults,
                    record_grasp,
                    record_hold,
                    finish_when_done,
                )
                    .chain()
                    .in_set(TacPalmSet::Record),
            );
    }
}

fn record_contact(
    mut report: ResMut<RunReport>,
    mut contacts: MessageReader<ContactDetected>,
    clock: Res<Clock>,
    truth: Option<Res<SimTruth>>,
) {
    for c in contacts.read() {
        report.contact.get_or_insert(ContactRecord {
            ssim: c.ssim,
            time_s: clock.now_s,
            pose: c.pose,
            true_indentation_mm: truth.as_ref().map(|t| t.indentation_mm),
        });
    }
    if let Some(t) = truth {
        report.max_indentation_mm = Some(t.max_pressed_indentation_mm);
        report.final_indentation_mm = Some(t.indentation_mm);
    }
}

fn record_faults(mut report: ResMut<RunReport>, mut faults: MessageReader<Fault>) {
    for f in faults.read() {
        tracing::error!(source = f.source, "{}", f.reason);
        report.faults.push(format!("{}: {}", f.source, f.reason));
    }
}

/// Records every pose estimate with the pose the palm settled at and, in the synthetic world,
/// the truth of the frame it was made from.
fn record_touches(
    mut report: ResMut<RunReport>,
    mut settled: MessageReader<ContactSettled>,
    mut estimated: MessageReader<PoseEstimated>,
    mut settled_at: Local<Option<Pose>>,
    estimate: Option<Single<&PoseEstimate, With<Palm>>>,
    clock: Res<Clock>,
    truth: Option<Res<SimTruth>>,
) {
    if let Some(s) = settled.read().last() {
        *settled_at = Some(s.pose);
    }
    if estimated.read().count() == 0 {
        return;
    }
    let (Some(estimate), Some(palm)) = (estimate, *settled_at) else {
        return;
    };
    report.touches.push(TouchRecord {
        time_s: clock.now_s,
        palm,
        estimate: (*estimate).clone(),
        true_feature: truth.and_then(|t| t.relative_pose),
    });
}

/// Records where the strategy left the palm (a failure arrives as a fault).
fn record_grasp(
    mut report: ResMut<RunReport>,
    phase: Option<Res<GraspPhase>>,
    log: Option<Res<StrategyLog>>,
    similarity: Option<Single<&Similarity, With<Palm>>>,
    clock: Res<Clock>,
    truth: Option<Res<SimTruth>>,
) {
    let (Some(phase), Some(log)) = (phase, log) else {
        return;
    };
    if !phase.is_changed() {
        return;
    }
    if let GraspPhase::AtGraspPose { pose, width_mm } = &*phase {
        report.grasp = Some(GraspRecord {
            time_s: clock.now_s,
            pose: *pose,
            kind: log.kind,
            width_mm: *width_mm,
            touches: log.touches,
            moves: log.moves,
            true_feature: truth.and_then(|t| t.relative_pose),
            ssim: similarity.and_then(|s| s.ssim),
        });
    }
}

/// Keeps the hold's record up to date once the grasp has begun.
fn record_hold(
    mut report: ResMut<RunReport>,
    phase: Option<Res<GraspPhase>>,
    log: Option<Res<StrategyLog>>,
    fingers: Option<Single<&FingerState, With<Gripper>>>,
    clock: Res<Clock>,
    truth: Option<Res<SimTruth>>,
) {
    let (Some(phase), Some(log), Some(fingers)) = (phase, log, fingers) else {
        return;
    };
    if matches!(
        *phase,
        GraspPhase::Touching
            | GraspPhase::Perceiving
            | GraspPhase::Moving
            | GraspPhase::AtGraspPose { .. }
            | GraspPhase::Refused(_)
    ) {
        return;
    }
    let now = clock.now_s;
    let hold = report.hold.get_or_insert_with(|| HoldRecord {
        phase: GraspPhase::Closing,
        lift_s: None,
        hold_s: None,
        tightens: 0,
        pressure_kpa: 0.0,
        grip: None,
        finger_pressures_kpa: Vec::new(),
        object: None,
        max_carried_indentation_mm: None,
        lifted: false,
        peak_normal_force_n: None,
    });
    match *phase {
        GraspPhase::Lifting => {
            hold.lift_s.get_or_insert(now);
        }
        GraspPhase::Holding => {
            hold.hold_s.get_or_insert(now);
        }
        _ => {}
    }
    hold.phase = phase.clone();
    hold.tightens = log.tightens;
    hold.pressure_kpa = fingers.pressure_kpa;
    if let Some(t) = truth {
        hold.grip = Some(t.grip);
        hold.finger_pressures_kpa
            .clone_from(&t.finger_pressures_kpa);
        hold.object = t.object;
        hold.max_carried_indentation_mm = t.max_carried_indentation_mm;
        hold.lifted = t.object_lifted;
        hold.peak_normal_force_n = Some(t.peak_normal_force_n);
    }
}

/// How far the job has got this frame.
enum Progress {
    Going,
    /// Done, but let the arm show it holds for a few frames first.
    Lingering(Outcome),
    Done(Outcome),
}

/// Ends the app when the job is over (the strategy's, or the descent's when the scene has no
/// strategy), a fault stopped it, or time ran out.
#[allow(clippy::too_many_arguments)] // a system: each parameter is one resource it reads
fn finish_when_done(
    mut report: ResMut<RunReport>,
    descent: Res<Descent>,
    phase: Option<Res<GraspPhase>>,
    log: Option<Res<StrategyLog>>,
    clock: Res<Clock>,
    limit: Res<TimeLimit>,
    mut lingered: Local<u32>,
    mut exit: MessageWriter<AppExit>,
    mut faults: MessageWriter<Fault>,
) {
    report.frames = clock.frame + 1;
    report.duration_s = clock.now_s;
    let grasps = log.is_some_and(|l| l.grasps);
    let progress = match (phase.as_deref(), *descent) {
        _ if crate::interrupt::requested() => Progress::Done(Outcome::Interrupted),
        (Some(GraspPhase::AtGraspPose { .. }), _) if !grasps => {
            Progress::Lingering(Outcome::AtGraspPose)
        }
        (Some(GraspPhase::Done), _) => Progress::Lingering(Outcome::Grasped),
        (Some(GraspPhase::Refused(_)), _) => Progress::Done(Outcome::Refused),
        (Some(GraspPhase::Failed(_)), _) | (_, Descent::Failed) => Progress::Done(Outcome::Failed),
        (None, Descent::Stopped(_)) => Progress::Lingering(Outcome::Contact),
        _ if !report.faults.is_empty() => Progress::Done(Outcome::Failed),
        _ if clock.now_s >= limit.0 => Progress::Done(Outcome::TimedOut),
        _ => Progress::Going,
    };
    let outcome = match progress {
        Progress::Lingering(outcome) => {
            *lingered += 1;
            (*lingered > LINGER_FRAMES).then_some(outcome)
        }
        Progress::Done(outcome) => Some(outcome),
        Progress::Going => None,
    };
    if let Some(outcome) = outcome {
        if outcome == Outcome::TimedOut && report.outcome != Outcome::TimedOut {
            // Running out of time is a stop like any other: the arm holds from the next frame.
            let reason = format!("the scene's time limit ({} s) passed", limit.0);
            report.faults.push(format!("run: {reason}"));
            faults.write(Fault {
                source: "run",
                reason,
            });
        }
        report.outcome = outcome;
        exit.write(
            if matches!(
                outcome,
                Outcome::Contact | Outcome::AtGraspPose | Outcome::Grasped
            ) {
                AppExit::Success
            } else {
                AppExit::error()
            },
        );
    }
}

/// Steps `app` until it exits and returns its report.
pub fn run_headless(mut app: App) -> RunReport {
    run_to_end(&mut app)
}

/// The same, keeping the app for a look at what else it holds (a replay's check, a recording's
/// status).
pub fn run_to_end(app: &mut App) -> RunReport {
    app.finish();
    app.cleanup();
    loop {
        app.update();
        if app.should_exit().is_some() {
            break;
        }
    }
    app.world_mut()
        .remove_resource::<RunReport>()
        .unwrap_or_default()
}
