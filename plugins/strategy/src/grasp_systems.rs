//! The grasp's systems: from the grasp pose, close, lift, hold (tightening on loss of
//! contact), carry, set down and release, one phase after the other.

use std::collections::VecDeque;

use bevy_ecs::prelude::*;
use tacpalm_core::{
    Arm, ArmCommand, ArmIntent, ArmPose, Clock, ContactState, FingerReach, FingerState,
    GripCommand, Gripper, MotionDone, Palm, Pose,
};

use crate::grasp::{GraspAction, GraspConfig, carry_waypoints, should_tighten};
use crate::reach::{CurvedShape, Width, grasp_pressure_kpa, touched_width};
use crate::settings::{StrategySettings, arrived};
use crate::{GraspPhase, StrategyError, StrategyLog};

/// Pressure counts as reached within this, kPa.
const PRESSURE_TOLERANCE_KPA: f64 = 0.5;
/// The fingers count as open below this, kPa.
const OPEN_KPA: f64 = 0.5;

/// The grasp's progress between frames.
#[derive(Resource, Debug, Default)]
pub(crate) struct GraspRun {
    grasp_pose: Option<Pose>,
    since_s: f64,
    reached_s: Option<f64>,
    last_step_s: f64,
    waypoints: VecDeque<Pose>,
    /// The arm came to rest at its commanded target last frame.
    stopped: bool,
    /// The pressure the fingers close to, kPa, once chosen at the grasp pose; `None`: the
    /// configured `pressure_kpa`.
    close_kpa: Option<f64>,
}

/// The gripper entity as the grasp reads it: the fingers' state and, where the gripper
/// plugin published one, their nominal reach.
type GripperView<'w, 's> =
    Option<Single<'w, 's, (&'static FingerState, Option<&'static FingerReach>), With<Gripper>>>;

/// Moves the grasp on by one frame.
#[allow(clippy::too_many_arguments)]
pub(crate) fn advance_grasp(
    settings: Res<StrategySettings>,
    clock: Res<Clock>,
    mut phase: ResMut<GraspPhase>,
    mut run: ResMut<GraspRun>,
    mut log: ResMut<StrategyLog>,
    arm: Single<&ArmPose, With<Arm>>,
    mut intents: MessageWriter<ArmIntent>,
    mut arrivals: MessageReader<MotionDone>,
    gripper: GripperView,
    contact: Single<&ContactState, With<Palm>>,
    mut grip: MessageWriter<GripCommand>,
) {
    let (Some(config), Some(gripper)) = (settings.0.grasp, gripper) else {
        return;
    };
    let (fingers, reach) = *gripper;
    let pose = *arm;
    let now = clock.now_s;
    if let GraspPhase::AtGraspPose { width_mm, .. } = &*phase {
        let width = measured_width(&config, log.curved_shape, *width_mm, &contact);
        match close_pressure(&config, reach, width) {
            Ok(kpa) => run.close_kpa = Some(kpa),
            Err(e) => {
                let reason = e.to_string();
                tracing::warn!("{reason}");
                *phase = match e {
                    StrategyError::TooWide { .. } | StrategyError::BeyondCap { .. } => {
                        GraspPhase::Refused(reason)
                    }
                    _ => GraspPhase::Failed(reason),
                };
                return;
            }
        }
    }
    // The arm reports where it came to rest; a guard may have stopped it short of the
    // waypoint (the indentation rule), and waiting for the waypoint would wait forever.
    run.stopped = arrivals.read().count() > 0;
    let action = next_action(&mut phase, &mut run, &config, now, &pose.0, fingers);
    let holding = matches!(
        *phase,
        GraspPhase::Lifting | GraspPhase::Holding | GraspPhase::Transferring
    );
    let tighten = config.loss_control
        && holding
        && should_tighten(
            contact.status,
            fingers,
            now - run.last_step_s,
            config.step_interval_s,
            PRESSURE_TOLERANCE_KPA,
        );
    if tighten {
        run.last_step_s = now;
        log.tightens += 1;
        grip.write(GripCommand::Tighten);
    }
    match action {
        GraspAction::Wait => {}
        GraspAction::Grip(c) => {
            grip.write(c);
        }
        GraspAction::MoveTo(target) => {
            intents.write(ArmIntent::strategy(ArmCommand::move_to(
                target,
                config.speed_mm_s,
            )));
        }
    }
}

