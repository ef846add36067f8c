//! The clients against the fake controller, over 127.0.0.1 only, on free ports: commands,
//! motion seen in the feedback stream, and every injected fault ending in a clear error.

use std::time::{Duration, Instant};

use mg400::fake::{FakeConfig, FakeServer, Faults};
use mg400::{
    ClientError, Command, CommandClient, DobotError, FeedbackClient, RobotMode, ToolPose,
    motion_done,
};

const TIMEOUT: Duration = Duration::from_millis(500);

fn server(faults: Faults) -> FakeServer {
    FakeServer::start(FakeConfig {
        faults,
        ..FakeConfig::loopback_any_port()
    })
    .expect("the fake controller starts on free loopback ports")
}

fn pose(x: f64, y: f64, z: f64, r: f64) -> ToolPose {
    ToolPose { x, y, z, r }
}

#[test]
fn a_move_is_seen_in_the_feedback_until_it_is_done() {
    let fake = server(Faults::default());
    assert!(fake.dashboard.ip().is_loopback());
    let mut dash = CommandClient::connect(fake.dashboard, TIMEOUT).unwrap();
    let mut motion = CommandClient::connect(fake.motion, TIMEOUT).unwrap();
    let mut feedback = FeedbackClient::connect(fake.feedback, TIMEOUT).unwrap();
    dash.send(&Command::EnableRobot).unwrap();
    dash.send(&Command::SpeedFactor(50)).unwrap();
    dash.send(&Command::Do { index: 2, on: true }).unwrap();
    let target = pose(300.0, 40.0, -10.0, 5.0);
    motion.send(&Command::MovL(target)).unwrap();
    let start = Instant::now();
    let mut saw_running = false;
    let last = loop {
        let f = feedback.next_packet().unwrap();
        saw_running |= f.mode == RobotMode::Running;
        if motion_done(&f, &target, 0.01) {
            break f;
        }
        assert!(start.elapsed() < Duration::from_secs(5), "{f:?}");
    };
    assert!(saw_running);
    // Packets sent before the DO command may still have been queued; this one is after it.
    assert!(last.output(2), "{last:?}");
    let at = dash.send(&Command::GetPose).unwrap().numbers().unwrap();
    assert!((at[1] - 40.0).abs() < 1e-6, "{at:?}");
    // Sync on the motion port answers once the queue is empty.
    motion
        .send(&Command::MovL(pose(300.0, 0.0, -10.0, 5.0)))
        .unwrap();
    motion.send(&Command::Sync).unwrap();
    let at = dash.send(&Command::GetPose).unwrap().numbers().unwrap();
    assert!(at[1].abs() < 1e-6, "{at:?}");
}

#[test]
fn unknown_commands_and_bad_parameters_come_back_as_dobot_errors() {
    let fake = server(Faults::default());
    let mut dash = CommandClient::connect(fake.dashboard, TIMEOUT).unwrap();
    let mut motion = CommandClient::connect(fake.motion, TIMEOUT).unwrap();
    dash.send(&Command::EnableRobot).unwrap();
    let reply = dash.send_text("Mov(-500,100,200,150)").unwrap();
    assert_eq!(reply.echo, "Mov(-500,100,200,150)");
    assert_eq!(reply.check(), Err(DobotError::UnknownCommand));
    let err = motion
        .send(&Command::MovL(pose(900.0, 0.0, 0.0, 0.0)))
        .unwrap_err();
    assert!(
        matches!(
            err,
            ClientError::Dobot {
                error: DobotError::ParameterOutOfRange { param: 1 },
                ..
            }
        ),
        "{err}"
    );
    assert!(err.to_string().contains("-40001"), "{err}");
    // Lower case is accepted, as by the real controller.
    assert_eq!(dash.send_text("robotmode()").unwrap().values, vec!["5"]);
}

#[test]
fn an_error_mid_motion_shows_in_the_feedback_and_refuses_motion_until_cleared() {
    let fake = server(Faults {
        error_after_motion_ms: Some(80),
        ..Faults::default()
    });
    let mut dash = CommandClient::connect(fake.dashboard, TIMEOUT).unwrap();
    let mut motion = CommandClient::connect(fake.motion, TIMEOUT).unwrap();
    let mut feedback = FeedbackClient::connect(fake.feedback, TIMEOUT).unwrap();
    dash.send(&Command::EnableRobot).unwrap();
    motion
        .send(&Command::MovL(pose(300.0, 100.0, 0.0, 0.0)))
        .unwrap();
    let start = Instant::now();
    let f = loop {
        let f = feedback.next_packet().unwrap();
        if f.mode == RobotMode::Error {
            break f;
        }
        assert!(start.elapsed() < Duration::from_secs(5));
    };
    assert!(f.error && f.tool_actual[1] < 100.0);
    let err = motion
        .send(&Command::MovL(pose(300.0, 0.0, 0.0, 0.0)))
        .unwrap_err();
    assert!(
        matches!(
            err,
            ClientError::Dobot {
                error: DobotError::Alarm,
                ..
            }
        ),
        "{err}"
    );
    dash.send(&Command::ClearError).unwrap();
    assert_eq!(dash.send(&Command::RobotMode).unwrap().values, vec!["5"]);
}

