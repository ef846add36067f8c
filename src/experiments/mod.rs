//! The experiments, one module each: a function from typed options to typed results that
//! writes the experiment's files (rows as CSV through the `csv` crate, a `summary.json`, a
//! figure), and a summary whose `Display` is what the console shows. The command line
//! (`tacpalm experiment …`) only parses the options, calls the function and prints.
//!
//! - [`calibrate`]: the contact and loss-of-contact thresholds, from trials on the training
//!   objects.
//! - [`light_contact`]: the light-contact test (§V.C.1).
//! - [`pose_adjustment`]: the pre-grasp adjustment test (Fig. 12).
//! - [`grasp_stability`]: the grasp-stability ablation (Fig. 13).
//! - [`placement`]: the placement test (Fig. 14).
//! - [`robustness`]: the full strategy under injected faults.
//! - [`pose_estimation`]: Table 2, the trained model sets on held-out frames (`tacpalm eval`).
//! - [`model_cost`]: accuracy against cost of the CNN.
//! - [`trial_args`], [`objects`], [`stats`]: the options, objects and statistics they share.

pub mod calibrate;
pub mod calibrate_robot;
pub mod grasp_stability;
pub mod light_contact;
pub mod model_cost;
pub mod objects;
pub mod placement;
pub mod pose_adjustment;
pub mod pose_estimation;
pub mod robustness;
pub mod stats;
pub mod trial_args;

use std::path::Path;

use anyhow::{Context, Result};
use tacpalm_sim::SimConfig;
use tacpalm_sim::objects::ObjectSet;

use crate::scene::{Scene, WorldConfig};

/// Loads a scene that must run on the synthetic world, returning it and its sim settings.
pub fn load_sim_scene(path: &Path) -> Result<(Scene, SimConfig)> {
    let scene = Scene::load(path)?;
    scene.validate(&path.display().to_string())?;
    let WorldConfig::Sim(sim) = scene.world.clone() else {
        anyhow::bail!(
            "{} runs on a robot (`world: Mg400`); experiments and calibrations need the synthetic world alone (`world: Sim`)",
            path.display()
        );
    };
    Ok((scene, *sim))
}

/// Loads a synthetic-world scene that must have `perception` and `strategy` sections, for
/// work that runs the strategy (`why` says what for, in the error).
pub fn load_strategy_scene(path: &Path, why: &str) -> Result<Scene> {
    let (scene, _) = load_sim_scene(path)?;
    if scene.strategy.is_none() || scene.perception.is_none() {
        anyhow::bail!(
            "{} has no `strategy` or no `perception` section{why}; use a scene like scenes/adjust_egg.ron",
            path.display()
        );
    }
    Ok(scene)
}

/// Loads a synthetic-world scene that grasps: it must have `perception`, `gripper` and
/// `strategy.grasp` sections.
pub fn load_grasp_scene(path: &Path) -> Result<Scene> {
    let scene = load_strategy_scene(path, " to grasp with")?;
    let grasps = scene.strategy.is_some_and(|s| s.grasp.is_some());
    if !grasps || scene.gripper.is_none() {
        anyhow::bail!(
            "{} has no `gripper` or no `strategy.grasp` section; use a scene like scenes/grasp_stability.ron",
            path.display()
        );
    }
    Ok(scene)
}

/// The object set from `path`, or the paper's set when none is given.
pub fn load_objects(path: Option<&Path>) -> Result<ObjectSet> {
    match path {
        Some(p) => {
            let text = std::fs::read_to_string(p)
                .with_context(|| format!("cannot read objects file {}", p.display()))?;
            let set: ObjectSet = crate::scene::parse_ron(&text, p)?;
            set.validate()
                .with_context(|| format!("objects file {}", p.display()))?;
            Ok(set)
        }
        None => Ok(ObjectSet::paper()),
    }
}
