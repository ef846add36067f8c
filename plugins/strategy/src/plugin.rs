//! The strategy plugin: after each touch, the estimate decides the next move — servo on a
//! curved top, tap across an edged one — until the palm rests at the grasp pose. The contact
//! plugin does every descent (a `TouchRequested` after each move); perception sets the
//! palm's `PoseEstimate` once the palm has settled.

use std::collections::VecDeque;

use bevy_app::{App, Plugin, Update};
use bevy_ecs::prelude::*;
use serde::{Deserialize, Serialize};
use tacpalm_core::{
    Arm, ArmCommand, ArmIntent, ArmPose, ContactSettled, DEFAULT_CLOSING_AXIS_DEG, Fault,
    FingerLayout, Gripper, Palm, Pose, PoseEstimate, PoseEstimated, TacPalmSet, TouchRequested,
};

use crate::grasp::GraspConfig;
use crate::grasp_systems::{GraspRun, advance_grasp};
use crate::reach::CurvedShape;
use crate::settings::{StrategySettings, arrived};
use crate::touch::retouch;
use crate::{
    CurvedEstimate, EdgeEstimate, EdgeExplorer, ExploreStep, ServoConfig, ServoStep, StrategyError,
    TapConfig, check_positive, servo_step,
};

/// Strategy settings, as written in a scene file.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct StrategyConfig {
    /// The curved-top servo.
    pub servo: ServoConfig,
    /// The tapping exploration of edged tops.
    pub tapping: TapConfig,
    /// Speed of the lifts and moves between touches, mm/s.
    pub move_speed_mm_s: f64,
    /// A waypoint counts as reached within this distance, mm (and a tenth of it in degrees).
    pub arrival_tolerance_mm: f64,
    /// How the grasp pose is found.
    pub approach: Approach,
    /// Grasp, lift and hold after the adjustment; absent: the trial ends at the grasp pose.
    pub grasp: Option<GraspConfig>,
}

/// How the strategy arrives at the grasp pose (the ablation's groups, paper §V.D).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum Approach {
    /// Grasp where the palm starts, without touching first (random grasp).
    Blind,
    /// Touch (light contact detection), then grasp where the palm touched.
    Touch,
    /// Touch, then adjust the pose (servo or tapping) before grasping: the full strategy.
    #[default]
    Adjust,
}

impl Default for StrategyConfig {
    fn default() -> Self {
        Self {
            servo: ServoConfig::default(),
            tapping: TapConfig::default(),
            move_speed_mm_s: 20.0,
            arrival_tolerance_mm: 0.01,
            approach: Approach::Adjust,
            grasp: None,
        }
    }
}

impl StrategyConfig {
    /// Checks every setting.
    pub fn validate(&self) -> Result<(), StrategyError> {
        self.servo.validate()?;
        self.tapping.validate()?;
        if let Some(grasp) = &self.grasp {
            grasp.validate()?;
        }
        check_positive(&[
            ("move_speed_mm_s", self.move_speed_mm_s),
            ("arrival_tolerance_mm", self.arrival_tolerance_mm),
        ])
    }
}

/// What kind of top the touches found; it picks the adjustment (see [`judge_kind`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TopKind {
    /// Sphere, ellipsoid, lateral cylinder (or M1's `curved`): servoed.
    Curved,
    /// A flat top with edges: explored by tapping.
    Edged,
}

impl TopKind {
    /// The kind of a perception class (`edge`, `edge+`, `edge-` are edged; the rest curved).
    pub fn of_class(class: &str) -> Self {
        if class.starts_with("edge") {
            Self::Edged
        } else {
            Self::Curved
        }
    }
}

/// Where the pre-grasp adjustment stands.
#[derive(Resource, Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub enum GraspPhase {
    /// Waiting for the palm to settle on the object (first touch or a re-touch).
    #[default]
    Touching,
    /// Settled; waiting for the pose estimate.
    Perceiving,
    /// Lifting and moving through the planned waypoints.
    Moving,
    /// The palm rests at the grasp pose (robot base frame); `width_mm` for edged tops.
    AtGraspPose {
        /// Where the palm rests.
        pose: Pose,
        /// The width between the two edges, mm (edged tops only).
        width_mm: Option<f64>,
    },
    /// Closing the fingers to the grasp pressure.
    Closing,
    /// Lifting the object.
    Lifting,
    /// Holding it up (the hold loop tightens on loss of contact).
    Holding,
    /// Carrying it to the place and setting it down there.
    Transferring,
    /// Opening the fingers.
    Releasing,
    /// Lifting the open hand off the placed object.
    Retreating,
    /// The grasp (and place, if asked) is over.
    Done,
    /// The trial failed; why, in plain words.
    Failed(String),
    /// The strategy refused to grasp, before closing the fingers: the object is one the hand
    /// cannot hold (wider than the finger roots, or out of reach below the cap); why, in
    /// plain words.
    Refused(String),
}

