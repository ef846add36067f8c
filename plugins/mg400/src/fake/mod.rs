//! A fake MG400 controller on TCP: the dashboard, motion and feedback ports, speaking the
//! same protocol as the real one — requests without terminator, one write per reply ending
//! in `;` and echoing the command, 1440-byte feedback every 8 ms — over a kinematic
//! [`FakeRobot`], with faults to inject ([`Faults`]). For tests and `tacpalm fake-mg400`;
//! it binds where it is told (127.0.0.1 and the real ports by default).
//!
//! It answers what Dobot's own Python client (`Dobot-Arm/TCP-IP-4Axis-Python`,
//! `dobot_api.py`) sends, as Dobot's TCP/IP documents (`Dobot-Arm/TCP-IP-Protocol-4AXis`)
//! give the replies: `ErrorID,{values},Command();`, −10000 for a command that does not
//! exist, −20000 for a wrong parameter count, −3000N / −4000N for the type / range of
//! parameter N, −1 for one that cannot be carried out. Parameters are split at top-level
//! commas (`{…}` and `(…)` groups stay whole) and `Key=value` settings are read; both ports
//! answer every command (the real controller splits them by port).
//!
//! - **Modelled.** `EnableRobot` (0, 1 or 4 parameters: load ≤ 0.5 kg, centre ±500 mm),
//!   `DisableRobot`, `ClearError`, `ResetRobot`, `EmergencyStop`, `RobotMode` (4, 5, 7, 9;
//!   6 drag, 10 paused, 11 jogging), `SpeedFactor` (1–100), `GetPose` (`{x,y,z,r}`),
//!   `GetAngle` (`{J1,J2,J3,J4}` from [`kinematics`], an approximation of the arm),
//!   `GetErrorID`, `PositiveSolution` / `InverseSolution` (same kinematics, joint ranges
//!   checked), `DO` / `DOExecute` / `ToolDO` / `ToolDOExecute` / `DOGroup` (outputs in the
//!   feedback; queued and immediate forms both act at once), `DI` / `ToolDI` (read 0),
//!   `pause()` / `continue()`, `StartDrag` / `StopDrag` (mode 6, nobody drags), `wait(ms)`
//!   (holds the queue), Modbus (`ModbusCreate`, `ModbusClose`, `GetInBits`, `GetInRegs`,
//!   `GetCoils`, `SetCoils`, `GetHoldRegs`, `SetHoldRegs`: an in-memory slave per master,
//!   index 0 always open; writes read back, inputs read 0; no socket is opened); on the
//!   motion side `MovJ`, `MovL`, `JointMovJ`, `RelMovJ`, `RelMovL`, `RelMovJUser`,
//!   `RelMovLUser`, `RelJointMovJ`, `MovLIO` / `MovJIO` (outputs set when the tool passes
//!   the trigger), `Arc` (two straight segments through the middle point), `Circle` (both
//!   the document's `Circle(count,{P1},{P2})` and the client's `Circle(P1,P2,count)`; laps of
//!   start → P1 → P2 → start), `MoveJog` (J1–J4, x, y, z, r; stops at the workspace's edge),
//!   `Sync`, `SyncAll`. Every move runs in straight lines at the max speed × `SpeedFactor` ×
//!   its `SpeedJ` / `SpeedL` (its own setting, else the global one); accelerations are not
//!   modelled.
//! - **Accepted with range checks, stored, no effect.** `SpeedJ` / `SpeedL` (these do set
//!   the speed), `AccJ`, `AccL` (1–100), `CP` (0–100), `User`, `Tool`, `Arch` (0–9),
//!   `LimZ` (the workspace's z range), `PayLoad` / `SetPayLoad`, `SetCollisionLevel` (0–5),
//!   `SetArmOrientation` (0/1; M1 Pro only in Dobot's document); `User=` / `Tool=` /
//!   `AccJ=` / `AccL=` / `CP=` settings of moves and `GetPose`: every user and tool frame is
//!   the base / flange frame. `StopScript`, `PauseScript`, `ContinueScript`: no project runs.
//! - **Refused (−1).** `RunScript` (no projects are stored), `MovJExt` (no rail fitted).
//! - **Unknown (−10000).** What Dobot documents for its CR arms only and the MG400 document
//!   does not list: `PowerOn`, `BrakeControl`, `LoadSwitch`, `ServoJ`, `ServoP`,
//!   `StartTrace`, `StartPath`, `StartFCTrace`, `RelMovJTool`, `RelMovLTool`, `AO`, `AI`,
//!   `SetSafeSkin`, …; `Jump` (the client only prints it); and the MG400's 1.6 frame and
//!   pallet commands (`SetUser`, `CalcUser`, `SetTool`, `CalcTool`, `PalletCreate`,
//!   `GetPalletPose`), which Dobot's client does not send. What a real MG400 answers to
//!   these is not documented.
//!
//! The feedback packet reports `RobotType` 1 (the MG400 in Dobot's table) and the joint
//! angles at the `QActual` bytes.

