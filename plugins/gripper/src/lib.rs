//! The gripper: soft pneumatic fingers in the slots of the palm's base (60° apart) and the
//! pump box that inflates them. The strategy asks for a grip ([`GripCommand`]); this crate
//! turns it into valve states ([`PumpCommand`]) from a model of the pneumatics, because the
//! pump box has no pressure sensor. The same code drives the synthetic world and the MG400's
//! digital outputs; only the finger count changes between morphologies.
//!
//! - [`morphology`]: which slots the fingers take for 2, 3 or 4 fingers, and the closing axis.
//! - [`pneumatics`]: the chamber-pressure model (inflate rate, vent rate, leak), units kPa, s.
//! - [`reach`]: the fingers' nominal reach (root radius, closing per kPa), published on the
//!   gripper entity as [`FingerReach`] for the strategy to choose the grasp pressure.
//! - [`GripperPlugin`]: spawns the gripper entity and drives the valves each frame.
//!
//! [`GripCommand`]: tacpalm_core::GripCommand
//! [`PumpCommand`]: tacpalm_core::PumpCommand
//! [`FingerReach`]: tacpalm_core::FingerReach

#![warn(missing_docs)]

pub mod morphology;
pub mod pneumatics;
pub mod reach;

mod plugin;

pub use morphology::{FIRST_SLOT_DEG, Morphology, SLOT_PITCH_DEG};
pub use plugin::{GripperConfig, GripperPlugin};
pub use pneumatics::Pneumatics;
pub use reach::NominalReach;

/// Why a gripper could not be set up.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GripperError {
    /// No morphology for this finger count.
    #[error(
        "no gripper plugin for {fingers} fingers: the palm's base has slots for 2, 3 or 4 \
         (set `gripper: (fingers: 2)` in the scene)"
    )]
    NoMorphology {
        /// The finger count asked for.
        fingers: u8,
    },
    /// A setting is out of range.
    #[error("gripper setting `{name}` = {value} must be positive and finite{hint}")]
    BadSetting {
        /// The setting.
        name: &'static str,
        /// Its value.
        value: f64,
        /// How to fix it, if more than the rule.
        hint: &'static str,
    },
}
