//! The stop connection: a dashboard connection of its own that carries only what makes the
//! robot safe — the halt (`ResetRobot()`, pump outputs off), the emergency stop, and the exit
//! sequence, each command checked and tried once more on a fresh connection if it fails.

use std::fmt;
use std::sync::Mutex;
use std::time::{Duration, Instant};

use crossbeam_channel::{Receiver, Sender};
use mg400::{ClientError, Command, CommandClient, RobotMode};

use crate::Mg400Config;
use crate::guard::STILL_MM_S;
use crate::worker::{Event, Shared, on_exit};

/// What the stop connection is asked to do.
#[derive(Debug)]
pub(crate) enum Order {
    /// `ResetRobot()`, then both pump outputs off.
    Halt,
    /// The stop did not take: `EmergencyStop()`, then `DisableRobot()`.
    EmergencyStop,
    /// The exit sequence; its report goes back on the channel.
    Exit(Sender<ExitReport>),
}

/// What the exit sequence left undone: each entry a plain-words warning. Empty: the robot
/// was left stopped, with the pump outputs off and (if configured) disabled — by the
/// controller's replies and by the feedback after them.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct ExitReport {
    /// What may have been left unsafe, and why.
    pub problems: Vec<String>,
}

impl ExitReport {
    /// Nothing was left unsafe.
    pub fn is_clean(&self) -> bool {
        self.problems.is_empty()
    }

    pub(crate) fn lost() -> Self {
        Self {
            problems: vec![
                "the exit sequence's thread is gone: the robot may still be enabled and the pump outputs on; check with `tacpalm doctor` and the pendant".into(),
            ],
        }
    }
}

impl fmt::Display for ExitReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.is_clean() {
            return write!(
                f,
                "robot left stopped, pump outputs off (and disabled if configured)"
            );
        }
        write!(f, "the robot may not be safe: {}", self.problems.join("; "))
    }
}

/// Where the exit sequence stands, for a signal handler that must say what is left when it
/// is told to give up on it.
static EXIT_LEFT: Mutex<Option<String>> = Mutex::new(None);

/// While an exit sequence runs: what of it is not yet confirmed, in words.
pub fn exit_in_progress() -> Option<String> {
    EXIT_LEFT.lock().unwrap_or_else(|e| e.into_inner()).clone()
}

fn set_exit_left(left: Option<String>) {
    *EXIT_LEFT.lock().unwrap_or_else(|e| e.into_inner()) = left;
}

/// The stop connection's thread: serves orders until the exit sequence has run.
pub(crate) fn run_stopper(
    config: Mg400Config,
    orders: Receiver<Order>,
    events: Sender<Event>,
    shared: Shared,
) {
    let [dash, ..] = config.addrs();
    // Opened at once, so a halt does not wait for a connection; reopened as needed.
    let mut client = CommandClient::connect(dash, config.timeout()).ok();
    let fault = |reason: String| {
        let _ = events.send(Event::Fault(reason));
    };
    while let Ok(order) = orders.recv() {
        match order {
            Order::Halt => {
                let reset = send_checked(&mut client, &config, &Command::ResetRobot);
                match reset {
                    Ok(()) => shared.lock().reset_acked = Some(Instant::now()),
                    Err(e) => fault(format!("stopping the arm: {e}")),
                }
                for index in [config.pump.inflate_do, config.pump.vent_do] {
                    let off = Command::Do { index, on: false };
                    if let Err(e) = send_checked(&mut client, &config, &off) {
                        fault(format!("switching pump output {index} off: {e}"));
                    }
                }
            }
            Order::EmergencyStop => {
                for command in [Command::EmergencyStop, Command::DisableRobot] {
                    if let Err(e) = send_checked(&mut client, &config, &command) {
                        fault(format!("the emergency stop: {e}"));
                    }
                }
            }
            Order::Exit(reply) => {
                let report = exit_sequence(&mut client, &config, &shared);
                set_exit_left(None);
                let _ = reply.send(report);
                return;
            }
        }
    }
}

