//! The robot path against a controller that misbehaves (issue 34): each case is the default
//! light-contact scene (touch-then-press on the 70 mm egg, frames from the synthetic world at
//! the pose the controller reports) driving the fake MG400 with one fault injected. Each must
//! end in the safe stop with the fault named, the measured palm within the 4 mm limit of the
//! contact (or above the floor), no motion command after the halt, and the exit sequence sent.

use mg400::fake::{FakeServer, Faults, FeedbackFault};
use tacpalm::runner::Outcome;
use tacpalm::scene::Scene;

use crate::support::{self, RobotRun, assert_safe_stop, assert_within_depth, robot_of};

const LIGHT: &str = "scenes/default.ron";
/// The scene's indentation limit past contact, and its z floor, mm.
const LIMIT_MM: f64 = 4.0;

fn fake(faults: Faults) -> FakeServer {
    support::fake_at(support::start_pose(LIGHT), faults)
}

fn scene(fake: &FakeServer) -> Scene {
    let mut scene = support::robot_scene(LIGHT, fake);
    scene.max_duration_s = 10.0;
    scene
}

fn run(faults: Faults) -> RobotRun {
    let fake = fake(faults);
    let scene = scene(&fake);
    let floor = scene.contact.z_floor_mm;
    let run = support::run_robot(&scene, &fake);
    assert_within_depth(&run, LIMIT_MM, floor);
    run
}

#[test]
fn an_endless_reply_to_the_stop_at_contact_is_cut_off_and_the_arm_halted() {
    let _machine = support::exclusive();
    let run = run(Faults {
        stream_reply_to: Some("ResetRobot"),
        ..Faults::default()
    });
    assert!(run.report.contact.is_some(), "{:?}", run.report);
    assert_safe_stop(&run, "without ending its reply");
}

#[test]
fn a_controller_that_acknowledges_the_stop_at_contact_and_keeps_moving_is_caught() {
    let _machine = support::exclusive();
    // The stop at contact is ignored: the arm runs on along its descent, past the press
    // target. The descent never aims below the depth limit, so the arm may also come to rest
    // at its old target; either way the fault is named and the palm stays within 4 mm.
    let run = run(Faults {
        ignore_reset: true,
        ..Faults::default()
    });
    assert!(run.report.contact.is_some(), "{:?}", run.report);
    assert_safe_stop(&run, "it is not obeying");
}

#[test]
fn a_stop_the_controller_ignores_mid_descent_becomes_the_emergency_stop() {
    let _machine = support::exclusive();
    // The feedback reports mode 10 (paused) once the arm has descended 1 mm, while it still
    // heads for the floor: the guard halts it, the controller ignores the ResetRobot(), and
    // the arm is still moving 50 ms later.
    let run = run(Faults {
        ignore_reset: true,
        feedback_fault: Some((0, FeedbackFault::Mode(10))),
        lie_after_travel_mm: Some(1.0),
        ..Faults::default()
    });
    assert_safe_stop(&run, "mode 10 (paused)");
    let exit = run.exit.as_ref().expect("an exit report").to_string();
    let all = format!("{} | {exit}", run.report.faults.join(" | "));
    assert!(all.contains("EmergencyStop()"), "{all}");
    assert!(
        run.received.iter().any(|r| r.text == "EmergencyStop()"),
        "{:?}",
        run.received
    );
}

#[test]
fn a_late_reply_is_a_fault_and_nothing_queued_behind_it_goes_out() {
    let _machine = support::exclusive();
    let run = run(Faults {
        late_reply_to: Some(("ResetRobot", 1600)),
        ..Faults::default()
    });
    assert_safe_stop(&run, "no answer from the MG400");
    // The press after the contact's stop was queued behind it: it must never go out.
    let first_reset = run
        .received
        .iter()
        .find(|r| r.text == "ResetRobot()")
        .expect("the stop at contact");
    let moves = run.received_after(first_reset.at);
    assert!(!moves.iter().any(|c| c.starts_with("MovL")), "{moves:?}");
}

/// A run whose feedback starts lying once the arm has descended 0.5 mm (so the robot has
/// been enabled and is moving, however loaded the machine).
fn lying(how: FeedbackFault) -> RobotRun {
    run(Faults {
        feedback_fault: Some((0, how)),
        lie_after_travel_mm: Some(0.5),
        ..Faults::default()
    })
}

