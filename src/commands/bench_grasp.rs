//! `tacpalm bench grasp-stability`: times the whole grasp-stability experiment (every group,
//! object and run, as `experiment grasp-stability` runs it) and writes the wall time, CPU
//! count and grasps per second as JSON — the "≤ 60 s on 2 cores" is checked here, not
//! in a test.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::Result;
use serde::Serialize;

use crate::commands::host::cpu_description;
use crate::experiments::grasp_stability::{GraspStabilityArgs, grasp_stability};
use crate::output::write_json;

/// Options of `bench grasp-stability`.
#[derive(Debug, Clone, clap::Args)]
pub struct GraspBenchArgs {
    /// The experiment's options (its outputs go to `--out` as usual).
    #[command(flatten)]
    pub experiment: GraspStabilityArgs,
    /// Write the timing here as JSON (stdout always gets a summary).
    #[arg(long)]
    pub json: Option<PathBuf>,
}

/// What `bench grasp-stability` measured.
#[derive(Debug, Clone, Serialize)]
pub struct GraspBench {
    /// Grasps run (groups × objects × runs).
    pub grasps: usize,
    /// Wall time of the whole experiment, s.
    pub wall_s: f64,
    /// Grasps per second of wall time.
    pub grasps_per_s: f64,
    /// CPUs the trials ran on.
    pub cpus: usize,
    /// The CPU, in words ([`cpu_description`]).
    pub cpu: String,
}

/// Runs and times the experiment.
pub fn bench_grasp_stability(args: &GraspBenchArgs) -> Result<GraspBench> {
    let start = Instant::now();
    let (rows, _) = grasp_stability(&args.experiment)?;
    let wall_s = start.elapsed().as_secs_f64();
    let result = GraspBench {
        grasps: rows.len(),
        wall_s,
        grasps_per_s: rows.len() as f64 / wall_s,
        cpus: std::thread::available_parallelism().map_or(1, |n| n.get()),
        cpu: cpu_description(),
    };
    if let Some(path) = &args.json {
        write_json(path, &result)?;
    }
    Ok(result)
}

impl std::fmt::Display for GraspBench {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "grasp stability: {} grasps in {:.1} s on {} CPUs ({:.1} grasps/s; {})",
            self.grasps, self.wall_s, self.cpus, self.grasps_per_s, self.cpu
        )
    }
}