impl GraspPhase {
    /// True when nothing more will happen: failed, done, or at the grasp pose of a strategy
    /// that does not grasp (`grasps`).
    pub fn is_over(&self, grasps: bool) -> bool {
        match self {
            GraspPhase::AtGraspPose { .. } => !grasps,
            GraspPhase::Done | GraspPhase::Failed(_) | GraspPhase::Refused(_) => true,
            _ => false,
        }
    }
}

/// The counts of one trial, for reports.
#[derive(Resource, Debug, Clone, Default, PartialEq)]
pub struct StrategyLog {
    /// The kind of top, once the first estimate came (it may turn from curved to edged).
    pub kind: Option<TopKind>,
    /// Touches that were perceived (first touch included).
    pub touches: u32,
    /// Servo adjustments, taps and second looks made.
    pub moves: u32,
    /// The last touch was a second look at the same place, after an edge on a curved top.
    pub looked_again: bool,
    /// Tightening steps of the hold loop.
    pub tightens: u32,
    /// The strategy goes on to grasp after the adjustment.
    pub grasps: bool,
    /// On a curved top, the narrowest shape any touch's class read: `Dome` only while every
    /// estimate said `sphere` (a small egg looks like a dome at its apex; reading it as one
    /// would take it twice as wide and close too little).
    pub curved_shape: Option<CurvedShape>,
}

/// What the touch after a move is for.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
enum AfterMove {
    /// Estimate again.
    #[default]
    Perceive,
    /// It lands at the grasp pose (`width_mm` for edged tops).
    Grasp { width_mm: Option<f64> },
}

/// The plan between touches.
#[derive(Resource, Debug, Default)]
struct Plan {
    waypoints: VecDeque<Pose>,
    after: AfterMove,
    explorer: Option<EdgeExplorer>,
}

/// The grasp strategy's pre-grasp adjustment.
#[derive(Debug, Clone)]
pub struct StrategyPlugin {
    config: StrategyConfig,
}

impl StrategyPlugin {
    /// A plugin for these settings; fails on settings that make no sense.
    pub fn new(config: StrategyConfig) -> Result<Self, StrategyError> {
        config.validate()?;
        Ok(Self { config })
    }
}

impl Plugin for StrategyPlugin {
    fn build(&self, app: &mut App) {
        app.insert_resource(StrategySettings(self.config))
            .init_resource::<GraspPhase>()
            .insert_resource(StrategyLog {
                grasps: self.config.grasp.is_some(),
                ..StrategyLog::default()
            })
            .init_resource::<Plan>()
            .init_resource::<GraspRun>()
            .add_systems(
                Update,
                (
                    // First, so that a grasp pose reached this frame is seen by the rest of
                    // the frame (reports) before the grasp moves on from it.
                    advance_grasp,
                    start_blind,
                    note_settled,
                    plan_next_move,
                    follow_waypoints,
                    announce_failure,
                )
                    .chain()
                    .in_set(TacPalmSet::Decide),
            );
    }
}

/// A blind grasp starts where the palm is, without touching.
fn start_blind(
    settings: Res<StrategySettings>,
    mut phase: ResMut<GraspPhase>,
    arm: Single<&ArmPose, With<Arm>>,
) {
    if settings.0.approach == Approach::Blind && *phase == GraspPhase::Touching {
        *phase = GraspPhase::AtGraspPose {
            pose: arm.0,
            width_mm: None,
        };
    }
}

/// The palm settled after a descent: perceive, or (after the final move, or at once when the
/// strategy does not adjust) the grasp pose.
fn note_settled(
    settings: Res<StrategySettings>,
    mut settled: MessageReader<ContactSettled>,
    mut phase: ResMut<GraspPhase>,
    mut plan: ResMut<Plan>,
) {
    let Some(at) = settled.read().last() else {
        return;
    };
    if *phase != GraspPhase::Touching {
        return;
    }
    *phase = match std::mem::take(&mut plan.after) {
        AfterMove::Grasp { width_mm } => {
            tracing::info!(
                x = at.pose.x,
                y = at.pose.y,
                yaw = at.pose.yaw,
                ?width_mm,
                "at the grasp pose"
            );
            GraspPhase::AtGraspPose {
                pose: at.pose,
                width_mm,
            }
        }
        AfterMove::Perceive if settings.0.approach == Approach::Touch => GraspPhase::AtGraspPose {
            pose: at.pose,
            width_mm: None,
        },
        AfterMove::Perceive => GraspPhase::Perceiving,
    };
}