mod dashboard;
pub mod kinematics;
mod motion;
#[cfg(test)]
mod official_client;
mod request;
mod robot;

use std::io::{ErrorKind, Read, Write};
use std::net::{IpAddr, Ipv4Addr, SocketAddr, TcpListener, TcpStream};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::thread::JoinHandle;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

pub use robot::{FakeRobot, Faults, FeedbackFault, ROBOT_TYPE_MG400};

pub use crate::workspace::Workspace;

use crate::command::ToolPose;

/// How the fake controller is set up.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FakeConfig {
    /// Address to bind (127.0.0.1 by default; never anything else in tests).
    pub host: IpAddr,
    /// Dashboard port (29999; 0: any free port).
    pub dashboard_port: u16,
    /// Motion port (30003; 0: any free port).
    pub motion_port: u16,
    /// Real-time feedback port (30004; 0: any free port).
    pub feedback_port: u16,
    /// Where the tool starts, robot base frame.
    pub home: ToolPose,
    /// Where targets may lie.
    pub workspace: Workspace,
    /// Linear speed at 100 % speed factor, mm/s (the MG400's: 300).
    pub max_speed_mm_s: f64,
    /// Faults to inject.
    pub faults: Faults,
    /// Feedback period, ms (Dobot: 8).
    pub feedback_period_ms: u64,
}

impl Default for FakeConfig {
    fn default() -> Self {
        Self {
            host: IpAddr::V4(Ipv4Addr::LOCALHOST),
            dashboard_port: 29999,
            motion_port: 30003,
            feedback_port: 30004,
            home: ToolPose {
                x: 300.0,
                y: 0.0,
                z: 0.0,
                r: 0.0,
            },
            workspace: Workspace::default(),
            max_speed_mm_s: 300.0,
            faults: Faults::default(),
            feedback_period_ms: 8,
        }
    }
}

impl FakeConfig {
    /// The default set-up on free ports of 127.0.0.1, for tests.
    pub fn loopback_any_port() -> Self {
        Self {
            dashboard_port: 0,
            motion_port: 0,
            feedback_port: 0,
            ..Self::default()
        }
    }
}

/// A running fake controller; stops when dropped.
#[derive(Debug)]
pub struct FakeServer {
    /// Bound dashboard address.
    pub dashboard: SocketAddr,
    /// Bound motion address.
    pub motion: SocketAddr,
    /// Bound feedback address.
    pub feedback: SocketAddr,
    stop: Arc<AtomicBool>,
    threads: Vec<JoinHandle<()>>,
    shared: Arc<Shared>,
}

/// A command as the fake controller received it.
#[derive(Debug, Clone, PartialEq)]
pub struct Received {
    /// When it was read.
    pub at: Instant,
    /// Its text, trimmed.
    pub text: String,
}

/// How long a blocked socket call waits before it looks at the stop flag.
const POLL: Duration = Duration::from_millis(20);

#[derive(Debug)]
struct Shared {
    robot: Mutex<FakeRobot>,
    stop: Arc<AtomicBool>,
    period: Duration,
    /// Commands received so far, over every connection.
    received: Mutex<Vec<Received>>,
}

