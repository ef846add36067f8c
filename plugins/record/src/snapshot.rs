//! What one app frame records: the world's input to the pipeline and the pipeline's decisions,
//! and the system parameters that read them from the app.

use bevy_ecs::message::MessageId;
use bevy_ecs::prelude::*;
use bevy_ecs::system::SystemParam;
use serde::{Deserialize, Serialize};
use tacpalm_core::{
    Arm, ArmCommand, ArmPose, ContactDetected, ContactLost, ContactRegained, ContactSettled,
    ContactState, Fault, FingerState, FrameCaptured, GripCommand, Gripper, MotionDone, Palm, Pose,
    PoseEstimate, PoseEstimated, PumpCommand, SensorFrame, TouchRequested,
};
use tacpalm_strategy::GraspPhase;

use crate::format::to_ron;

/// One app frame of a recording.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct FrameRecord {
    /// The app frame's index (`Clock::frame`).
    pub frame: u64,
    /// Application time, s.
    pub time_s: f64,
    /// What the world handed the pipeline.
    pub input: WorldInput,
    /// What the pipeline decided.
    pub decisions: Decisions,
}

/// What the world (synthetic, robot or camera) handed the pipeline in one app frame, as the
/// pipeline's systems saw it right after `TacPalmSet::Capture`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct WorldInput {
    /// Sequences of the palm frames announced (`FrameCaptured`) this app frame.
    pub captured: Vec<u64>,
    /// The palm frame's sequence number.
    pub frame_sequence: u64,
    /// The palm frame's capture time, s.
    pub frame_timestamp_s: f64,
    /// The arm's measured pose (robot base frame).
    pub arm_pose: Pose,
    /// Arrivals announced since the last frame (robot base frame).
    pub motion_done: Vec<Pose>,
    /// Faults the world raised since the last frame (an arm that refused the last frame's
    /// command says so with this frame's input).
    pub faults: Vec<RecordedFault>,
}

/// A fault, as text.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RecordedFault {
    /// The plugin that raised it.
    pub source: String,
    /// What happened.
    pub reason: String,
}

/// What the pipeline decided in one app frame, as it stood right after `TacPalmSet::Command`
/// (what leaves for the arm and pump).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Decisions {
    /// The frame's arm command, as its owner made it (robot base frame, mm/s).
    pub arm: ArmCommand,
    /// The pump's valve state (scenes with a gripper).
    pub pump: Option<PumpCommand>,
    /// The fingers' estimated and target pressure, kPa (scenes with a gripper).
    pub fingers: Option<FingerState>,
    /// The palm's contact state.
    pub contact: ContactState,
    /// The strategy's phase (scenes with a strategy).
    pub phase: Option<GraspPhase>,
    /// What the pipeline announced this frame, by kind in a fixed order.
    pub events: Vec<Event>,
}

/// A message the pipeline wrote.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Event {
    /// Contact declared.
    ContactDetected(ContactDetected),
    /// The descent is over; the palm rests on the object.
    ContactSettled(ContactSettled),
    /// Loss of contact while holding.
    ContactLost(ContactLost),
    /// Contact back while holding.
    ContactRegained(ContactRegained),
    /// The strategy asked for another touch.
    TouchRequested,
    /// Perception made an estimate (the estimate itself).
    PoseEstimated(PoseEstimate),
    /// The strategy asked the gripper for something.
    Grip(GripCommand),
    /// The pipeline raised a fault.
    Fault(RecordedFault),
}

/// Where two frames' decisions first differ.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Difference {
    /// The field (`arm`, `pump`, `fingers`, `contact`, `phase`, `events`).
    pub field: &'static str,
    /// The recorded value, as RON.
    pub recorded: String,
    /// The replayed value, as RON.
    pub replayed: String,
}

/// The first field in which `replayed` differs from `recorded`, compared as exact RON text
/// (so `NaN` equals `NaN` and every bit of every `f64` counts).
pub fn first_difference(recorded: &Decisions, replayed: &Decisions) -> Option<Difference> {
    macro_rules! compare {
        ($($field:ident),*) => {$(
            let (a, b) = (to_ron(&recorded.$field), to_ron(&replayed.$field));
            if a != b {
                return Some(Difference { field: stringify!($field), recorded: a, replayed: b });
            }
        )*};
    }
    compare!(arm, pump, fingers, contact, phase, events);
    None
}

/// Which faults have been recorded already, by message id, so that each fault is recorded once:
/// as the world's input (raised in `Actuate` or `Capture`) or as a decision (raised in
/// between).
#[derive(Debug, Default, Clone, Copy)]
pub(crate) struct FaultIds {
    seen_up_to: Option<usize>,
}

impl FaultIds {
    /// The faults in `faults` not recorded yet, and marks them recorded.
    pub(crate) fn take_new<'a>(
        &mut self,
        faults: impl Iterator<Item = (&'a Fault, MessageId<Fault>)>,
    ) -> Vec<RecordedFault> {
        let mut new = Vec::new();
        for (fault, id) in faults {
            if self.seen_up_to.is_some_and(|seen| id.id <= seen) {
                continue;
            }
            self.seen_up_to = Some(id.id);
            new.push(RecordedFault {
                source: fault.source.to_string(),
                reason: fault.reason.clone(),
            });
        }
        new
    }

