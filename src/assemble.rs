//! Scene → App: the plugins a scene asks for, configured from it.

use bevy_app::App;
use tacpalm_capture::ReplayPlugin;
use tacpalm_contact::ContactPlugin;
use tacpalm_core::{Clock, CorePlugin};
use tacpalm_gripper::{CLOSING_AXIS_DEG, GripperPlugin};
use tacpalm_mg400::Mg400Plugin;
use tacpalm_perception::{PerceptionPlugin, PoseModel};
use tacpalm_sensor::SensorPlugin;
use tacpalm_sim::SimPlugin;
use tacpalm_strategy::StrategyPlugin;

use crate::runner::RunPlugin;
use crate::scene::{Scene, SceneError, WorldConfig};

/// Builds the headless app for `scene`. `origin` names the scene in error messages.
pub fn build_app(scene: &Scene, origin: &str) -> Result<App, SceneError> {
    build(scene, origin, false)
}

/// The same app, but a robot scene connects to nothing: it prints every command it would send
/// to the MG400, and the synthetic world's kinematic arm stands in for the robot's motion.
/// Scenes without a robot run as usual.
pub fn build_dry_run_app(scene: &Scene, origin: &str) -> Result<App, SceneError> {
    build(scene, origin, true)
}

fn build(scene: &Scene, origin: &str, dry_run: bool) -> Result<App, SceneError> {
    scene.validate(origin)?;
    let invalid = |message: String| SceneError::Invalid {
        scene: origin.to_string(),
        message,
    };
    let contact =
        ContactPlugin::new(scene.contact_config(origin)?).map_err(|e| invalid(e.to_string()))?;
    let sensor = SensorPlugin::new(scene.sensor.clone())
        .map_err(|e| invalid(format!("sensor.preprocessing: {e}")))?;

    let mut app = App::new();
    app.add_plugins(CorePlugin)
        .insert_resource(Clock::fixed(scene.frame_period_s()))
        .add_plugins((sensor, contact, RunPlugin::new(scene.max_duration_s)));
    if let Some(p) = &scene.perception {
        let model = PoseModel::load(&p.models).map_err(|e| invalid(format!("perception: {e}")))?;
        app.add_plugins(PerceptionPlugin::new(model));
    }
    if let Some(config) = scene.gripper {
        let plugin = GripperPlugin::new(config).map_err(|e| invalid(format!("gripper: {e}")))?;
        app.add_plugins(plugin);
    }
    if let Some(mut config) = scene.strategy {
        if scene.gripper.is_some() {
            // The fingers close along the gripper's axis, whatever their count.
            config.tapping.closing_axis_deg = CLOSING_AXIS_DEG;
        }
        let plugin = StrategyPlugin::new(config).map_err(|e| invalid(format!("strategy: {e}")))?;
        app.add_plugins(plugin);
    }
    match &scene.world {
        WorldConfig::Sim(sim) => {
            let plugin = SimPlugin::new(sim.clone()).map_err(|e| invalid(format!("world: {e}")))?;
            app.add_plugins(plugin);
        }
        WorldConfig::Replay(replay) => {
            let plugin = ReplayPlugin::new(replay).map_err(|e| invalid(format!("world: {e}")))?;
            app.add_plugins(plugin);
        }
        WorldConfig::Mg400(robot) => {
            let frames = SimPlugin::new(robot.frames.clone())
                .map_err(|e| invalid(format!("world.frames: {e}")))?;
            let bad_robot =
                |e: tacpalm_mg400::Mg400ConfigError| invalid(format!("world.robot: {e}"));
            if dry_run {
                let printer = Mg400Plugin::dry_run(robot.robot).map_err(bad_robot)?;
                app.add_plugins((frames, printer));
            } else {
                let arm = Mg400Plugin::new(robot.robot).map_err(bad_robot)?;
                app.add_plugins((frames.without_arm(), arm));
            }
        }
    }
    Ok(app)
}
