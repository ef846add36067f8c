//! The MG400 as TacPalm's arm: a plugin that turns `ArmCommand`s into `MovL`s and the pump's
//! valve states into the controller's digital outputs, and publishes `ArmPose` (and
//! `MotionDone`) from the 8 ms feedback stream. The sockets live on worker threads (the
//! `mg400` crate's blocking clients); systems meet them through crossbeam channels, so a
//! slow or dead controller never blocks a frame — it shows up as a `Fault`.
//!
//! - [`Mg400Config`]: address, ports, timeouts, speed, which outputs drive the pump.
//! - [`Mg400Plugin`]: the systems.
//! - `worker` (private): the command and feedback threads.

#![warn(missing_docs)]

mod config;
mod plugin;
mod worker;

pub use config::{Mg400Config, Mg400ConfigError, PumpWiring};
pub use plugin::{Mg400Plugin, RobotActuation};
