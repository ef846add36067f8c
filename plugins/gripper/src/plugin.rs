//! The gripper plugin: spawns the gripper entity with its finger layout, and each frame turns
//! the strategy's [`GripCommand`]s into valve states, estimating the chamber pressure from the
//! nominal pneumatics (the pump box cannot measure it).

use bevy_app::{App, Plugin, Startup, Update};
use bevy_ecs::prelude::*;
use serde::{Deserialize, Serialize};
use tacpalm_core::{
    Clock, FingerLayout, FingerState, GripCommand, Gripper, PumpCommand, SafeStop, TacPalmSet,
};

use crate::{GripperError, Morphology, NominalReach, Pneumatics};

/// Gripper settings, as written in a scene file.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GripperConfig {
    /// Number of fingers (2, 3 or 4).
    pub fingers: u8,
    /// The pneumatics the pressure estimate assumes.
    pub pneumatics: Pneumatics,
    /// One step of the hold loop's tightening, kPa.
    pub step_kpa: f64,
    /// Highest pressure any command may ask for, kPa.
    pub max_kpa: f64,
    /// The pressure counts as reached within this, kPa.
    pub tolerance_kpa: f64,
    /// The fingers' nominal reach (root radius, closing per kPa), which the strategy chooses
    /// the grasp pressure from (`reach.rs`).
    pub reach: NominalReach,
}

impl Default for GripperConfig {
    fn default() -> Self {
        Self {
            fingers: 2,
            pneumatics: Pneumatics::default(),
            step_kpa: 3.0,
            max_kpa: 60.0,
            tolerance_kpa: 0.5,
            reach: NominalReach::default(),
        }
    }
}

impl GripperConfig {
    /// Checks every setting and the finger count.
    pub fn validate(&self) -> Result<Morphology, GripperError> {
        self.pneumatics.validate()?;
        self.reach.validate()?;
        for (name, value) in [
            ("step_kpa", self.step_kpa),
            ("tolerance_kpa", self.tolerance_kpa),
        ] {
            if !(value > 0.0 && value.is_finite()) {
                return Err(GripperError::BadSetting {
                    name,
                    value,
                    hint: "",
                });
            }
        }
        if !(self.max_kpa > 0.0 && self.max_kpa < self.pneumatics.stall_kpa) {
            return Err(GripperError::BadSetting {
                name: "max_kpa",
                value: self.max_kpa,
                hint: " and below the pump's stall pressure (`pneumatics.stall_kpa`)",
            });
        }
        Morphology::new(self.fingers)
    }
}

/// Adds the gripper: a [`Gripper`] entity with [`FingerLayout`],
/// [`FingerReach`](tacpalm_core::FingerReach),
/// [`FingerState`] and [`PumpCommand`], driven by [`GripCommand`] messages.
#[derive(Debug, Clone)]
pub struct GripperPlugin {
    config: GripperConfig,
    morphology: Morphology,
}

impl GripperPlugin {
    /// A plugin for these settings; fails on a finger count without a layout or a bad setting.
    pub fn new(config: GripperConfig) -> Result<Self, GripperError> {
        let morphology = config.validate()?;
        Ok(Self { config, morphology })
    }

    /// The finger layout it drives.
    pub fn morphology(&self) -> Morphology {
        self.morphology
    }
}

#[derive(Resource, Debug, Clone, Copy)]
struct GripperSettings(GripperConfig, Morphology);

impl Plugin for GripperPlugin {
    fn build(&self, app: &mut App) {
        app.insert_resource(GripperSettings(self.config, self.morphology))
            .add_systems(Startup, spawn_gripper)
            .add_systems(
                Update,
                (apply_grip_commands, drive_valves)
                    .chain()
                    .in_set(TacPalmSet::Guard),
            );
    }
}

fn spawn_gripper(mut commands: Commands, settings: Res<GripperSettings>) {
    let (config, morphology) = (settings.0, settings.1);
    commands.spawn((
        Gripper,
        FingerLayout {
            slots_deg: morphology.slots_deg(),
            closing_axis_deg: morphology.closing_axis_deg(),
        },
        config.reach.with_cap(config.max_kpa),
        FingerState {
            count: morphology.fingers(),
            ..FingerState::default()
        },
        PumpCommand::Hold,
    ));
}

