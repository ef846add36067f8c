//! The guard's checks on hand-made packet streams.

use super::*;

fn settings() -> GuardSettings {
    GuardSettings {
        workspace: Workspace::default(),
        speed_limit_mm_s: 100.0,
        max_speed_mm_s: 300.0,
        max_packet_gap_ms: 100,
        reaction_ms: 50,
    }
}

fn packet(x: f64, z: f64, mode: RobotMode) -> Feedback {
    Feedback {
        digital_inputs: 0,
        digital_outputs: 0,
        mode,
        timestamp_ms: 0,
        speed_scaling: 10.0,
        joints_deg: [0.0; 6],
        tool_actual: [x, 0.0, z, 0.0, 0.0, 0.0],
        tool_target: [x, 0.0, z, 0.0, 0.0, 0.0],
        queue_running: false,
        enabled: true,
        error: false,
        robot_type: 0,
    }
}

fn armed() -> GuardInputs {
    GuardInputs {
        armed: true,
        ..GuardInputs::default()
    }
}

/// Feeds packets of a descent at `speed` mm/s from z = 0, every 8 ms, for `n` packets,
/// packet k seeing `inputs(k)`; the first breach and the packet index.
fn descend_with(
    guard: &mut Guard,
    inputs: impl Fn(usize) -> GuardInputs,
    speed: f64,
    n: usize,
    t0: Instant,
) -> Option<(usize, Breach)> {
    (0..n).find_map(|k| {
        let t = t0 + Duration::from_millis(8 * k as u64);
        let z = -speed * 0.008 * k as f64;
        guard
            .check(
                &settings(),
                &inputs(k),
                &packet(300.0, z, RobotMode::Running),
                t,
            )
            .err()
            .map(|b| (k, b))
    })
}

fn descend(
    guard: &mut Guard,
    inputs: &GuardInputs,
    speed: f64,
    n: usize,
    t0: Instant,
) -> Option<(usize, Breach)> {
    descend_with(guard, |_| *inputs, speed, n, t0)
}

#[test]
fn corrupt_poses_are_breaches() {
    let t = Instant::now();
    for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        let mut g = Guard::default();
        let e = g.check(
            &settings(),
            &armed(),
            &packet(bad, 0.0, RobotMode::EnabledIdle),
            t,
        );
        assert!(matches!(e, Err(Breach::NotFinite(_))), "{e:?}");
    }
    for (x, z) in [(1e300, 0.0), (0.0, 0.0), (300.0, -1e300)] {
        let mut g = Guard::default();
        let e = g.check(
            &settings(),
            &armed(),
            &packet(x, z, RobotMode::EnabledIdle),
            t,
        );
        assert!(matches!(e, Err(Breach::OutOfWorkspace(_))), "{e:?}");
    }
}

#[test]
fn jumps_slow_packets_and_overspeed_are_breaches() {
    let t = Instant::now();
    let ms = Duration::from_millis;
    let mut g = Guard::default();
    let s = settings();
    let i = armed();
    g.check(&s, &i, &packet(300.0, 0.0, RobotMode::Running), t)
        .unwrap();
    g.check(&s, &i, &packet(300.5, 0.0, RobotMode::Running), t + ms(8))
        .unwrap();
    let e = g.check(&s, &i, &packet(330.5, 0.0, RobotMode::Running), t + ms(16));
    assert!(matches!(e, Err(Breach::Jump { .. })), "{e:?}");
    let mut g = Guard::default();
    g.check(&s, &i, &packet(300.0, 0.0, RobotMode::Running), t)
        .unwrap();
    let e = g.check(&s, &i, &packet(300.0, 0.0, RobotMode::Running), t + ms(900));
    assert!(
        matches!(e, Err(Breach::SlowFeedback { gap_ms: 900, .. })),
        "{e:?}"
    );
    // 2 mm in 8 ms is 250 mm/s: within the arm's reach, over the 100 mm/s limit.
    let mut g = Guard::default();
    g.check(&s, &i, &packet(300.0, 0.0, RobotMode::Running), t)
        .unwrap();
    let e = g.check(&s, &i, &packet(302.0, 0.0, RobotMode::Running), t + ms(8));
    assert!(matches!(e, Err(Breach::TooFast { .. })), "{e:?}");
}