/// Turns the estimate of a settled touch into the next waypoints, or ends the adjustment. The
/// long axis or the edge normal goes across the gripper's closing axis (two fingers' without
/// a gripper).
#[allow(clippy::too_many_arguments)]
fn plan_next_move(
    settings: Res<StrategySettings>,
    mut estimated: MessageReader<PoseEstimated>,
    mut phase: ResMut<GraspPhase>,
    mut plan: ResMut<Plan>,
    mut log: ResMut<StrategyLog>,
    estimate: Single<&PoseEstimate, With<Palm>>,
    arm: Single<&ArmPose, With<Arm>>,
    fingers: Option<Single<&FingerLayout, With<Gripper>>>,
) {
    if estimated.read().last().is_none() || *phase != GraspPhase::Perceiving {
        return;
    }
    log.touches += 1;
    let config = settings.0;
    let read = TopKind::of_class(&estimate.class);
    let kind = match judge_kind(log.kind, read, log.looked_again) {
        KindVerdict::Go(kind) => kind,
        KindVerdict::LookAgain => {
            tracing::info!(class = %estimate.class, "an edge on a curved top: touching again here");
            log.looked_again = true;
            log.moves += 1;
            plan.waypoints = retouch(&arm.0, &arm.0, config.servo.lift_mm)
                .into_iter()
                .collect();
            plan.after = AfterMove::Perceive;
            *phase = GraspPhase::Moving;
            return;
        }
    };
    if log.kind == Some(TopKind::Curved) && kind == TopKind::Edged {
        tracing::info!("the second look found the edge again: exploring the top as edged");
        log.curved_shape = None;
    }
    log.kind = Some(kind);
    log.looked_again = false;
    if kind == TopKind::Curved {
        log.curved_shape = Some(CurvedShape::of_class(&estimate.class).narrower(log.curved_shape));
    }
    let axis = fingers.map_or(DEFAULT_CLOSING_AXIS_DEG, |f| f.closing_axis_deg);
    let decided = match kind {
        TopKind::Curved => curved_step(&arm.0, &estimate, log.moves, axis, &config.servo),
        TopKind::Edged => {
            let explorer = plan
                .explorer
                .get_or_insert_with(|| EdgeExplorer::new(config.tapping, axis));
            edge_step(explorer, &arm.0, &estimate)
        }
    };
    *phase = match decided {
        Ok(Decision::GraspHere) => GraspPhase::AtGraspPose {
            pose: arm.0,
            width_mm: None,
        },
        Ok(Decision::Move { waypoints, after }) => {
            log.moves += 1;
            plan.waypoints = waypoints.into_iter().collect();
            plan.after = after;
            GraspPhase::Moving
        }
        Err(reason) => {
            tracing::warn!("{reason}");
            GraspPhase::Failed(reason)
        }
    };
}

/// A failed or refused trial is a fault: the reason goes out as one, and the safe stop
/// holds the arm (a refusal comes before the fingers close, so they stay open).
fn announce_failure(phase: Res<GraspPhase>, mut faults: MessageWriter<Fault>) {
    if let GraspPhase::Failed(reason) | GraspPhase::Refused(reason) = &*phase
        && phase.is_changed()
    {
        faults.write(Fault {
            source: "strategy",
            reason: reason.clone(),
        });
    }
}

/// What a touch's class does to the trial's kind of top.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum KindVerdict {
    /// Adjust as this kind.
    Go(TopKind),
    /// Touch the same place once more before deciding.
    LookAgain,
}

/// The first touch sets the kind (`kind` is what earlier touches settled on). A later touch
/// that reads an edge on a top taken as curved earns one more look at the same place
/// (`looked_again`: this touch is that look): if the look reads the edge again, the top is
/// edged after all and its exploration starts there; if it reads a curve, the servo goes
/// on. An edged top stays edged: its exploration reads a curved class as more flat top.
fn judge_kind(kind: Option<TopKind>, read: TopKind, looked_again: bool) -> KindVerdict {
    match (kind, read) {
        (None, read) => KindVerdict::Go(read),
        (Some(TopKind::Curved), TopKind::Edged) if !looked_again => KindVerdict::LookAgain,
        (Some(TopKind::Curved), TopKind::Edged) => KindVerdict::Go(TopKind::Edged),
        (Some(kind), _) => KindVerdict::Go(kind),
    }
}