/// Sends `command` on the stop connection, opening it if needed; on failure, once more on a
/// fresh connection.
fn send_checked(
    client: &mut Option<CommandClient>,
    config: &Mg400Config,
    command: &Command,
) -> Result<(), ClientError> {
    let [dash, ..] = config.addrs();
    let mut last = None;
    for _ in 0..2 {
        let c = match client {
            Some(c) => c,
            None => match CommandClient::connect(dash, config.timeout()) {
                Ok(c) => client.insert(c),
                Err(e) => {
                    last = Some(e);
                    continue;
                }
            },
        };
        match c.send(command) {
            Ok(_) => return Ok(()),
            Err(e) => {
                *client = None;
                last = Some(e);
            }
        }
    }
    Err(last.unwrap_or(ClientError::Closed { addr: dash }))
}

/// The exit sequence: each command checked by its reply, then the outcome checked by the
/// feedback that follows.
fn exit_sequence(
    client: &mut Option<CommandClient>,
    config: &Mg400Config,
    shared: &Shared,
) -> ExitReport {
    let commands = on_exit(config);
    // The controller ignored a stop during the run: the robot is not to be trusted as left.
    let mut problems: Vec<String> = shared.lock().escalation.take().into_iter().collect();
    for (k, command) in commands.iter().enumerate() {
        let left: Vec<String> = commands[k..].iter().map(Command::to_wire).collect();
        set_exit_left(Some(format!("not yet confirmed: {}", left.join(", "))));
        if let Err(e) = send_checked(client, config, command) {
            problems.push(format!("`{}` failed twice: {e}", command.to_wire()));
        }
        if *command == Command::ResetRobot {
            problems.extend(stop_if_still_moving(client, config, shared));
        }
    }
    set_exit_left(Some("waiting for the feedback to confirm the exit".into()));
    problems.extend(confirm_by_feedback(config, shared));
    ExitReport { problems }
}

/// After the exit's `ResetRobot()`: once the arm has had `reaction_ms` (and two packets) to
/// act on it, an arm still moving — or one whose motion the feedback cannot show — gets the
/// emergency stop.
fn stop_if_still_moving(
    client: &mut Option<CommandClient>,
    config: &Mg400Config,
    shared: &Shared,
) -> Option<String> {
    std::thread::sleep(Duration::from_millis(config.reaction_ms + 16));
    let speed = shared.lock().speed_mm_s;
    let why = if speed.is_nan() {
        "cannot confirm the arm stopped after ResetRobot(): the feedback shows no pose".to_string()
    } else if speed > STILL_MM_S {
        format!(
            "the arm still moved at {speed:.1} mm/s {} ms after ResetRobot() was acknowledged: the controller ignored the stop",
            config.reaction_ms
        )
    } else {
        return None;
    };
    let sent: Vec<String> = [Command::EmergencyStop, Command::DisableRobot]
        .iter()
        .map(|c| match send_checked(client, config, c) {
            Ok(()) => format!("{} sent", c.to_wire()),
            Err(e) => format!("{} failed: {e}", c.to_wire()),
        })
        .collect();
    Some(format!("{why}; {}", sent.join(", ")))
}

/// Waits a little for a packet sent after the exit sequence and says what it contradicts.
fn confirm_by_feedback(config: &Mg400Config, shared: &Shared) -> Vec<String> {
    let asked = Instant::now();
    let deadline = asked + Duration::from_millis(config.max_feedback_gap_ms.max(50) * 3);
    // Packets already in flight when the sequence ended may predate it: skip a few periods.
    let settle = Duration::from_millis(40);
    loop {
        let last = shared.lock().last_feedback;
        match last {
            Some((f, at)) if at >= asked + settle => {
                let mut out = Vec::new();
                if config.disable_on_exit && f.mode != RobotMode::Disabled {
                    out.push(format!(
                        "the robot is still enabled (feedback: mode {}); disable it on the pendant",
                        f.mode.number()
                    ));
                }
                for index in [config.pump.inflate_do, config.pump.vent_do] {
                    if f.output(index) {
                        out.push(format!(
                            "pump output DO{index} is still on (feedback); switch it off on the pendant"
                        ));
                    }
                }
                return out;
            }
            _ if Instant::now() > deadline => {
                return vec![
                    "no feedback after the exit sequence to confirm it: check the robot is disabled and the pump outputs are off".into(),
                ];
            }
            _ => std::thread::sleep(Duration::from_millis(5)),
        }
    }
}