impl Shared {
    fn robot(&self) -> MutexGuard<'_, FakeRobot> {
        // A handler that panicked mid-update leaves a usable robot: take it anyway.
        self.robot.lock().unwrap_or_else(|e| e.into_inner())
    }
    fn stopping(&self) -> bool {
        self.stop.load(Ordering::Relaxed)
    }
}

impl FakeServer {
    /// Binds the three ports and starts serving.
    pub fn start(config: FakeConfig) -> std::io::Result<Self> {
        let bind = |port| TcpListener::bind(SocketAddr::new(config.host, port));
        let (dash, motion, feedback) = (
            bind(config.dashboard_port)?,
            bind(config.motion_port)?,
            bind(config.feedback_port)?,
        );
        let stop = Arc::new(AtomicBool::new(false));
        let shared = Arc::new(Shared {
            robot: Mutex::new(FakeRobot::new(
                config.home,
                config.workspace,
                config.max_speed_mm_s,
                config.faults,
            )),
            stop: stop.clone(),
            period: Duration::from_millis(config.feedback_period_ms.max(1)),
            received: Mutex::new(Vec::new()),
        });
        let addrs = (
            dash.local_addr()?,
            motion.local_addr()?,
            feedback.local_addr()?,
        );
        let mut threads = Vec::new();
        let s = shared.clone();
        threads.push(std::thread::spawn(move || simulate(&s)));
        for (listener, serve) in [
            (dash, serve_commands as fn(TcpStream, Arc<Shared>)),
            (motion, serve_commands),
            (feedback, serve_feedback),
        ] {
            listener.set_nonblocking(true)?;
            let s = shared.clone();
            threads.push(std::thread::spawn(move || accept(listener, s, serve)));
        }
        Ok(Self {
            dashboard: addrs.0,
            motion: addrs.1,
            feedback: addrs.2,
            stop,
            threads,
            shared,
        })
    }

    /// Every command received so far, in order, over every connection.
    pub fn received(&self) -> Vec<Received> {
        self.shared
            .received
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .clone()
    }

    /// The lowest the tool has truly been, mm.
    pub fn lowest_z(&self) -> f64 {
        self.shared.robot().lowest_z()
    }

    /// The tool's true pose now.
    pub fn pose(&self) -> ToolPose {
        self.shared.robot().pose()
    }

    /// The robot's true mode and digital outputs now.
    pub fn state(&self) -> (crate::feedback::RobotMode, u64) {
        let f = self.shared.robot().feedback(0);
        (f.mode, f.digital_outputs)
    }
}

impl Drop for FakeServer {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        for t in self.threads.drain(..) {
            let _ = t.join();
        }
    }
}

fn simulate(shared: &Shared) {
    let dt = shared.period;
    while !shared.stopping() {
        shared.robot().step(dt.as_secs_f64() * 1000.0);
        std::thread::sleep(dt);
    }
}

fn accept(listener: TcpListener, shared: Arc<Shared>, serve: fn(TcpStream, Arc<Shared>)) {
    let mut handlers = Vec::new();
    while !shared.stopping() {
        match listener.accept() {
            Ok((stream, _)) => {
                let s = shared.clone();
                handlers.push(std::thread::spawn(move || serve(stream, s)));
            }
            Err(e) if e.kind() == ErrorKind::WouldBlock => std::thread::sleep(POLL),
            Err(_) => std::thread::sleep(POLL),
        }
    }
    for h in handlers {
        let _ = h.join();
    }
}

