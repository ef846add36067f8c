//! The subcommands that are not experiments or training, one module each (the command line
//! itself, its clap structs and dispatch, is the binary's `cli.rs`).

pub mod bench;
pub mod bench_frame;
pub mod bench_grasp;
pub mod camera;
pub mod collect;
pub mod collect_robot;
pub mod doctor;
pub mod fake_mg400;
pub mod host;
pub mod replay;
pub mod report;
pub mod run;
pub mod stand_in;
pub mod tools;
