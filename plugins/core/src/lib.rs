//! The shared vocabulary of TacPalm: the components, resources, messages and ordered system
//! sets that every plugin speaks. Plugins meet through these types; the few crate edges
//! between plugins are listed, with their reasons, in ARCHITECTURE.md. The only logic here is
//! the clock tick, angle and pose arithmetic, the arm's one owner ([`ArmIntent`]s in, one
//! [`ArmCommand`] out), the safe stop ([`SafeStop`]: after any fault the arm stops and the
//! pump holds) and the run-time choice of vector unit for the hot kernels ([`VectorUnit`]).
//!
//! Units throughout: millimetres (mm), degrees (°), seconds (s), kilopascals (kPa).
//! Frames: the *robot base frame* has z up and its origin at the arm's base; the *palm frame*
//! has its origin at the apex of the undeformed skin, x/y along the robot base x/y rotated by
//! the arm's yaw, and z up (the skin faces down, towards −z).

#![warn(missing_docs)]

pub mod angle;
pub mod arm;
pub mod clock;
pub mod command;
pub mod contact;
pub mod cpu;
pub mod gripper;
pub mod messages;
pub mod safety;
pub mod sensor;
pub mod sets;

pub use angle::wrap_deg;
pub use arm::{Arm, ArmCommand, ArmPose, Pose};
pub use clock::Clock;
pub use command::{ArmIntent, ArmRequester, resolve_arm_command};
pub use contact::{ContactState, ContactStatus, DepthLimit, PoseEstimate, Similarity};
pub use cpu::VectorUnit;
pub use gripper::{
    DEFAULT_CLOSING_AXIS_DEG, FingerLayout, FingerReach, FingerState, GripCommand, Gripper,
    PumpCommand,
};
pub use messages::{
    ContactDetected, ContactLost, ContactRegained, ContactReset, ContactSettled, Fault,
    FrameCaptured, MotionDone, PoseEstimated, TouchRequested,
};
pub use safety::SafeStop;
pub use sensor::{Palm, ProcessedFrame, ReferenceFrame, SensorFrame};
pub use sets::{FrameSet, TacPalmSet};

use bevy_app::{App, First, Plugin, Update};
use bevy_ecs::schedule::IntoScheduleConfigs;

/// Registers the vocabulary: the system-set order, the clock and every message type.
/// Every TacPalm app adds this plugin first.
#[derive(Debug, Default)]
pub struct CorePlugin;

impl Plugin for CorePlugin {
    fn build(&self, app: &mut App) {
        app.init_resource::<Clock>()
            .add_message::<FrameCaptured>()
            .add_message::<ContactDetected>()
            .add_message::<ContactLost>()
            .add_message::<ContactSettled>()
            .add_message::<TouchRequested>()
            .add_message::<ContactReset>()
            .add_message::<MotionDone>()
            .add_message::<Fault>()
            .add_message::<PoseEstimated>()
            .add_message::<GripCommand>()
            .add_message::<ContactRegained>()
            .add_message::<ArmIntent>()
            .configure_sets(
                Update,
                (
                    TacPalmSet::Capture,
                    TacPalmSet::Preprocess,
                    TacPalmSet::Measure,
                    TacPalmSet::Detect,
                    TacPalmSet::Descend,
                    TacPalmSet::Perceive,
                    TacPalmSet::Decide,
                    TacPalmSet::Guard,
                    TacPalmSet::Halt,
                    TacPalmSet::Command,
                    TacPalmSet::Actuate,
                    TacPalmSet::Record,
                )
                    .chain(),
            )
            .init_resource::<SafeStop>()
            .init_resource::<DepthLimit>()
            // After bevy's message update (an exclusive system in `First`), in a fixed order.
            .configure_sets(
                First,
                (FrameSet::Tick, FrameSet::Feedback)
                    .chain()
                    .after(bevy_ecs::message::MessageUpdateSystems),
            )
            .add_systems(First, clock::tick_clock.in_set(FrameSet::Tick))
            .add_systems(Update, safety::stop_on_fault.in_set(TacPalmSet::Halt))
            .add_systems(Update, command::command_arm.in_set(TacPalmSet::Command));
    }
}