/// One command connection: requests end at the `)` that closes them; each gets one write (or, as the faults
/// say, a late one or an endless stream).
fn serve_commands(mut stream: TcpStream, shared: Arc<Shared>) {
    if stream.set_read_timeout(Some(POLL)).is_err() || stream.set_nonblocking(false).is_err() {
        return;
    }
    let faults = shared.robot().faults();
    let (mut buf, mut answered) = (Vec::<u8>::new(), 0usize);
    let mut chunk = [0u8; 1024];
    while !shared.stopping() {
        match stream.read(&mut chunk) {
            Ok(0) => return,
            Ok(n) => buf.extend_from_slice(&chunk[..n]),
            Err(e) if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut) => continue,
            Err(_) => return,
        }
        while let Some(end) = request::request_end(&buf) {
            let request: Vec<u8> = buf.drain(..=end).collect();
            let text = String::from_utf8_lossy(&request).trim().to_string();
            // Whether this is the first command of the stream fault's and the late fault's name.
            let (streamed, late) = {
                let mut log = shared.received.lock().unwrap_or_else(|e| e.into_inner());
                let first =
                    |name: &str| named(&text, name) && !log.iter().any(|r| named(&r.text, name));
                let streamed = faults.stream_reply_to.is_some_and(first);
                let late = faults.late_reply_to.filter(|(name, _)| first(name));
                log.push(Received {
                    at: Instant::now(),
                    text: text.clone(),
                });
                (streamed, late)
            };
            if streamed {
                stream_forever(&mut stream, &shared);
                return;
            }
            if named(&text, "Sync") || named(&text, "SyncAll") {
                while shared.robot().busy() && !shared.stopping() {
                    std::thread::sleep(shared.period);
                }
            }
            let reply = shared.robot().handle(&text);
            let delay = faults.reply_delay_ms + late.map_or(0, |(_, ms)| ms);
            sleep_unless_stopping(&shared, Duration::from_millis(delay));
            if stream.write_all(reply.as_bytes()).is_err() {
                return;
            }
            answered += 1;
            if faults.drop_after_commands.is_some_and(|n| answered >= n) {
                let _ = stream.shutdown(std::net::Shutdown::Both);
                return;
            }
        }
    }
}

/// True if `text` is a call of `name` (letter case aside).
fn named(text: &str, name: &str) -> bool {
    text.split('(')
        .next()
        .is_some_and(|n| n.trim().eq_ignore_ascii_case(name))
}

/// Sleeps `d`, waking early when the server stops.
fn sleep_unless_stopping(shared: &Shared, d: Duration) {
    let until = Instant::now() + d;
    while !shared.stopping() {
        let left = until.saturating_duration_since(Instant::now());
        if left.is_zero() {
            return;
        }
        std::thread::sleep(left.min(POLL));
    }
}

/// Writes bytes with no `;` until the client hangs up or the server stops.
fn stream_forever(stream: &mut TcpStream, shared: &Shared) {
    let junk = [b'7'; 256];
    while !shared.stopping() {
        if stream.write_all(&junk).is_err() {
            return;
        }
        std::thread::sleep(Duration::from_millis(1));
    }
}

/// One feedback connection: a packet every period, until the stall fault says stop; the
/// feedback fault makes it lie.
fn serve_feedback(mut stream: TcpStream, shared: Arc<Shared>) {
    let faults = shared.robot().faults();
    let mut sent = 0usize;
    while !shared.stopping() {
        let far_enough = faults
            .lie_after_travel_mm
            .is_none_or(|d| shared.robot().travelled_mm() >= d);
        let lying = faults
            .feedback_fault
            .filter(|&(after, _)| sent >= after && far_enough)
            .map(|(_, how)| how);
        if faults.stall_feedback_after.is_none_or(|n| sent < n) {
            let now_ms = SystemTime::now()
                .duration_since(UNIX_EPOCH)
                .map_or(0, |d| d.as_millis() as i64);
            let mut packet = shared.robot().feedback(now_ms);
            match lying {
                Some(FeedbackFault::ToolPose([x, y, z, r])) => {
                    packet.tool_actual[..4].copy_from_slice(&[x, y, z, r]);
                }
                Some(FeedbackFault::Jump(dx)) => packet.tool_actual[0] += dx,
                Some(FeedbackFault::Mode(m)) => {
                    packet.mode = crate::feedback::RobotMode::from_number(m)
                }
                Some(FeedbackFault::PeriodMs(_)) | None => {}
            }
            if stream.write_all(&packet.encode()).is_err() {
                return;
            }
            sent += 1;
        }
        let period = match lying {
            Some(FeedbackFault::PeriodMs(ms)) => Duration::from_millis(ms),
            _ => shared.period,
        };
        sleep_unless_stopping(&shared, period);
    }
}
