//! Messages: things that happened this frame.

use bevy_ecs::prelude::*;
use serde::{Deserialize, Serialize};

use crate::Pose;

/// A new raw frame reached [`SensorFrame`](crate::SensorFrame).
#[derive(Message, Debug, Clone, Copy, PartialEq)]
pub struct FrameCaptured {
    /// The frame's sequence number.
    pub sequence: u64,
}

/// SSIM fell below the contact threshold: the palm touches something.
#[derive(Message, Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ContactDetected {
    /// SSIM of the frame that triggered it.
    pub ssim: f64,
    /// Arm pose when it was declared (robot base frame).
    pub pose: Pose,
    /// Sequence of the triggering frame.
    pub sequence: u64,
}

/// The descent onto the object is over: the palm rests on it at its working depth (at the
/// moment of contact, or after pressing on), and the arm holds still. The frame captured
/// next is the one to perceive.
#[derive(Message, Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ContactSettled {
    /// Where the palm rests (robot base frame).
    pub pose: Pose,
}

/// A request to the contact plugin: forget the last contact and lower the palm from where
/// it is now until it touches again (a re-touch, after the strategy lifted and moved it).
#[derive(Message, Debug, Clone, Copy, PartialEq, Default)]
pub struct TouchRequested;

/// A request to the contact plugin: forget the last contact and first touch, and lower
/// nothing — the next contact is a new one, and the indentation limit counts from it (a tap
/// sequence lowers the palm itself, one tap at a time, from above each pose).
#[derive(Message, Debug, Clone, Copy, PartialEq, Default)]
pub struct ContactReset;

/// SSIM rose above the loss-of-contact threshold while touching.
#[derive(Message, Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ContactLost {
    /// SSIM of the frame that triggered it.
    pub ssim: f64,
    /// Sequence of the triggering frame.
    pub sequence: u64,
}

/// SSIM fell back to or below the loss-of-contact threshold after a loss: the object presses
/// on the palm again.
#[derive(Message, Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ContactRegained {
    /// SSIM of the frame that showed it.
    pub ssim: f64,
    /// Sequence of that frame.
    pub sequence: u64,
}

/// The arm reached its commanded target.
#[derive(Message, Debug, Clone, Copy, PartialEq)]
pub struct MotionDone {
    /// Where it arrived (robot base frame).
    pub pose: Pose,
}

/// Something went wrong; the run cannot go on as planned.
#[derive(Message, Debug, Clone, PartialEq)]
pub struct Fault {
    /// Which part raised it (e.g. "contact", "sim-arm").
    pub source: &'static str,
    /// What happened and what to do about it, in plain words.
    pub reason: String,
}

/// A pose estimate was made (see [`PoseEstimate`](crate::PoseEstimate) on the palm).
#[derive(Message, Debug, Clone, Copy, PartialEq)]
pub struct PoseEstimated {
    /// The frame it was estimated from.
    pub sequence: u64,
}