#[test]
fn a_nan_or_infinite_tool_pose_is_a_fault() {
    let _machine = support::exclusive();
    for bad in [f64::NAN, f64::INFINITY] {
        let run = lying(FeedbackFault::ToolPose([bad, 0.0, -40.0, 0.0]));
        assert_safe_stop(&run, "not a finite pose");
    }
}

#[test]
fn an_absurd_or_zero_tool_pose_is_a_fault() {
    let _machine = support::exclusive();
    for pose in [[1e300, 0.0, -40.0, 0.0], [0.0; 4]] {
        let run = lying(FeedbackFault::ToolPose(pose));
        assert_safe_stop(&run, "outside the workspace");
    }
}

#[test]
fn a_30_mm_jump_between_packets_is_a_fault() {
    let _machine = support::exclusive();
    let run = lying(FeedbackFault::Jump(30.0));
    assert_safe_stop(&run, "faster than the MG400 can move");
}

#[test]
fn a_disabled_or_unknown_robot_mode_is_a_fault() {
    let _machine = support::exclusive();
    let run = lying(FeedbackFault::Mode(4));
    assert_safe_stop(&run, "mode 4 (disabled)");
    let run = lying(FeedbackFault::Mode(1 << 63));
    assert_safe_stop(&run, "mode 9223372036854775808 (unknown)");
}

#[test]
fn feedback_slower_than_the_gap_limit_is_a_fault() {
    let _machine = support::exclusive();
    let run = lying(FeedbackFault::PeriodMs(900));
    assert_safe_stop(&run, "the next feedback packet");
}

#[test]
fn replies_just_under_the_timeout_are_warned_of_then_a_fault() {
    let _machine = support::exclusive();
    let fake = fake(Faults {
        reply_delay_ms: 950,
        ..Faults::default()
    });
    let mut scene = scene(&fake);
    robot_of(&mut scene).timeout_ms = 1000;
    let floor = scene.contact.z_floor_mm;
    let run = support::run_robot(&scene, &fake);
    assert_within_depth(&run, LIMIT_MM, floor);
    assert_safe_stop(&run, "slow reply in a row");
}

#[test]
fn a_refused_disable_at_exit_is_reported_as_left_enabled() {
    let _machine = support::exclusive();
    let run = run(Faults {
        refuse_disable: true,
        ..Faults::default()
    });
    assert_eq!(run.report.outcome, Outcome::Contact, "{:?}", run.report);
    let exit = run.exit.expect("an exit report");
    let words = exit.to_string();
    assert!(!exit.is_clean(), "{words}");
    assert!(words.contains("DisableRobot()"), "{words}");
    assert!(words.contains("still enabled"), "{words}");
}

#[test]
fn fault_free_runs_under_cpu_load_stay_within_the_limit() {
    let _machine = support::exclusive();
    // Both cores busy beside the run (and the fake, and the other tests).
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let load: Vec<_> = (0..2)
        .map(|_| {
            let stop = stop.clone();
            std::thread::spawn(move || {
                let mut x = 0u64;
                while !stop.load(std::sync::atomic::Ordering::Relaxed) {
                    x = std::hint::black_box(x.wrapping_mul(6364136223846793005).wrapping_add(1));
                }
            })
        })
        .collect();
    let runs: Vec<RobotRun> = (0..2).map(|_| run(Faults::default())).collect();
    stop.store(true, std::sync::atomic::Ordering::Relaxed);
    for t in load {
        let _ = t.join();
    }
    for run in runs {
        assert_eq!(run.report.outcome, Outcome::Contact, "{:?}", run.report);
        assert!(run.report.faults.is_empty(), "{:?}", run.report.faults);
        assert!(
            run.exit.as_ref().is_some_and(|e| e.is_clean()),
            "{:?}",
            run.exit
        );
        eprintln!(
            "under load: contact at z {:.2} mm, lowest measured {:.2} mm, deepest true indentation {:?} mm",
            run.report.contact.map_or(f64::NAN, |c| c.pose.z),
            run.lowest_z_mm,
            run.report.max_indentation_mm
        );
    }
}
