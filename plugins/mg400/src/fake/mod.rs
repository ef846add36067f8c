//! A fake MG400 controller on TCP: the dashboard, motion and feedback ports, speaking the
//! same protocol as the real one — requests without terminator, one write per reply ending
//! in `;` and echoing the command, 1440-byte feedback every 8 ms — over a kinematic
//! [`FakeRobot`], with faults to inject ([`Faults`]). For tests and `tacpalm fake-mg400`;
//! it binds where it is told (127.0.0.1 and the real ports by default).

mod robot;

use std::io::{ErrorKind, Read, Write};
use std::net::{IpAddr, Ipv4Addr, SocketAddr, TcpListener, TcpStream};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::thread::JoinHandle;
use std::time::{Duration, SystemTime, UNIX_EPOCH};

pub use robot::{FakeRobot, Faults};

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
}

/// How long a blocked socket call waits before it looks at the stop flag.
const POLL: Duration = Duration::from_millis(20);

struct Shared {
    robot: Mutex<FakeRobot>,
    stop: Arc<AtomicBool>,
    period: Duration,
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
        })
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

/// One command connection: requests end at their `)`; each gets one write.
fn serve_commands(mut stream: TcpStream, shared: Arc<Shared>) {
    if stream.set_read_timeout(Some(POLL)).is_err() || stream.set_nonblocking(false).is_err() {
        return;
    }
    let drop_after = shared.robot().faults().drop_after_commands;
    let (mut buf, mut answered) = (Vec::<u8>::new(), 0usize);
    let mut chunk = [0u8; 1024];
    while !shared.stopping() {
        match stream.read(&mut chunk) {
            Ok(0) => return,
            Ok(n) => buf.extend_from_slice(&chunk[..n]),
            Err(e) if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut) => continue,
            Err(_) => return,
        }
        while let Some(end) = buf.iter().position(|&b| b == b')') {
            let request: Vec<u8> = buf.drain(..=end).collect();
            let text = String::from_utf8_lossy(&request).trim().to_string();
            if text.to_ascii_lowercase().starts_with("sync(") {
                while shared.robot().busy() && !shared.stopping() {
                    std::thread::sleep(shared.period);
                }
            }
            let reply = shared.robot().handle(&text);
            if stream.write_all(reply.as_bytes()).is_err() {
                return;
            }
            answered += 1;
            if drop_after.is_some_and(|n| answered >= n) {
                let _ = stream.shutdown(std::net::Shutdown::Both);
                return;
            }
        }
    }
}

/// One feedback connection: a packet every period, until the stall fault says stop.
fn serve_feedback(mut stream: TcpStream, shared: Arc<Shared>) {
    let stall_after = shared.robot().faults().stall_feedback_after;
    let mut sent = 0usize;
    while !shared.stopping() {
        if stall_after.is_none_or(|n| sent < n) {
            let now_ms = SystemTime::now()
                .duration_since(UNIX_EPOCH)
                .map_or(0, |d| d.as_millis() as i64);
            let packet = shared.robot().feedback(now_ms).encode();
            if stream.write_all(&packet).is_err() {
                return;
            }
            sent += 1;
        }
        std::thread::sleep(shared.period);
    }
}
