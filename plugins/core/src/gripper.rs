//! Fingers and pump: the gripper entity's components and what the strategy asks of it.

use bevy_ecs::prelude::*;
use serde::{Deserialize, Serialize};

/// Marker for the gripper entity (fingers + pump).
#[derive(Component, Debug, Default, Clone, Copy)]
pub struct Gripper;

/// The closing axis where no gripper says otherwise, palm frame, degrees from the palm's x
/// axis: two fingers on the palm's ±y sides squeeze along its y axis.
pub const DEFAULT_CLOSING_AXIS_DEG: f64 = 90.0;

/// Where the fingers sit on the palm's base: one angle per finger, palm frame, degrees from
/// the palm's x axis (slots are 60° apart; the fingers close towards the palm axis).
#[derive(Component, Debug, Default, Clone, PartialEq)]
pub struct FingerLayout {
    /// Slot angle of each finger, palm frame, degrees.
    pub slots_deg: Vec<f64>,
    /// The direction the fingers squeeze along, palm frame, degrees from the palm's x axis
    /// (the morphology's; the strategy turns the palm so that this axis lies across the
    /// object).
    pub closing_axis_deg: f64,
}

/// The fingers' state as the controller knows it (the pump box has no pressure sensor: the
/// pressure is estimated from how long the valves were open).
#[derive(Component, Debug, Default, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FingerState {
    /// Number of fingers on the base.
    pub count: u8,
    /// Estimated chamber pressure, kPa above ambient.
    pub pressure_kpa: f64,
    /// Pressure the controller is driving towards, kPa (0: open).
    pub target_kpa: f64,
}

impl FingerState {
    /// True once the estimated pressure has reached the target (within `tolerance_kpa`).
    pub fn at_target(&self, tolerance_kpa: f64) -> bool {
        (self.pressure_kpa - self.target_kpa).abs() <= tolerance_kpa
    }
}

/// The pump box's valves this frame: what goes out on the digital outputs.
#[derive(Component, Debug, Default, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum PumpCommand {
    /// Both valves closed; the fingers keep their pressure (less leaks).
    #[default]
    Hold,
    /// Pump on, inflate valve open: pressure rises.
    Inflate,
    /// Vent valve open: pressure falls towards ambient; the fingers open.
    Vent,
}

/// What the strategy asks of the fingers.
#[derive(Message, Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum GripCommand {
    /// Close the fingers to this chamber pressure, kPa.
    Close {
        /// Target pressure, kPa.
        pressure_kpa: f64,
    },
    /// Raise the target pressure by one step (the hold loop), capped at the gripper's maximum.
    Tighten,
    /// Open the fingers (vent to ambient).
    Release,
}
