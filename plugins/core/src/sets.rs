//! The per-frame order of work. Every system of a frame goes in a named set: a stage of
//! `Update` ([`TacPalmSet`]), or an edge of the frame ([`FrameSet`]: the clock and a robot's
//! feedback in `First`, watchdogs and pacing in `Last`). Plugins that watch the stages (the
//! recorder, the playback) name their own sets between them.

use bevy_ecs::schedule::SystemSet;

/// One frame of the application, in order. `CorePlugin` chains them in the `Update` schedule.
#[derive(SystemSet, Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum TacPalmSet {
    /// Frames arrive (camera, simulator, playback); the robot's feedback came in `First`.
    Capture,
    /// Raw frames become processed frames (crop, resize, threshold).
    Preprocess,
    /// Processed frames are compared with the reference (SSIM).
    Measure,
    /// Contact and loss of contact are decided from the measurements.
    Detect,
    /// The descent: the palm is lowered until contact (or pressed on to its working depth).
    Descend,
    /// Shape and pose are estimated from the frame the descent settled on.
    Perceive,
    /// The strategy chooses the next arm and pump commands.
    Decide,
    /// Safety rules clamp or veto commands before they leave.
    Guard,
    /// After any fault: the safe stop latches ([`crate::SafeStop`]) and the pump's valves close,
    /// every frame from then on.
    Halt,
    /// The arm's one owner turns the frame's [`crate::ArmIntent`]s into its one
    /// [`crate::ArmCommand`]: the safe stop first, then the depth limit, the contact descent,
    /// the strategy.
    Command,
    /// Commands go to the arm and pump (simulator or hardware).
    Actuate,
    /// Logging, recording and reports.
    Record,
}

/// The frame's edges, outside `Update`. `CorePlugin` orders them: in `First`, after bevy's
/// message update, the clock ticks, then feedback comes in; `Last` ends the frame.
#[derive(SystemSet, Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum FrameSet {
    /// The clock advances one step (`First`).
    Tick,
    /// A robot's measured state comes in: pose, arrivals, faults (`First`).
    Feedback,
    /// Watchdogs and pacing to the wall clock (`Last`).
    End,
}
