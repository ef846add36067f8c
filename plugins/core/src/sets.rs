//! The per-frame order of work in `Update`. A plugin's frame systems each go in one of these
//! sets; the exceptions (the recorder's, and the robot's feedback in `First` and pacing in
//! `Last`) are listed in ARCHITECTURE.md.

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
    /// Shape and pose are estimated from the frame at contact.
    Perceive,
    /// The descent: the palm is lowered until contact (or pressed on to its working depth).
    Descend,
    /// The strategy chooses the next arm and pump commands.
    Decide,
    /// Safety rules clamp or veto commands before they leave.
    Guard,
    /// After any fault: the arm's command is cleared and the pump's valves closed, every frame
    /// from then on ([`crate::SafeStop`]).
    Halt,
    /// Commands go to the arm and pump (simulator or hardware).
    Actuate,
    /// Logging, recording and reports.
    Record,
}
