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
