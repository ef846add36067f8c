//! The options every trial experiment takes, declared once and flattened into each
//! experiment's options (`#[command(flatten)]`). Each experiment sets its own defaults and
//! help text on them with `#[command(mut_arg(…))]` and [`defaults_to`].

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

/// `arg`, no longer required, with the default `value`: how an experiment gives a shared
/// option its own default (`mut_arg("runs", |a| defaults_to(a, "30"))`).
pub fn defaults_to(arg: clap::Arg, value: &'static str) -> clap::Arg {
    arg.required(false).default_value(value)
}
