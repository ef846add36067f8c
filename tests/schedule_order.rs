//! Every pair of systems that touch the same data runs in a fixed order, so a run does not
//! depend on how the scheduler happens to sort them (and a replay, with a different world
//! plugin, decides exactly as the recorded run did).

use std::path::Path;

use bevy_app::App;
use bevy_ecs::schedule::{LogLevel, ScheduleBuildSettings, Schedules};
use tacpalm::assemble::{build_app, build_dry_run_app, build_playback_app};
use tacpalm::commands::run::{RunArgs, run_scene};
use tacpalm::scene::Scene;
use tacpalm_record::format::FORMAT_VERSION;
use tacpalm_record::{PlaybackPlugin, RecorderPlugin, RecordingHeader, RecordingReader};

fn load(name: &str) -> Scene {
    Scene::load(Path::new(&format!("scenes/{name}.ron"))).expect("the scene loads")
}

/// Builds every schedule of `app` (`Startup`, `First`, `Update`, `Last`, …) with ambiguities
/// as errors, and runs a frame of it (a panic names the pairs).
fn assert_unambiguous(mut app: App) {
    set_ambiguity_detection(&mut app, LogLevel::Error);
    run_first_frame(&mut app);
}

/// Builds every schedule of `app` and runs its first frame.
fn run_first_frame(app: &mut App) {
    app.finish();
    app.cleanup();
    app.update();
}

fn set_ambiguity_detection(app: &mut App, level: LogLevel) {
    let mut schedules = app.world_mut().resource_mut::<Schedules>();
    for (_, schedule) in schedules.iter_mut() {
        schedule.set_build_settings(ScheduleBuildSettings {
            ambiguity_detection: level,
            ..ScheduleBuildSettings::default()
        });
    }
}

#[test]
fn the_check_covers_every_schedule_and_fails_on_an_unordered_pair() {
    use bevy_ecs::prelude::*;
    #[derive(Resource, Default)]
    struct Counter(u32);
    fn a(mut c: ResMut<Counter>) {
        c.0 += 1;
    }
    fn b(mut c: ResMut<Counter>) {
        c.0 *= 2;
    }
    // Two systems that write the same resource, unordered, in `Last`: the check must panic.
    let mut app = App::new();
    app.init_resource::<Counter>()
        .add_systems(bevy_app::Last, (a, b));
    let caught = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| assert_unambiguous(app)));
    assert!(caught.is_err(), "an unordered pair in Last went unnoticed");
}

#[test]
fn the_grasping_app_orders_every_conflicting_pair() {
    let scene = load("grasp_egg");
    assert_unambiguous(build_app(&scene, "grasp_egg").expect("the app builds"));
}

#[test]
fn recording_and_playback_add_no_ambiguity() {
    let dir = tempfile::tempdir().unwrap();
    let scene = load("grasp_egg");
    let header = RecordingHeader {
        format: FORMAT_VERSION,
        tacpalm_version: "test".into(),
        origin: "grasp_egg".into(),
        scene: String::new(),
    };
    let mut app = build_app(&scene, "grasp_egg").expect("the app builds");
    app.add_plugins(RecorderPlugin::create(dir.path().join("a.tprec"), &header).unwrap());
    assert_unambiguous(app);

    let file = dir.path().join("b.tprec");
    run_scene(&RunArgs {
        scene: "scenes/default.ron".into(),
        seed: None,
        dry_run: false,
        record: Some(file.clone()),
    })
    .expect("the recorded run");
    let (reader, _) = RecordingReader::open(&file).unwrap();
    // Played through the scene it was recorded with.
    let recorded = load("default");
    let playback = build_playback_app(&recorded, "default", PlaybackPlugin::new(reader));
    assert_unambiguous(playback.expect("the playback app builds"));
}

#[test]
fn the_robot_app_orders_every_conflicting_pair() {
    let scene = load("robot_fake");
    assert_unambiguous(build_dry_run_app(&scene, "robot_fake").expect("the app builds"));
}

#[test]
fn the_robot_app_with_a_rendering_world_orders_every_conflicting_pair() {
    // Nothing listens on the port: the workers fail to connect, which is fine here.
    let mut scene = load("robot_fake");
    if let tacpalm::scene::WorldConfig::Mg400(robot) = &mut scene.world {
        robot.robot.host = std::net::Ipv4Addr::LOCALHOST.into();
        robot.robot.dashboard_port = 1;
    }
    assert_unambiguous(build_app(&scene, "robot_fake").expect("the app builds"));
}

/// The systems of every schedule of `app` (after a first frame) that may write component `T`,
/// by name; exclusive systems (bevy's own, which run with the whole world) aside.
fn writers_of<T: bevy_ecs::component::Component>(app: &mut App) -> Vec<String> {
    run_first_frame(app);
    let world = app.world();
    let id = world
        .component_id::<T>()
        .expect("the component is registered");
    let schedules = world.resource::<Schedules>();
    let mut names = Vec::new();
    for (_, schedule) in schedules.iter() {
        let Ok(systems) = schedule.systems_with_access() else {
            continue;
        };
        for (_, system) in systems {
            if system.access().is_exclusive() {
                continue;
            }
            let access = system.access().to_filtered_access_set();
            if access.combined_access().has_write(id) {
                names.push(bevy_ecs::system::System::name(system).to_string());
            }
        }
    }
    names
}

