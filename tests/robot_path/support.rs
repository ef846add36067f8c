//! Set-up for the robot-path tests: a scene of the synthetic world turned into a robot scene on
//! a fake controller on 127.0.0.1 (free ports), a run of it in real time, and what the fake
//! saw. Nothing but 127.0.0.1 is touched.

use std::net::{IpAddr, Ipv4Addr};
use std::path::Path;
use std::time::{Duration, Instant};

use mg400::fake::{FakeConfig, FakeServer, Faults, Received};
use mg400::{Command, CommandClient, ToolPose};
use tacpalm::assemble::build_app;
use tacpalm::runner::{RunReport, run_to_end};
use tacpalm::scene::{FrameSource, RobotWorld, Scene, WorldConfig};
use tacpalm_core::{Pose, SafeStop};
use tacpalm_robot::{ExitReport, Mg400Config};

/// The scene at `path` (a synthetic-world scene) driving the fake controller at `fake`.
pub fn robot_scene(path: &str, fake: &FakeServer) -> Scene {
    let mut scene = Scene::load(Path::new(path)).expect("the scene");
    let frames = scene.world.sim().expect("a synthetic world").clone();
    scene.world = WorldConfig::Mg400(RobotWorld {
        robot: Mg400Config {
            host: IpAddr::V4(Ipv4Addr::LOCALHOST),
            dashboard_port: fake.dashboard.port(),
            motion_port: fake.motion.port(),
            feedback_port: fake.feedback.port(),
            timeout_ms: 500,
            ..Mg400Config::default()
        },
        frames: FrameSource::Sim(Box::new(frames)),
        fixtures: None,
    });
    scene
}

/// The robot section of a robot scene, to change.
pub fn robot_of(scene: &mut Scene) -> &mut Mg400Config {
    match &mut scene.world {
        WorldConfig::Mg400(robot) => &mut robot.robot,
        _ => panic!("not a robot scene"),
    }
}

/// Where the scene at `path` starts the arm.
pub fn start_pose(path: &str) -> Pose {
    Scene::load(Path::new(path))
        .expect("the scene")
        .world
        .sim()
        .expect("a synthetic world")
        .arm_start
}

/// A fake controller with its tool at `start`, injecting `faults`.
pub fn fake_at(start: Pose, faults: Faults) -> FakeServer {
    FakeServer::start(FakeConfig {
        home: ToolPose {
            x: start.x,
            y: start.y,
            z: start.z,
            r: start.yaw,
        },
        faults,
        ..FakeConfig::loopback_any_port()
    })
    .expect("the fake controller starts")
}

/// What a robot run left behind.
#[derive(Debug)]
pub struct RobotRun {
    /// The run's report.
    pub report: RunReport,
    /// The safe stop.
    pub stop: SafeStop,
    /// When the arm was halted after a fault (wall clock).
    pub halted_at: Option<Instant>,
    /// The checked exit sequence.
    pub exit: Option<ExitReport>,
    /// Every command the fake received.
    pub received: Vec<Received>,
    /// The lowest the fake's tool truly went, mm.
    pub lowest_z_mm: f64,
    /// The tool's height after the run, and a second later, mm.
    pub z_after: [f64; 2],
}

impl RobotRun {
    /// Commands received after `at`, as text.
    pub fn received_after(&self, at: Instant) -> Vec<&str> {
        self.received
            .iter()
            .filter(|r| r.at > at)
            .map(|r| r.text.as_str())
            .collect()
    }
}

/// One robot run at a time in this binary: they run in real time, and a run beside another
/// (or beside the CPU-load test's busy threads) measures the machine, not the robot path.
static ONE_AT_A_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// Holds the machine for a real-time test (a poisoned lock from a failed test is fine).
pub fn exclusive() -> std::sync::MutexGuard<'static, ()> {
    ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner())
}

/// Runs `scene` in real time against `fake`, then runs the exit sequence and watches the arm
/// for a second. The caller holds [`exclusive`].
pub fn run_robot(scene: &Scene, fake: &FakeServer) -> RobotRun {
    let mut app = build_app(scene, "robot").expect("the app builds");
    let report = run_to_end(&mut app);
    let stop = app.world().resource::<SafeStop>().clone();
    let halted_at = tacpalm_robot::halted_at(app.world());
    let exit = tacpalm_robot::shut_down_robot(app.world_mut());
    drop(app);
    let before = fake.pose().z;
    std::thread::sleep(Duration::from_millis(1000));
    RobotRun {
        report,
        stop,
        halted_at,
        exit,
        received: fake.received(),
        lowest_z_mm: fake.lowest_z(),
        z_after: [before, fake.pose().z],
    }
}

/// The fake's tool pose, asked on its dashboard port like any client would.
pub fn asked_pose(fake: &FakeServer) -> Vec<f64> {
    let mut dash =
        CommandClient::connect(fake.dashboard, Duration::from_secs(1)).expect("the dashboard");
    dash.send(&Command::GetPose)
        .expect("a pose")
        .numbers()
        .expect("numbers")
}

/// A hostile run ended as the robot path promises: a safe stop naming `fault`, no motion
/// command after the halt, the exit sequence sent and the arm still.
pub fn assert_safe_stop(run: &RobotRun, fault: &str) {
    let reason = run.stop.reason.as_deref().unwrap_or("");
    let all = run.report.faults.join(" | ");
    assert!(
        reason.contains(fault) || all.contains(fault),
        "wanted a fault naming `{fault}`; safe stop: {reason}; faults: {all}"
    );
    let halted = run.halted_at.expect("the arm was halted");
    let after = run.received_after(halted);
    assert!(
        !after
            .iter()
            .any(|c| c.starts_with("MovL") || c.starts_with("MovJ")),
        "motion after the halt: {after:?}"
    );
    // The exit sequence, in order (an emergency stop may come between its steps).
    let exit = ["ResetRobot()", "DO(1,0)", "DO(2,0)", "DisableRobot()"];
    let from = after
        .iter()
        .rposition(|c| *c == exit[0])
        .unwrap_or_else(|| panic!("no exit sequence: {after:?}"));
    let rest: Vec<&str> = after[from..]
        .iter()
        .copied()
        .filter(|c| exit.contains(c))
        .collect();
    assert!(
        rest.ends_with(&exit[1..]) && after.last() == Some(&"DisableRobot()"),
        "the exit sequence: {after:?}"
    );
    assert!(
        (run.z_after[0] - run.z_after[1]).abs() < 1e-6,
        "the arm kept moving: {:?}",
        run.z_after
    );
}

/// The measured palm never went more than `limit_mm` below the declared contact (or, without
/// one, below `floor_mm`).
pub fn assert_within_depth(run: &RobotRun, limit_mm: f64, floor_mm: f64) {
    let lowest_allowed = run.report.contact.map_or(floor_mm, |c| c.pose.z - limit_mm);
    assert!(
        run.lowest_z_mm >= lowest_allowed - 1e-6,
        "the palm went to z {:.3} mm, {:.3} mm past the allowed {:.3}",
        run.lowest_z_mm,
        lowest_allowed - run.lowest_z_mm,
        lowest_allowed
    );
}