/// The target pressure after `command`, kPa, never above `max_kpa`.
pub(crate) fn target_after(command: GripCommand, target_kpa: f64, config: &GripperConfig) -> f64 {
    let asked = match command {
        GripCommand::Close { pressure_kpa } => pressure_kpa.max(0.0),
        GripCommand::Tighten => target_kpa + config.step_kpa,
        GripCommand::Release => 0.0,
    };
    if asked > config.max_kpa && target_kpa < config.max_kpa {
        tracing::info!(
            asked,
            max = config.max_kpa,
            "finger pressure capped at the gripper's maximum"
        );
    }
    asked.min(config.max_kpa)
}

/// The valves that move an estimated `pressure_kpa` towards `target_kpa`.
pub(crate) fn valves_for(pressure_kpa: f64, target_kpa: f64, tolerance_kpa: f64) -> PumpCommand {
    if target_kpa <= 0.0 {
        PumpCommand::Vent
    } else if pressure_kpa < target_kpa - tolerance_kpa {
        PumpCommand::Inflate
    } else if pressure_kpa > target_kpa + tolerance_kpa {
        PumpCommand::Vent
    } else {
        PumpCommand::Hold
    }
}

fn apply_grip_commands(
    settings: Res<GripperSettings>,
    mut commands: MessageReader<GripCommand>,
    mut state: Single<&mut FingerState, With<Gripper>>,
) {
    for &command in commands.read() {
        state.target_kpa = target_after(command, state.target_kpa, &settings.0);
        tracing::debug!(?command, target = state.target_kpa, "grip command");
    }
}

fn drive_valves(
    settings: Res<GripperSettings>,
    clock: Res<Clock>,
    stop: Res<SafeStop>,
    gripper: Single<(&mut FingerState, &mut PumpCommand), With<Gripper>>,
) {
    let (mut state, mut valves) = gripper.into_inner();
    let config = &settings.0;
    // After a fault the valves stay closed (the safe stop holds what the fingers have).
    *valves = if stop.is_stopped() {
        PumpCommand::Hold
    } else {
        valves_for(state.pressure_kpa, state.target_kpa, config.tolerance_kpa)
    };
    state.pressure_kpa = config
        .pneumatics
        .next_pressure(state.pressure_kpa, *valves, clock.step_s);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tightening_steps_up_to_the_cap_and_release_opens() {
        let c = GripperConfig::default();
        let mut t = target_after(GripCommand::Close { pressure_kpa: 20.0 }, 0.0, &c);
        assert_eq!(t, 20.0);
        t = target_after(GripCommand::Tighten, t, &c);
        assert_eq!(t, 23.0);
        assert_eq!(
            target_after(GripCommand::Close { pressure_kpa: 99.0 }, t, &c),
            60.0
        );
        assert_eq!(target_after(GripCommand::Release, t, &c), 0.0);
    }

    #[test]
    fn valves_inflate_below_hold_at_and_vent_above_or_when_released() {
        assert_eq!(valves_for(10.0, 20.0, 0.5), PumpCommand::Inflate);
        assert_eq!(valves_for(19.8, 20.0, 0.5), PumpCommand::Hold);
        assert_eq!(valves_for(21.0, 20.0, 0.5), PumpCommand::Vent);
        assert_eq!(valves_for(0.1, 0.0, 0.5), PumpCommand::Vent);
    }

    #[test]
    fn bad_settings_name_the_field() {
        let c = GripperConfig {
            max_kpa: 90.0,
            ..GripperConfig::default()
        };
        assert!(c.validate().unwrap_err().to_string().contains("max_kpa"));
        let c = GripperConfig {
            fingers: 5,
            ..GripperConfig::default()
        };
        assert!(c.validate().unwrap_err().to_string().contains("5 fingers"));
    }
}
