//! The subcommands, one module each, and the helpers they share.

pub mod bench;
pub mod bench_frame;
pub mod bench_grasp;
pub mod collect;
pub mod doctor;
pub mod fake_mg400;
pub mod host;
pub mod replay;
pub mod report;
pub mod run;
pub mod tools;
