//! The options every trial experiment takes, declared once and flattened into each
//! experiment's options (`#[command(flatten)]`). Each experiment sets its own defaults and
//! help text on them with `#[command(mut_arg(…))]`.

use std::path::PathBuf;

/// Scene, trial count, seed and output folder of a trial experiment.
#[derive(Debug, Clone, clap::Args)]
pub struct TrialArgs {
    /// Scene to run each trial with (its object and start pose are replaced per trial).
    #[arg(long)]
    pub scene: PathBuf,
    /// Trials per object (and group or fault, where the experiment compares them).
    #[arg(long)]
    pub runs: usize,
    /// Seed for the start poses and the world's noise.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Output folder.
    #[arg(long)]
    pub out: PathBuf,
}