#[test]
fn a_dropped_connection_is_reported_and_a_reconnect_works() {
    let fake = server(Faults {
        drop_after_commands: Some(2),
        ..Faults::default()
    });
    let mut dash = CommandClient::connect(fake.dashboard, TIMEOUT).unwrap();
    dash.send(&Command::EnableRobot).unwrap();
    dash.send(&Command::RobotMode).unwrap();
    let err = dash.send(&Command::RobotMode).unwrap_err();
    assert!(
        matches!(err, ClientError::Closed { .. } | ClientError::Io { .. }),
        "{err}"
    );
    dash.reconnect().unwrap();
    assert_eq!(dash.send(&Command::RobotMode).unwrap().values, vec!["5"]);
}

#[test]
fn stalled_feedback_times_out_with_the_address_and_wait() {
    let fake = server(Faults {
        stall_feedback_after: Some(3),
        ..Faults::default()
    });
    let mut feedback = FeedbackClient::connect(fake.feedback, Duration::from_millis(200)).unwrap();
    for _ in 0..3 {
        feedback.next_packet().unwrap();
    }
    let err = feedback.next_packet().unwrap_err();
    assert!(matches!(err, ClientError::Timeout { .. }), "{err}");
    assert!(err.to_string().contains("200 ms"), "{err}");
}

#[test]
fn nothing_listening_is_a_connect_error_that_says_what_to_check() {
    // Bind then drop a listener: its port is very likely free afterwards.
    let addr = std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap();
    let err = CommandClient::connect(addr, TIMEOUT).unwrap_err();
    assert!(err.to_string().contains("check the cable"), "{err}");
}

#[test]
fn an_endless_reply_is_cut_off_by_size_and_the_next_command_gets_its_own_reply() {
    let fake = server(Faults {
        stream_reply_to: Some("RobotMode"),
        ..Faults::default()
    });
    let mut dash = CommandClient::connect(fake.dashboard, TIMEOUT).unwrap();
    dash.send(&Command::EnableRobot).unwrap();
    let start = Instant::now();
    let err = dash.send(&Command::RobotMode).unwrap_err();
    assert!(start.elapsed() <= TIMEOUT, "{:?}", start.elapsed());
    assert!(
        matches!(
            err,
            ClientError::Oversized { .. } | ClientError::Timeout { .. }
        ),
        "{err}"
    );
    // Out of step: the next command opens a fresh connection and reads its own reply.
    assert_eq!(dash.send(&Command::RobotMode).unwrap().values, vec!["5"]);
}

#[test]
fn a_late_reply_times_out_and_is_never_taken_for_a_later_commands_reply() {
    // The first MovL's reply is fine; the second's comes 700 ms late, past the 500 ms
    // timeout (the fault names the first command of a name, so send one before).
    let fake = server(Faults {
        late_reply_to: Some(("MovL", 700)),
        ..Faults::default()
    });
    let mut dash = CommandClient::connect(fake.dashboard, TIMEOUT).unwrap();
    let mut motion = CommandClient::connect(fake.motion, TIMEOUT).unwrap();
    dash.send(&Command::EnableRobot).unwrap();
    let start = Instant::now();
    let err = motion
        .send(&Command::MovL(pose(300.0, 2.0, 0.0, 0.0)))
        .unwrap_err();
    let waited = start.elapsed();
    assert!(matches!(err, ClientError::Timeout { .. }), "{err}");
    assert!(waited < TIMEOUT + Duration::from_millis(100), "{waited:?}");
    std::thread::sleep(Duration::from_millis(300));
    // The stale `MovL` reply is on the old connection, which is gone; this one matches.
    motion
        .send(&Command::MovL(pose(300.0, 3.0, 0.0, 0.0)))
        .unwrap();
    assert!(motion.last_latency() < Duration::from_millis(100));
}

#[test]
fn a_feedback_stream_that_trickles_is_a_timeout() {
    // A server that sends one byte every 50 ms: each read succeeds, the packet never does.
    let listener = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let addr = listener.local_addr().unwrap();
    let server = std::thread::spawn(move || {
        let (mut s, _) = listener.accept().unwrap();
        for _ in 0..40 {
            if std::io::Write::write_all(&mut s, &[0]).is_err() {
                return;
            }
            std::thread::sleep(Duration::from_millis(50));
        }
    });
    let mut feedback = FeedbackClient::connect(addr, Duration::from_millis(300)).unwrap();
    let start = Instant::now();
    let err = feedback.next_packet().unwrap_err();
    assert!(matches!(err, ClientError::Timeout { .. }), "{err}");
    assert!(
        start.elapsed() < Duration::from_millis(450),
        "{:?}",
        start.elapsed()
    );
    drop(feedback);
    let _ = server.join();
}
