//! The robot path: the grasp strategy drives the MG400 plugin against the
//! fake controller on 127.0.0.1 (free ports), palm frames from the synthetic world at the pose
//! the controller reports; and each fault the fake injects (error mode mid-motion, a dropped
//! connection, stalled feedback, a move refused as out of range), like the z floor, ends the
//! run in the safe stop with the reason. Nothing but 127.0.0.1 is touched. These run in real
//! time (a few seconds each).

use mg400::ToolPose;
use mg400::fake::{FakeConfig, FakeServer, Faults};
use tacpalm::assemble::build_app;
use tacpalm::runner::{Outcome, RunReport, run_headless};
use tacpalm::scene::{FrameSource, RobotWorld, Scene, WorldConfig};
use tacpalm_core::SafeStop;
use tacpalm_sim::hand::Grip;
use tacpalm_strategy::Approach;

use crate::support::{self, asked_pose};

const GRASP: &str = "scenes/grasp_stability.ron";

/// The grasp-stability scene (its egg under the palm), touching and grasping without the
/// adjustment and holding 1 s, on the fake controller at `fake`.
fn robot_scene(fake: &FakeServer) -> Scene {
    let mut scene = support::robot_scene(GRASP, fake);
    let strategy = scene.strategy.as_mut().expect("a strategy");
    strategy.approach = Approach::Touch;
    strategy.grasp.as_mut().expect("a grasp").hold_s = 1.0;
    scene.max_duration_s = 20.0;
    scene
}

fn fake_at_start(scene_start: tacpalm_core::Pose, faults: Faults) -> FakeServer {
    support::fake_at(scene_start, faults)
}

fn start_pose() -> tacpalm_core::Pose {
    support::start_pose(GRASP)
}

/// Runs `scene`, then a second more (wall clock, the robot's own pace): the report, the
/// safe stop, and where the fake controller's arm was after the run and a second later.
fn run_then_watch(scene: &Scene, fake: &FakeServer) -> (RunReport, SafeStop, [f64; 2]) {
    let run = support::run_robot(scene, fake);
    (run.report, run.stop, run.z_after)
}

#[test]
fn the_grasp_strategy_touches_grasps_and_lifts_through_the_mg400_plugin() {
    let _machine = support::exclusive();
    let fake = fake_at_start(start_pose(), Faults::default());
    let scene = robot_scene(&fake);
    let report = run_headless(build_app(&scene, "robot").expect("the app builds"));
    assert_eq!(report.outcome, Outcome::Grasped, "{report:?}");
    let hold = report.hold.as_ref().expect("a hold record");
    assert!(matches!(hold.grip, Some(Grip::Carried(_))), "{hold:?}");
    assert!(report.max_indentation_mm.expect("sim") <= 4.0, "{report:?}");
    // The robot really went up by the lift.
    let at = asked_pose(&fake);
    assert!(at[2] > start_pose().z, "{at:?}");
}

#[test]
fn an_error_mid_motion_ends_the_run_with_the_reason() {
    let _machine = support::exclusive();
    let fake = fake_at_start(
        start_pose(),
        Faults {
            error_after_motion_ms: Some(300),
            ..Faults::default()
        },
    );
    let scene = robot_scene(&fake);
    let report = run_headless(build_app(&scene, "robot").expect("the app builds"));
    assert_eq!(report.outcome, Outcome::Failed, "{report:?}");
    assert!(
        report.faults.iter().any(|f| f.contains("error mode")),
        "{:?}",
        report.faults
    );
}

#[test]
fn a_dropped_command_connection_ends_the_run_safely_with_the_reason() {
    let _machine = support::exclusive();
    let fake = fake_at_start(
        start_pose(),
        Faults {
            drop_after_commands: Some(4),
            ..Faults::default()
        },
    );
    let (report, stop, z) = run_then_watch(&robot_scene(&fake), &fake);
    assert_eq!(report.outcome, Outcome::Failed, "{report:?}");
    let reason = stop.reason.expect("the safe stop latched");
    assert!(reason.starts_with("mg400: "), "{reason}");
    assert!(reason.contains("closed the connection"), "{reason}");
    assert!((z[0] - z[1]).abs() < 1e-6, "the arm kept moving: {z:?}");
}

