//! Scene → App: the plugins a scene asks for, configured from it.

use bevy_app::{App, Update};
use bevy_ecs::schedule::IntoScheduleConfigs;
use tacpalm_capture::FolderPlugin;
use tacpalm_contact::ContactPlugin;
use tacpalm_core::{Clock, CorePlugin};
use tacpalm_gripper::GripperPlugin;
use tacpalm_perception::{PerceptionPlugin, PoseModel};
use tacpalm_record::PlaybackPlugin;
use tacpalm_robot::{Mg400Plugin, RobotActuation};
use tacpalm_sensor::SensorPlugin;
use tacpalm_sim::{SimActuation, SimPlugin};
use tacpalm_strategy::StrategyPlugin;

use crate::runner::RunPlugin;
use crate::scene::{FrameSource, Scene, SceneError, WorldConfig};

/// Builds the headless app for `scene`. `origin` names the scene in error messages.
pub fn build_app(scene: &Scene, origin: &str) -> Result<App, SceneError> {
    build(scene, origin, World::Scene { dry_run: false })
}

/// The same app, but a robot scene connects to nothing: it prints every command it would send
/// to the MG400, and the synthetic world's kinematic arm stands in for the robot's motion.
/// Scenes without a robot run as usual.
pub fn build_dry_run_app(scene: &Scene, origin: &str) -> Result<App, SceneError> {
    build(scene, origin, World::Scene { dry_run: true })
}

/// The same app with a recording in place of the scene's world (`tacpalm replay`): the
/// recorded frames and arm feedback go through the scene's own pipeline plugins.
pub fn build_playback_app(
    scene: &Scene,
    origin: &str,
    playback: PlaybackPlugin,
) -> Result<App, SceneError> {
    build(scene, origin, World::Playback(playback))
}

/// What provides the frames and moves the arm.
enum World {
    /// The scene's own world; a robot prints its commands instead of sending them.
    Scene { dry_run: bool },
    /// A recording.
    Playback(PlaybackPlugin),
}

fn build(scene: &Scene, origin: &str, world: World) -> Result<App, SceneError> {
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
        let model =
            PoseModel::load_shared(&p.models).map_err(|e| invalid(format!("perception: {e}")))?;
        refuse_single_set_misuse(scene, &model).map_err(invalid)?;
        app.add_plugins(PerceptionPlugin::new(model, p.mirror));
    }
    if let Some(config) = scene.gripper {
        let plugin = GripperPlugin::new(config).map_err(|e| invalid(format!("gripper: {e}")))?;
        app.add_plugins(plugin);
    }
    if let Some(config) = scene.strategy {
        let plugin = StrategyPlugin::new(config).map_err(|e| invalid(format!("strategy: {e}")))?;
        app.add_plugins(plugin);
    }
    let dry_run = match world {
        World::Scene { dry_run } => dry_run,
        World::Playback(playback) => {
            app.add_plugins(playback);
            return Ok(app);
        }
    };
    match &scene.world {
        WorldConfig::Sim(sim) => {
            let plugin =
                SimPlugin::new(sim.as_ref().clone()).map_err(|e| invalid(format!("world: {e}")))?;
            app.add_plugins(plugin);
        }
        WorldConfig::Folder(folder) => {
            let plugin = FolderPlugin::new(folder).map_err(|e| invalid(format!("world: {e}")))?;
            app.add_plugins(plugin);
        }
        WorldConfig::Mg400(robot) => {
            let bad_robot =
                |e: tacpalm_robot::Mg400ConfigError| invalid(format!("world.robot: {e}"));
            let arm = if dry_run {
                Mg400Plugin::dry_run(robot.robot)
            } else {
                Mg400Plugin::new(robot.robot)
            }
            .map_err(bad_robot)?;
            match &robot.frames {
                FrameSource::Sim(sim) => {
                    let frames = SimPlugin::new(sim.as_ref().clone())
                        .map_err(|e| invalid(format!("world.frames: {e}")))?;
                    // A dry run has no robot to move: the synthetic arm stands in.
                    let frames = if dry_run {
                        frames
                    } else {
                        frames.without_arm()
                    };
                    // The robot's commands go out after the world has stepped the hand (and,
                    // in a dry run, the stand-in arm).
                    app.add_plugins((frames, arm))
                        .configure_sets(Update, SimActuation.before(RobotActuation));
                }
                FrameSource::Camera(camera) => {
                    add_camera(&mut app, camera).map_err(invalid)?;
                    // Nothing else spawns the arm: the robot's plugin does.
                    app.add_plugins(arm.spawning_arm());
                }
            }
        }
    }
    Ok(app)
}

/// Adds the palm's camera (builds with the `camera` feature).
#[cfg(feature = "camera")]
fn add_camera(app: &mut App, camera: &tacpalm_capture::CameraConfig) -> Result<(), String> {
    app.add_plugins(tacpalm_capture::CameraPlugin::new(*camera));
    Ok(())
}

/// Without the `camera` feature there is no camera to add: say how to get one.
#[cfg(not(feature = "camera"))]
fn add_camera(_: &mut App, _: &tacpalm_capture::CameraConfig) -> Result<(), String> {
    Err("world.frames: Camera needs a build with the camera: `cargo build --release --features camera` (Linux: `apt-get install libclang-dev` first)".into())
}

/// A one-shape model set estimates the pose with no class: it cannot average over mirror
/// images (its skin is not known to be symmetric) nor drive the adjustment, which picks its
/// move by the class's shape.
fn refuse_single_set_misuse(scene: &Scene, model: &PoseModel) -> Result<(), String> {
    if model.card().model_set.has_classifier() {
        return Ok(());
    }
    if scene.perception.as_ref().is_some_and(|p| p.mirror) {
        return Err(
            "perception: a Single model set estimates from the frame alone; set \
             `mirror: false`"
                .into(),
        );
    }
    if let Some(strategy) = &scene.strategy
        && strategy.approach == tacpalm_strategy::Approach::Adjust
    {
        return Err(
            "strategy: the adjustment moves by the shape class, which a Single model \
             set does not estimate; use an M1–M3 set or `strategy: (approach: Touch)`"
                .into(),
        );
    }
    Ok(())
}