    /// Marks `id` (a fault written by the playback itself) recorded.
    pub(crate) fn mark(&mut self, id: MessageId<Fault>) {
        self.seen_up_to = Some(self.seen_up_to.map_or(id.id, |s| s.max(id.id)));
    }
}

/// Reads the world's input to the pipeline (run right after `TacPalmSet::Capture`).
#[derive(SystemParam)]
pub(crate) struct WorldSide<'w, 's> {
    frame: Query<'w, 's, &'static SensorFrame, With<Palm>>,
    arm: Query<'w, 's, &'static ArmPose, With<Arm>>,
    captured: MessageReader<'w, 's, FrameCaptured>,
    done: MessageReader<'w, 's, MotionDone>,
    faults: MessageReader<'w, 's, Fault>,
}

impl WorldSide<'_, '_> {
    /// This frame's input; `ids` keeps each fault to one frame and one side.
    pub(crate) fn read(&mut self, ids: &mut FaultIds) -> WorldInput {
        let (sequence, timestamp) = self
            .frame
            .single()
            .map_or((0, 0.0), |f| (f.sequence, f.timestamp_s));
        let pose = self.arm.single().map_or(Pose::default(), |p| p.0);
        WorldInput {
            captured: self.captured.read().map(|c| c.sequence).collect(),
            frame_sequence: sequence,
            frame_timestamp_s: timestamp,
            arm_pose: pose,
            motion_done: self.done.read().map(|d| d.pose).collect(),
            faults: ids.take_new(self.faults.read_with_id()),
        }
    }
}

/// Reads the pipeline's decisions (run right after `TacPalmSet::Command`: what leaves for the
/// arm and pump).
#[derive(SystemParam)]
pub(crate) struct DecisionSide<'w, 's> {
    arm: Query<'w, 's, &'static ArmCommand, With<Arm>>,
    gripper: Query<'w, 's, (&'static PumpCommand, &'static FingerState), With<Gripper>>,
    palm: Query<'w, 's, (&'static ContactState, &'static PoseEstimate), With<Palm>>,
    phase: Option<Res<'w, GraspPhase>>,
    detected: MessageReader<'w, 's, ContactDetected>,
    settled: MessageReader<'w, 's, ContactSettled>,
    lost: MessageReader<'w, 's, ContactLost>,
    regained: MessageReader<'w, 's, ContactRegained>,
    touches: MessageReader<'w, 's, TouchRequested>,
    estimated: MessageReader<'w, 's, PoseEstimated>,
    grips: MessageReader<'w, 's, GripCommand>,
    faults: MessageReader<'w, 's, Fault>,
}

impl DecisionSide<'_, '_> {
    /// This frame's decisions; `ids` keeps each fault to one frame and one side.
    pub(crate) fn read(&mut self, ids: &mut FaultIds) -> Decisions {
        let (contact, estimate) = self
            .palm
            .single()
            .map_or((ContactState::default(), None), |(c, e)| (*c, Some(e)));
        let mut events: Vec<Event> = Vec::new();
        events.extend(self.detected.read().map(|m| Event::ContactDetected(*m)));
        events.extend(self.settled.read().map(|m| Event::ContactSettled(*m)));
        events.extend(self.lost.read().map(|m| Event::ContactLost(*m)));
        events.extend(self.regained.read().map(|m| Event::ContactRegained(*m)));
        events.extend(self.touches.read().map(|_| Event::TouchRequested));
        for _ in self.estimated.read() {
            events.push(Event::PoseEstimated(estimate.cloned().unwrap_or_default()));
        }
        events.extend(self.grips.read().map(|m| Event::Grip(*m)));
        events.extend(
            ids.take_new(self.faults.read_with_id())
                .into_iter()
                .map(Event::Fault),
        );
        let gripper = self.gripper.single().ok();
        Decisions {
            arm: self.arm.single().copied().unwrap_or_default(),
            pump: gripper.map(|(p, _)| *p),
            fingers: gripper.map(|(_, f)| *f),
            contact,
            phase: self.phase.as_deref().cloned(),
            events,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_first_differing_field_is_named_with_both_values() {
        let recorded = Decisions {
            arm: ArmCommand::move_to(Pose::new(300.0, 0.0, -40.0, 0.0), 5.0),
            ..Decisions::default()
        };
        assert_eq!(first_difference(&recorded, &recorded.clone()), None);
        let mut replayed = recorded.clone();
        replayed.arm.speed_mm_s = 5.000_000_000_000_001;
        replayed.events.push(Event::TouchRequested);
        let d = first_difference(&recorded, &replayed).unwrap();
        assert_eq!(d.field, "arm");
        assert!(d.recorded.contains("speed_mm_s:5.0"), "{}", d.recorded);
        assert!(d.replayed.contains("5.000000000000001"), "{}", d.replayed);
        replayed.arm = recorded.arm;
        assert_eq!(
            first_difference(&recorded, &replayed).unwrap().field,
            "events"
        );
    }

    #[test]
    fn nan_equals_nan_when_compared_as_text() {
        let recorded = Decisions {
            fingers: Some(FingerState {
                count: 2,
                pressure_kpa: f64::NAN,
                target_kpa: 0.0,
            }),
            ..Decisions::default()
        };
        assert_eq!(first_difference(&recorded, &recorded.clone()), None);
    }
}