#[test]
fn stalled_feedback_ends_the_run_safely_with_the_reason() {
    let _machine = support::exclusive();
    let fake = fake_at_start(
        start_pose(),
        Faults {
            stall_feedback_after: Some(20),
            ..Faults::default()
        },
    );
    let (report, stop, z) = run_then_watch(&robot_scene(&fake), &fake);
    assert_eq!(report.outcome, Outcome::Failed, "{report:?}");
    let reason = stop.reason.expect("the safe stop latched");
    assert!(reason.contains("no answer from the MG400"), "{reason}");
    assert!((z[0] - z[1]).abs() < 1e-6, "the arm kept moving: {z:?}");
}

#[test]
fn the_z_floor_holds_on_the_robot_path() {
    let _machine = support::exclusive();
    // No object under the palm: the descent goes on until the guard's floor, 3 mm down.
    let start = start_pose();
    let fake = fake_at_start(start, Faults::default());
    let mut scene = robot_scene(&fake);
    if let WorldConfig::Mg400(RobotWorld {
        frames: FrameSource::Sim(sim),
        ..
    }) = &mut scene.world
    {
        sim.object = None;
    }
    scene.contact.z_floor_mm = start.z - 3.0;
    let (report, stop, z) = run_then_watch(&scene, &fake);
    assert_eq!(report.outcome, Outcome::Failed, "{report:?}");
    let reason = stop.reason.expect("the safe stop latched");
    assert!(reason.contains("z floor"), "{reason}");
    assert!(
        z[1] >= start.z - 3.0 - 1e-6 && z[1] < start.z - 2.0,
        "the arm went to {z:?}, the floor is {}",
        start.z - 3.0
    );
    assert!((z[0] - z[1]).abs() < 1e-6, "the arm kept moving: {z:?}");
}

#[test]
fn a_move_the_controller_refuses_as_out_of_range_ends_the_run_safely() {
    let _machine = support::exclusive();
    // The plugin's own workspace is wider than the controller's, which stops 2 mm below the
    // start: the descent's move goes out and comes back refused (parameter out of range).
    let start = start_pose();
    let fake = FakeServer::start(FakeConfig {
        home: ToolPose {
            x: start.x,
            y: start.y,
            z: start.z,
            r: start.yaw,
        },
        workspace: mg400::Workspace {
            z_min_mm: start.z - 2.0,
            ..mg400::Workspace::default()
        },
        ..FakeConfig::loopback_any_port()
    })
    .expect("the fake controller starts");
    let scene = robot_scene(&fake);
    let (report, stop, z) = run_then_watch(&scene, &fake);
    assert_eq!(report.outcome, Outcome::Failed, "{report:?}");
    let reason = stop.reason.expect("the safe stop latched");
    assert!(reason.starts_with("mg400: `MovL("), "{reason}");
    assert!(z[1] >= start.z - 2.0 - 1e-6, "{z:?}");
    assert!((z[0] - z[1]).abs() < 1e-6, "the arm kept moving: {z:?}");
}

#[test]
fn no_controller_is_a_fault_that_says_what_to_check() {
    let _machine = support::exclusive();
    let fake = fake_at_start(start_pose(), Faults::default());
    let mut scene = robot_scene(&fake);
    drop(fake);
    if let WorldConfig::Mg400(robot) = &mut scene.world {
        robot.robot.timeout_ms = 200;
    }
    let report = run_headless(build_app(&scene, "robot").expect("the app builds"));
    assert_eq!(report.outcome, Outcome::Failed, "{report:?}");
    assert!(
        report.faults.iter().any(|f| f.contains("check the cable")),
        "{:?}",
        report.faults
    );
}
