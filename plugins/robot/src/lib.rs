//! The MG400 as TacPalm's arm: a plugin that turns `ArmCommand`s into `MovL`s and the pump's
//! valve states into the controller's digital outputs, and publishes `ArmPose` (and
//! `MotionDone`) from the 8 ms feedback stream. The sockets live on worker threads (the
//! `mg400` crate's blocking clients); systems meet them through crossbeam channels, so a
//! slow or dead controller never blocks a frame — it shows up as a `Fault`.
//!
//! Safety comes from what is measured: a guard checks every feedback packet (pose, depth,
//! speed, obedience, mode, rate) and stops the arm on a connection of its own.
//!
//! - [`Mg400Config`]: address, ports, timeouts, speed, which outputs drive the pump.
//! - [`Mg400Plugin`]: the systems; [`shut_down_robot`] runs the checked exit sequence.
//! - [`guard`]: the feedback guard, plain functions.
//! - `worker`, `stopper` (private): the command, feedback and stop threads.

#![warn(missing_docs)]

mod config;
pub mod guard;
mod plugin;
mod stopper;
mod worker;

pub use config::{MG400_MAX_SPEED_MM_S, Mg400Config, Mg400ConfigError, PumpWiring};
pub use plugin::{Mg400Plugin, RobotActuation, halted_at, shut_down_robot};
pub use stopper::{ExitReport, exit_in_progress};
pub use worker::robots_connected;