/// What one estimate decided.
enum Decision {
    GraspHere,
    Move {
        waypoints: [Pose; 2],
        after: AfterMove,
    },
}

fn curved_step(
    arm: &Pose,
    estimate: &PoseEstimate,
    adjustments: u32,
    axis: f64,
    config: &ServoConfig,
) -> Result<Decision, String> {
    let curved = CurvedEstimate {
        x_mm: estimate.x_mm,
        y_mm: estimate.y_mm,
        yaw_deg: estimate.yaw_deg,
    };
    match servo_step(arm, &curved, adjustments, axis, config).map_err(|e| e.to_string())? {
        ServoStep::Converged => Ok(Decision::GraspHere),
        ServoStep::Adjust(waypoints) => Ok(Decision::Move {
            waypoints,
            after: AfterMove::Perceive,
        }),
        ServoStep::Last(waypoints) => {
            tracing::info!(
                adjustments,
                "pose adjustment not converged; grasping at the last estimate"
            );
            Ok(Decision::Move {
                waypoints,
                after: AfterMove::Grasp { width_mm: None },
            })
        }
    }
}

fn edge_step(
    explorer: &mut EdgeExplorer,
    arm: &Pose,
    estimate: &PoseEstimate,
) -> Result<Decision, String> {
    // A curved class during the exploration is no edge: read it as more flat top.
    let edge = match (
        TopKind::of_class(&estimate.class),
        estimate.x_mm,
        estimate.yaw_deg,
    ) {
        (TopKind::Edged, Some(x_mm), Some(yaw_deg)) => EdgeEstimate {
            x_mm,
            yaw_deg,
            flat_top: estimate.flat_top,
        },
        (TopKind::Edged, _, _) => {
            return Err(format!("the edge estimate lacks X or yaw: {estimate:?}"));
        }
        (TopKind::Curved, _, _) => EdgeEstimate {
            x_mm: f64::INFINITY,
            yaw_deg: 0.0,
            flat_top: true,
        },
    };
    match explorer
        .on_estimate(arm, &edge)
        .map_err(|e| e.to_string())?
    {
        ExploreStep::Tap(waypoints) => Ok(Decision::Move {
            waypoints,
            after: AfterMove::Perceive,
        }),
        ExploreStep::Grasp {
            moves,
            width_mm,
            chord_mm,
        } => {
            tracing::info!(width_mm, ?chord_mm, "both edges found");
            Ok(Decision::Move {
                waypoints: moves,
                after: AfterMove::Grasp {
                    width_mm: Some(width_mm),
                },
            })
        }
    }
}

/// Drives the arm through the planned waypoints; after the last one, asks for a touch.
fn follow_waypoints(
    settings: Res<StrategySettings>,
    mut phase: ResMut<GraspPhase>,
    mut plan: ResMut<Plan>,
    arm: Single<&ArmPose, With<Arm>>,
    mut intents: MessageWriter<ArmIntent>,
    mut touch: MessageWriter<TouchRequested>,
) {
    if *phase != GraspPhase::Moving {
        return;
    }
    let pose = *arm;
    let tolerance = settings.0.arrival_tolerance_mm;
    while let Some(next) = plan.waypoints.front() {
        if !arrived(&pose.0, next, tolerance) {
            let command = ArmCommand::move_to(*next, settings.0.move_speed_mm_s);
            intents.write(ArmIntent::strategy(command));
            return;
        }
        plan.waypoints.pop_front();
    }
    intents.write(ArmIntent::strategy(ArmCommand::stop()));
    touch.write(TouchRequested);
    *phase = GraspPhase::Touching;
}

#[cfg(test)]
mod tests {
    use super::*;

    use KindVerdict::{Go, LookAgain};
    use TopKind::{Curved, Edged};

    #[test]
    fn the_first_touch_sets_the_kind() {
        assert_eq!(judge_kind(None, Curved, false), Go(Curved));
        assert_eq!(judge_kind(None, Edged, false), Go(Edged));
    }

    #[test]
    fn an_edge_on_a_curved_top_earns_a_second_look_that_decides() {
        assert_eq!(judge_kind(Some(Curved), Edged, false), LookAgain);
        assert_eq!(judge_kind(Some(Curved), Edged, true), Go(Edged));
        assert_eq!(judge_kind(Some(Curved), Curved, true), Go(Curved));
    }

    #[test]
    fn an_edged_top_stays_edged() {
        assert_eq!(judge_kind(Some(Edged), Curved, false), Go(Edged));
        assert_eq!(judge_kind(Some(Edged), Edged, false), Go(Edged));
    }
}
