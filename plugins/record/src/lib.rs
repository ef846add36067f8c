//! Recording and deterministic replay. A recording is one file: the scene as it was run, then
//! for every app frame what the world handed the pipeline (the palm frame when a new one
//! arrived, the arm's pose, arrivals, the world's faults) and what the pipeline
//! decided (arm and pump commands, grip commands, contact events, pose estimates, the
//! strategy's phase, the pipeline's faults). [`RecorderPlugin`] writes one during any run, on
//! the synthetic world or the robot; [`PlaybackPlugin`] stands in for the world, feeds the
//! recorded inputs back through the same sensor, contact, perception, strategy and gripper
//! plugins, and compares every frame's decisions with the recorded ones ([`PlaybackCheck`]).
//!
//! - [`format`]: the file (header, frame records, PNG frames), written frame by frame and
//!   flushed, so a run that dies half-way leaves every finished frame readable.
//! - [`snapshot`]: what is recorded each frame, and [`snapshot::first_difference`].
//! - [`recorder`], [`playback`]: the two plugins.
//!
//! When the two snapshots are taken: the world's input right after `TacPalmSet::Capture`
//! (what every decision of the frame sees), the decisions right after `TacPalmSet::Command`
//! (what leaves for the arm and pump, before `Actuate` hands it over). The world raises its
//! faults with its input, never after the decisions: an arm that refuses a command says so
//! in the next frame's input, as a robot's feedback would.

#![warn(missing_docs)]

pub mod format;
pub mod playback;
pub mod recorder;
pub mod sets;
pub mod snapshot;

pub use format::{
    RecordedFrame, RecordingError, RecordingHeader, RecordingReader, RecordingWriter,
};
pub use playback::{Divergence, PlaybackCheck, PlaybackPlugin};
pub use recorder::{RecorderPlugin, RecordingStatus};
pub use sets::RecordSet;
pub use snapshot::{Decisions, Event, FrameRecord, RecordedFault, WorldInput};
