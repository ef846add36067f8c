//! Signals to the `tacpalm run` process on the robot path: SIGTERM, and Ctrl-C twice in quick
//! succession, each end with the arm stopped, the pump outputs off and the robot disabled.

#![cfg(all(target_os = "linux", target_env = "gnu"))]

use std::path::{Path, PathBuf};
use std::process::{Child, Stdio};
use std::time::Duration;

use mg400::fake::{FakeServer, Faults};
use mg400::{Command, CommandClient, FeedbackClient};
use tacpalm::scene::Scene;

use crate::support;

const SCENE: &str = "scenes/grasp_stability.ron";

/// Starts `tacpalm run` on the grasp scene driving `fake`, its scene written into `dir`.
fn spawn_run(fake: &FakeServer, dir: &Path) -> Child {
    // The scene, with its files' paths made absolute, written where the binary can read it.
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut scene = Scene::load(&root.join(SCENE)).expect("the scene");
    scene.world = support::robot_scene(SCENE, fake).world;
    scene.max_duration_s = 60.0;
    let path: PathBuf = dir.join("robot.ron");
    let text = ron::ser::to_string_pretty(&scene, ron::ser::PrettyConfig::default())
        .expect("the scene serialises");
    std::fs::write(&path, text).expect("the scene is written");
    std::process::Command::new(env!("CARGO_BIN_EXE_tacpalm"))
        .arg("run")
        .arg(&path)
        .stderr(Stdio::piped())
        .spawn()
        .expect("tacpalm runs")
}

fn signal(child: &Child, signal: libc::c_int) {
    // SAFETY: kill(2) on our own child's pid.
    unsafe {
        libc::kill(child.id() as libc::pid_t, signal);
    }
}

/// Once the child has connected, enabled and started moving.
fn wait_until_running(dash: &mut CommandClient) {
    for _ in 0..100 {
        if dash.send(&Command::RobotMode).unwrap().values == ["7"] {
            return;
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    panic!("the robot never started moving");
}

/// Disabled, and every output off, by the feedback (past packets queued before the exit).
fn assert_left_safe(fake: &FakeServer, dash: &mut CommandClient) {
    assert_eq!(dash.send(&Command::RobotMode).unwrap().values, vec!["4"]);
    let mut feedback = FeedbackClient::connect(fake.feedback, Duration::from_secs(1)).unwrap();
    let f = (0..50)
        .map(|_| feedback.next_packet().expect("a packet"))
        .last()
        .expect("one");
    assert_eq!(f.digital_outputs, 0, "{f:?}");
}

#[test]
fn sigterm_stops_the_arm_switches_the_pump_off_and_disables_the_robot() {
    let _machine = support::exclusive();
    let fake = support::fake_at(support::start_pose(SCENE), Faults::default());
    let dir = tempfile::tempdir().expect("a temp dir");
    let child = spawn_run(&fake, dir.path());
    let mut dash = CommandClient::connect(fake.dashboard, Duration::from_secs(1)).unwrap();
    wait_until_running(&mut dash);
    signal(&child, libc::SIGTERM);
    let out = child.wait_with_output().expect("it exits");
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("interrupted"), "{stderr}");
    assert_left_safe(&fake, &mut dash);
}

#[test]
fn a_second_ctrl_c_does_not_cut_the_exit_sequence_short() {
    let _machine = support::exclusive();
    // Every reply 40 ms late: the exit sequence takes a while, and the second Ctrl-C lands in
    // it or before it.
    let fake = support::fake_at(
        support::start_pose(SCENE),
        Faults {
            reply_delay_ms: 40,
            ..Faults::default()
        },
    );
    let dir = tempfile::tempdir().expect("a temp dir");
    let child = spawn_run(&fake, dir.path());
    let mut dash = CommandClient::connect(fake.dashboard, Duration::from_secs(1)).unwrap();
    wait_until_running(&mut dash);
    signal(&child, libc::SIGINT);
    std::thread::sleep(Duration::from_millis(50));
    signal(&child, libc::SIGINT);
    let out = child.wait_with_output().expect("it exits");
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("still making the robot safe"), "{stderr}");
    assert!(!stderr.contains("aborted"), "{stderr}");
    assert_left_safe(&fake, &mut dash);
}
