//! The synthetic world: TacPalm's default "hardware" and its test bed. It models a TacTip
//! palm pressing on the paper's object families (skin contact, pin motion, a camera image
//! with vignetting, drift and noise) and a kinematic MG400-like arm. The plugin consumes
//! [`ArmCommand`](tacpalm_core::ArmCommand) and produces [`SensorFrame`](tacpalm_core::SensorFrame)s
//! and [`ArmPose`](tacpalm_core::ArmPose) exactly as the hardware plugins do.
//!
//! Ground truth (true indentation, true relative pose) lives only in [`SimTruth`]; strategy
//! and perception crates never depend on this crate, so they cannot read it.
//!
//! - [`objects`]: shapes, sizes, Table 1 pose ranges, object-set files.
//! - [`skin`]: dome geometry, pin layout, indentation field.
//! - [`instance`]: one physical sensor out of many (pins off the grid, the lens off the
//!   axis, uneven lighting, creep over a session), drawn from a seed.
//! - [`render`]: the camera image of the pins (its noise and quantisation in `noise`;
//!   a pin's look in [`pin_profile`]).
//! - [`arm`]: kinematic arm with workspace and speed limits.
//! - [`check`]: the range checks of the scene's settings, each naming its field.
//! - [`world`]: all of the above as plain functions; [`SimPlugin`] wraps it.
//! - [`faults`]: faults the world injects when the scene asks (frame drops, a frozen camera,
//!   noise bursts, lighting drift, worn pins, a slippery object, an arm error).

#![warn(missing_docs)]

pub mod arm;
pub mod check;
pub mod faults;
pub mod grasp;
pub mod hand;
pub mod instance;
pub mod objects;
pub mod pin_profile;
pub mod render;
pub mod rng;
pub mod skin;
pub mod world;

mod noise;
mod plugin;

pub use plugin::{SimActuation, SimConfig, SimError, SimPlugin, SimTruth};
pub use world::{Contact, PlacedObject, World};