#[test]
fn a_disabled_or_unknown_mode_is_a_breach_once_the_robot_was_enabled() {
    let t = Instant::now();
    let mut g = Guard::default();
    let s = settings();
    // Still enabling: no breach.
    g.check(&s, &armed(), &packet(300.0, 0.0, RobotMode::Disabled), t)
        .unwrap();
    g.check(&s, &armed(), &packet(300.0, 0.0, RobotMode::EnabledIdle), t)
        .unwrap();
    for mode in [
        RobotMode::Disabled,
        RobotMode::Other(1 << 63),
        RobotMode::Other(10),
    ] {
        let e = g.check(&s, &armed(), &packet(300.0, 0.0, mode), t);
        assert!(matches!(e, Err(Breach::Mode(_))), "{e:?}");
    }
    // Disarmed for the exit sequence: disabling is expected.
    let idle = GuardInputs::default();
    assert!(
        g.check(&s, &idle, &packet(300.0, 0.0, RobotMode::Disabled), t)
            .is_ok()
    );
}

#[test]
fn the_depth_limit_trips_before_it_is_passed_when_a_descent_heads_past_it() {
    let t0 = Instant::now();
    let descent = ToolPose {
        x: 300.0,
        y: 0.0,
        z: -95.0,
        r: 0.0,
    };
    // Touched at z = -1: the limit is -5, and the acknowledged motion is still the
    // descent to the floor. At 5 mm/s with a 50 ms reaction the guard trips 0.25 mm early.
    let inputs = GuardInputs {
        lowest_z_mm: -5.0,
        acknowledged: Some((Some(descent), t0)),
        ..armed()
    };
    let (k, b) = descend(&mut Guard::default(), &inputs, 5.0, 200, t0).expect("a breach");
    let z = -5.0 * 0.008 * k as f64;
    assert!(
        matches!(
            b,
            Breach::TooDeep {
                predicted: true,
                ..
            }
        ),
        "{b:?}"
    );
    assert!((-5.0..=-4.7).contains(&z), "tripped at {z}");
    // A slow controller (a 950 ms reply) makes it trip almost 5 mm earlier.
    let slow = GuardInputs {
        reply_latency: Duration::from_millis(950),
        ..inputs
    };
    let (k, _) = descend(&mut Guard::default(), &slow, 5.0, 200, t0).expect("a breach");
    assert!(-5.0 * 0.008 * (k as f64) > -0.3, "tripped at packet {k}");
    // Arriving at a target on the limit is no breach: the arm stops there.
    let at_limit = GuardInputs {
        acknowledged: Some((Some(ToolPose { z: -5.0, ..descent }), t0)),
        ..inputs
    };
    assert!(descend(&mut Guard::default(), &at_limit, 5.0, 126, t0).is_none());
}

#[test]
fn moving_on_past_an_acknowledged_stop_or_target_is_disobeying() {
    let t0 = Instant::now();
    let floor = ToolPose {
        x: 300.0,
        y: 0.0,
        z: -95.0,
        r: 0.0,
    };
    let ms = |k: usize| t0 + Duration::from_millis(8 * k as u64);
    // Descending at 5 mm/s; the stop is acknowledged at packet 20 (z = -0.8) and ignored.
    let inputs = |k: usize| GuardInputs {
        acknowledged: Some(if k < 20 {
            (Some(floor), t0)
        } else {
            (None, ms(20))
        }),
        ..armed()
    };
    let mut g = Guard::default();
    let (k, b) = descend_with(&mut g, inputs, 5.0, 200, t0).expect("a breach");
    assert!(matches!(b, Breach::Disobeying { .. }), "{b:?}");
    // 0.25 mm of travel allowed (5 mm/s × 50 ms) and 0.3 mm of slack past -0.8.
    let z = -5.0 * 0.008 * k as f64;
    assert!((-1.45..=-1.3).contains(&z), "tripped at {z}");
    assert!(g.still_moving_after(&settings(), ms(20), ms(20) + Duration::from_millis(60)));
    assert!(!g.still_moving_after(&settings(), ms(20), ms(20) + Duration::from_millis(40)));
    // The same with a press target 1 mm below the stop point: it trips past the target.
    let press = |k: usize| GuardInputs {
        acknowledged: Some(if k < 20 {
            (Some(floor), t0)
        } else {
            (Some(ToolPose { z: -1.8, ..floor }), ms(20))
        }),
        ..armed()
    };
    let (k, b) = descend_with(&mut Guard::default(), press, 5.0, 200, t0).expect("a breach");
    assert!(matches!(b, Breach::Disobeying { .. }), "{b:?}");
    let z = -5.0 * 0.008 * k as f64;
    assert!((-2.2..=-2.1).contains(&z), "tripped at {z}");
}
