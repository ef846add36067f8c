//! TacPalm: a headless controller for a soft pneumatic gripper with an optical tactile palm.
//! This crate assembles the plugin crates into an app from a scene file and holds the
//! command-line tools, calibrations and experiments.
//!
//! - [`scene`]: scene files (RON).
//! - [`calibration`]: calibration files.
//! - [`assemble`]: scene → bevy `App`.
//! - [`runner`]: the headless runner and its [`runner::RunReport`].
//! - [`experiments`]: the calibrations and the paper's experiments, each a function from
//!   options to typed rows (CSV) and a summary (JSON, and `Display` for the console).
//! - [`training`]: training a model set (`tacpalm train`).
//! - [`commands`]: the other subcommands: `run`, `replay`, `collect`, `doctor`, `report`,
//!   `ssim`, `render`, `fake-mg400`, `bench`.
//! - [`paper`]: the paper's published numbers, for side-by-side tables.
//! - [`frame_path`]: the per-frame path as plain calls (benchmarked, allocation-tested).
//! - [`fixtures`]: where each object stands for collecting on the robot; [`taps`]: a tap
//!   sequence through the app (the robot's collection); [`approach`]: the palm to a start
//!   pose by way of the travel height.
//! - [`skin_response`]: a flat press's SSIM, pin size, motion and growth, and the free skin's
//!   mirror SSIM (issue 38's measurements of a real TacTip, made on the synthetic skin);
//!   [`session_press`]: the same press over a drifting session, to one old reference.
//! - [`sensor_choice`]: `--sensor SEED`, the physical sensor a command runs on, and its name.
//! - [`trials`], [`plot`], [`progress`], [`output`] (files, CSV, JSON): shared helpers.

#![warn(missing_docs)]

pub mod approach;
pub mod assemble;
pub mod calibration;
pub mod commands;
pub mod experiments;
pub mod fixture_taps;
pub mod fixtures;
pub mod frame_path;
pub mod interrupt;
pub mod output;
pub mod paper;
pub mod plot;
pub mod progress;
pub mod runner;
pub mod scene;
pub mod sensor_choice;
pub mod session_press;
pub mod skin_response;
pub mod taps;
pub mod training;
pub mod trials;