const ARM_OWNER: &str = "tacpalm_core::command::command_arm";

#[test]
fn one_system_writes_the_arm_command_in_every_app() {
    use tacpalm_core::ArmCommand;
    let grasping = load("grasp_egg");
    let mut app = build_app(&grasping, "grasp_egg").expect("the app builds");
    assert_eq!(writers_of::<ArmCommand>(&mut app), [ARM_OWNER]);
    let adjusting = load("adjust_egg");
    let mut app = build_app(&adjusting, "adjust_egg").expect("the app builds");
    assert_eq!(writers_of::<ArmCommand>(&mut app), [ARM_OWNER]);
    let robot = load("robot_fake");
    let mut app = build_dry_run_app(&robot, "robot_fake").expect("the app builds");
    assert_eq!(writers_of::<ArmCommand>(&mut app), [ARM_OWNER]);
}

#[test]
fn a_second_writer_of_the_arm_command_is_caught() {
    use bevy_ecs::prelude::*;
    use tacpalm_core::{Arm, ArmCommand, TacPalmSet};
    fn rogue_stop(mut arm: Query<&mut ArmCommand, With<Arm>>) {
        for mut command in &mut arm {
            *command = ArmCommand::stop();
        }
    }
    let scene = load("default");
    let mut app = build_app(&scene, "default").expect("the app builds");
    app.add_systems(bevy_app::Update, rogue_stop.in_set(TacPalmSet::Decide));
    let writers = writers_of::<ArmCommand>(&mut app);
    assert_eq!(writers.len(), 2, "{writers:?}");
    assert!(
        writers.iter().any(|w| w.ends_with("rogue_stop")),
        "{writers:?}"
    );
}

/// The systems of every per-frame schedule of `app` (after a first frame; the start-up
/// schedules aside) that are in no named set, bevy's own aside: each system of a frame should
/// say where in the frame it runs.
fn systems_outside_named_sets(app: &mut App) -> Vec<String> {
    use bevy_ecs::schedule::NodeId;
    use bevy_ecs::schedule::graph::Direction;
    run_first_frame(app);
    let schedules = app.world().resource::<Schedules>();
    let mut loose = Vec::new();
    for (label, schedule) in schedules.iter() {
        if format!("{label:?}").contains("Startup") {
            continue;
        }
        let graph = schedule.graph();
        let hierarchy = graph.hierarchy().graph();
        // True when `node` is, directly or through its parents, in a set with a name.
        let named = |node: NodeId| {
            let mut stack = vec![node];
            while let Some(n) = stack.pop() {
                for parent in hierarchy.neighbors_directed(n, Direction::Incoming) {
                    if let NodeId::Set(key) = parent
                        && let Some(set) = graph.system_sets.get(key)
                        && set.system_type().is_none()
                        && !set.is_anonymous()
                    {
                        return true;
                    }
                    stack.push(parent);
                }
            }
            false
        };
        let Ok(systems) = schedule.systems() else {
            continue;
        };
        for (key, system) in systems {
            let name = system.name().to_string();
            if !name.starts_with("bevy_") && !named(NodeId::System(key)) {
                loose.push(name);
            }
        }
    }
    loose
}

#[test]
fn every_system_of_every_app_is_in_a_named_set() {
    let dir = tempfile::tempdir().unwrap();
    let header = RecordingHeader {
        format: FORMAT_VERSION,
        tacpalm_version: "test".into(),
        origin: "grasp_egg".into(),
        scene: String::new(),
    };
    let scene = load("grasp_egg");
    let mut app = build_app(&scene, "grasp_egg").expect("the app builds");
    app.add_plugins(RecorderPlugin::create(dir.path().join("a.tprec"), &header).unwrap());
    assert_eq!(systems_outside_named_sets(&mut app), Vec::<String>::new());
    let robot = load("robot_fake");
    let mut app = build_dry_run_app(&robot, "robot_fake").expect("the app builds");
    assert_eq!(systems_outside_named_sets(&mut app), Vec::<String>::new());
    // A robot with synthetic frames: the workers fail to connect (nothing listens), which is
    // fine here.
    let mut rendering = load("robot_fake");
    if let tacpalm::scene::WorldConfig::Mg400(robot) = &mut rendering.world {
        robot.robot.host = std::net::Ipv4Addr::LOCALHOST.into();
        robot.robot.dashboard_port = 1;
    }
    let mut app = build_app(&rendering, "robot_fake").expect("the app builds");
    assert_eq!(systems_outside_named_sets(&mut app), Vec::<String>::new());
}

#[test]
fn a_system_outside_every_named_set_is_caught() {
    fn loose_system() {}
    let scene = load("default");
    let mut app = build_app(&scene, "default").expect("the app builds");
    app.add_systems(bevy_app::Update, loose_system);
    let loose = systems_outside_named_sets(&mut app);
    assert!(
        loose.iter().any(|s| s.ends_with("loose_system")),
        "{loose:?}"
    );
}
