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

/// How far the fingers reach, as the gripper plugin publishes it on the gripper entity: the
/// gripper's *nominal* reach model (`tacpalm_gripper::NominalReach`) and its pressure cap.
/// An unloaded fingertip at chamber pressure `p` lies `root_radius_mm − closing_mm_per_kpa ·
/// p` from the palm axis (never past the axis). The strategy chooses the grasp pressure from
/// it and refuses objects the fingers cannot hold; it is a model, not a measurement.
#[derive(Component, Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FingerReach {
    /// Distance of the finger roots from the palm axis, mm.
    pub root_radius_mm: f64,
    /// How far an unloaded fingertip closes towards the palm axis per kPa, mm/kPa (> 0).
    pub closing_mm_per_kpa: f64,
    /// Highest pressure any grip command may ask for, kPa (the gripper's `max_kpa`).
    pub max_kpa: f64,
}

impl FingerReach {
    /// Where an unloaded fingertip at `pressure_kpa` lies, mm from the palm axis (stops at
    /// the axis).
    pub fn free_radius_mm(&self, pressure_kpa: f64) -> f64 {
        (self.root_radius_mm - self.closing_mm_per_kpa * pressure_kpa.max(0.0)).max(0.0)
    }

    /// The pressure at which an unloaded fingertip lies `radius_mm` from the palm axis, kPa
    /// (0 at or beyond the roots; a radius below 0 counts as the axis).
    pub fn pressure_for_free_radius(&self, radius_mm: f64) -> f64 {
        ((self.root_radius_mm - radius_mm.max(0.0)) / self.closing_mm_per_kpa).max(0.0)
    }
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reach_and_pressure_are_inverse_and_stop_at_the_axis_and_the_roots() {
        let r = FingerReach {
            root_radius_mm: 45.0,
            closing_mm_per_kpa: 1.5,
            max_kpa: 60.0,
        };
        assert_eq!(r.free_radius_mm(10.0), 30.0);
        assert_eq!(r.pressure_for_free_radius(30.0), 10.0);
        assert_eq!(r.free_radius_mm(40.0), 0.0);
        assert_eq!(r.pressure_for_free_radius(-3.0), 30.0);
        assert_eq!(r.pressure_for_free_radius(50.0), 0.0);
        assert_eq!(r.free_radius_mm(-5.0), 45.0);
    }
}