/// The grasp's state machine: what to do this frame, and the next phase.
fn next_action(
    phase: &mut GraspPhase,
    run: &mut GraspRun,
    config: &GraspConfig,
    now: f64,
    arm: &Pose,
    fingers: &FingerState,
) -> GraspAction {
    let enter = |phase: &mut GraspPhase, next: GraspPhase, run: &mut GraspRun| {
        tracing::info!(?next, time_s = now, "grasp phase");
        *phase = next;
        run.since_s = now;
    };
    let lifted = |run: &GraspRun| {
        let grasp = run.grasp_pose.unwrap_or(*arm);
        Pose {
            z: grasp.z + config.lift_mm,
            ..grasp
        }
    };
    match phase {
        GraspPhase::AtGraspPose { pose, .. } => {
            run.grasp_pose = Some(*pose);
            enter(phase, GraspPhase::Closing, run);
            GraspAction::Grip(GripCommand::Close {
                pressure_kpa: run.close_kpa.unwrap_or(config.pressure_kpa),
            })
        }
        GraspPhase::Closing => {
            if fingers.at_target(PRESSURE_TOLERANCE_KPA) {
                let reached = *run.reached_s.get_or_insert(now);
                if now - reached >= config.settle_s {
                    enter(phase, GraspPhase::Lifting, run);
                    return GraspAction::MoveTo(lifted(run));
                }
            }
            GraspAction::Wait
        }
        GraspPhase::Lifting => {
            if arrived(arm, &lifted(run), 0.01) {
                enter(phase, GraspPhase::Holding, run);
                return GraspAction::Wait;
            }
            GraspAction::MoveTo(lifted(run))
        }
        GraspPhase::Holding => {
            if now - run.since_s < config.hold_s {
                return GraspAction::Wait;
            }
            match (config.place, run.grasp_pose) {
                (Some(place), Some(grasp)) => {
                    run.waypoints = carry_waypoints(&grasp, lifted(run).z, &place).into();
                    enter(phase, GraspPhase::Transferring, run);
                }
                _ => enter(phase, GraspPhase::Done, run),
            }
            GraspAction::Wait
        }
        GraspPhase::Transferring => match follow(run, arm) {
            Some(next) => GraspAction::MoveTo(next),
            None => {
                enter(phase, GraspPhase::Releasing, run);
                GraspAction::Grip(GripCommand::Release)
            }
        },
        GraspPhase::Releasing => {
            if fingers.pressure_kpa < OPEN_KPA && now - run.since_s >= config.settle_s {
                run.waypoints = [Pose {
                    z: arm.z + config.lift_mm,
                    ..*arm
                }]
                .into();
                enter(phase, GraspPhase::Retreating, run);
            }
            GraspAction::Wait
        }
        GraspPhase::Retreating => match follow(run, arm) {
            Some(next) => GraspAction::MoveTo(next),
            None => {
                enter(phase, GraspPhase::Done, run);
                GraspAction::Wait
            }
        },
        _ => GraspAction::Wait,
    }
}

/// The object's width as the strategy measured it at the grasp pose: an edged top's tapped
/// `width_mm`; a curved top's (`shape`, as its touches read it) from where contact was
/// declared above the stated support (after the pose adjustment only: the blind and
/// touch-only approaches know no class). `None` where neither is known.
fn measured_width(
    config: &GraspConfig,
    shape: Option<CurvedShape>,
    tapped_mm: Option<f64>,
    contact: &ContactState,
) -> Option<Result<Width, StrategyError>> {
    if let Some(w) = tapped_mm {
        return Some(Ok(Width::Tapped(w)));
    }
    let (support_z, touch_z, shape) = (config.support_z_mm?, contact.declared_at?.z, shape?);
    Some(touched_width(shape, touch_z, support_z))
}

/// The pressure to close at, kPa: from the measured width with the gripper's reach, or the
/// configured gentle pressure where the width or the reach is unknown.
fn close_pressure(
    config: &GraspConfig,
    reach: Option<&FingerReach>,
    width: Option<Result<Width, StrategyError>>,
) -> Result<f64, StrategyError> {
    match (width, reach) {
        (Some(width), Some(reach)) => {
            let width = width?;
            let kpa =
                grasp_pressure_kpa(width, reach, config.pressure_kpa, config.reach_margin_mm)?;
            tracing::info!(width_mm = width.mm(), kpa, "grasp pressure from the width");
            Ok(kpa)
        }
        _ => Ok(config.pressure_kpa),
    }
}

/// The first waypoint not yet reached, dropping those that are; `None` when all are. If the
/// arm came to rest short of the waypoint it was sent to (a guard stopped it), that one
/// counts as done.
fn follow(run: &mut GraspRun, arm: &Pose) -> Option<Pose> {
    let stopped = std::mem::take(&mut run.stopped);
    if let Some(next) = run.waypoints.front().copied()
        && stopped
        && !arrived(arm, &next, 0.01)
    {
        tracing::info!(?next, at = ?arm, "the arm stopped short of the waypoint; going on");
        run.waypoints.pop_front();
    }
    while let Some(next) = run.waypoints.front().copied() {
        if !arrived(arm, &next, 0.01) {
            return Some(next);
        }
        run.waypoints.pop_front();
    }
    None
}

#[cfg(test)]
mod tests;
