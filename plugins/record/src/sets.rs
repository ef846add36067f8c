//! Where the recorder and the playback look at the frame: between the stages of
//! `TacPalmSet`, so that what they see is the whole of a stage's work.

use bevy_app::{App, Update};
use bevy_ecs::prelude::*;
use tacpalm_core::TacPalmSet;

/// The recorder's and the playback's points in the frame.
#[derive(SystemSet, Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum RecordSet {
    /// The world's input, as every decision of the frame will see it: after `Capture`,
    /// before `Preprocess`.
    WorldInput,
    /// The frame's decisions, as they leave for the arm and pump: after `Command`, before
    /// `Actuate`.
    Decisions,
    /// The frame's record goes to the file: after `Actuate`, before `Record`.
    Write,
}

/// Places the sets between the stages (both plugins call it; configuring twice is harmless).
pub(crate) fn configure(app: &mut App) {
    app.configure_sets(
        Update,
        (
            RecordSet::WorldInput
                .after(TacPalmSet::Capture)
                .before(TacPalmSet::Preprocess),
            RecordSet::Decisions
                .after(TacPalmSet::Command)
                .before(TacPalmSet::Actuate),
            RecordSet::Write
                .after(TacPalmSet::Actuate)
                .before(TacPalmSet::Record),
        ),
    );
}
