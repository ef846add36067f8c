//! The options every trial experiment takes, declared once and flattened into each
//! experiment's options (`#[command(flatten)]`). Each experiment sets its own defaults and
//! help text on them with `#[command(mut_arg(…))]` and [`defaults_to`].

use std::path::PathBuf;

use crate::scene::Scene;
use crate::sensor_choice::SensorArg;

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
    /// The physical sensor the trials run on.
    #[command(flatten)]
    pub sensor: SensorArg,
    /// Estimate from the frame and its mirror images (`true`) or from the frame alone
    /// (`false`), whatever the scene's `perception.mirror` says; absent: as the scene says.
    #[arg(long, value_name = "BOOL")]
    pub mirror: Option<bool>,
}

impl TrialArgs {
    /// `scene` as these options ask: on the chosen sensor, with the chosen mirror averaging.
    pub fn prepare(&self, scene: Scene) -> Scene {
        let mut scene = self.sensor.apply(scene);
        if let (Some(mirror), Some(perception)) = (self.mirror, scene.perception.as_mut()) {
            perception.mirror = mirror;
        }
        scene
    }
}

/// `arg`, no longer required, with the default `value`: how an experiment gives a shared
/// option its own default (`mut_arg("runs", |a| defaults_to(a, "30"))`).
pub fn defaults_to(arg: clap::Arg, value: &'static str) -> clap::Arg {
    arg.required(false).default_value(value)
}
