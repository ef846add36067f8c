//! The worker threads: one sends commands (dashboard and motion ports) as the systems ask,
//! one reads the feedback stream. Both report failures as events instead of blocking.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;
use std::time::Duration;

use crossbeam_channel::{Receiver, Sender, unbounded};
use mg400::{ClientError, Command, CommandClient, Feedback, FeedbackClient, ToolPose};

use crate::Mg400Config;

/// What the systems ask the command worker to do.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Request {
    /// A straight-line move at this speed factor.
    Move { to: ToolPose, speed_factor: u8 },
    /// Stop: clear the motion queue.
    Stop,
    /// Set a digital output.
    Output { index: u8, on: bool },
}

/// What the workers report.
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum Event {
    /// A packet from the feedback stream.
    Feedback(Feedback),
    /// Something failed; the plain-words reason.
    Fault(String),
}

/// The running workers; dropping it stops them (and disables the robot if configured).
pub(crate) struct Workers {
    pub(crate) requests: Sender<Request>,
    pub(crate) events: Receiver<Event>,
    stop: Arc<AtomicBool>,
    threads: Vec<JoinHandle<()>>,
}

impl Drop for Workers {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        // Closing the request channel ends the command worker's loop.
        let (dead, _) = unbounded();
        self.requests = dead;
        for t in self.threads.drain(..) {
            let _ = t.join();
        }
    }
}

/// Starts both workers.
pub(crate) fn start(config: Mg400Config) -> Workers {
    let (requests, incoming) = unbounded();
    let (events, outgoing) = unbounded();
    let stop = Arc::new(AtomicBool::new(false));
    let commands = {
        let events = events.clone();
        std::thread::spawn(move || command_worker(config, incoming, events))
    };
    let feedback = {
        let stop = stop.clone();
        std::thread::spawn(move || feedback_worker(config, events, stop))
    };
    Workers {
        requests,
        events: outgoing,
        stop,
        threads: vec![commands, feedback],
    }
}

struct Clients {
    dashboard: CommandClient,
    motion: CommandClient,
    speed_factor: Option<u8>,
}

fn connect(config: &Mg400Config) -> Result<Clients, ClientError> {
    let [dash, motion, _] = config.addrs();
    let mut dashboard = CommandClient::connect(dash, config.timeout())?;
    let motion = CommandClient::connect(motion, config.timeout())?;
    for command in &ON_CONNECT {
        dashboard.send(command)?;
    }
    Ok(Clients {
        dashboard,
        motion,
        speed_factor: None,
    })
}

fn command_worker(config: Mg400Config, requests: Receiver<Request>, events: Sender<Event>) {
    let fault = |e: &dyn std::fmt::Display| {
        let _ = events.send(Event::Fault(e.to_string()));
    };
    let mut clients = match connect(&config) {
        Ok(c) => c,
        Err(e) => {
            fault(&e);
            // Drain requests so senders never block, until the app stops.
            while requests.recv().is_ok() {}
            return;
        }
    };
    while let Ok(request) = requests.recv() {
        if let Err(e) = execute(&mut clients, request) {
            let closed = matches!(e, ClientError::Closed { .. } | ClientError::Io { .. });
            fault(&e);
            if closed
                && let Err(e) = clients
                    .dashboard
                    .reconnect()
                    .and(clients.motion.reconnect())
            {
                fault(&e);
            }
        }
    }
    // The app is stopping: leave the robot still, the pump safe, and (if asked) disabled.
    for command in on_exit(&config) {
        let _ = clients.dashboard.send(&command);
    }
}

/// The commands that carry out `request`, given the speed factor last sent (updated).
pub(crate) fn commands_for(request: Request, speed_factor: &mut Option<u8>) -> Vec<Command> {
    match request {
        Request::Move {
            to,
            speed_factor: wanted,
        } => {
            let mut out = Vec::with_capacity(2);
            if *speed_factor != Some(wanted) {
                out.push(Command::SpeedFactor(wanted));
                *speed_factor = Some(wanted);
            }
            out.push(Command::MovL(to));
            out
        }
        Request::Stop => vec![Command::ResetRobot],
        Request::Output { index, on } => vec![Command::Do { index, on }],
    }
}

/// What the robot is sent when the link opens.
pub(crate) const ON_CONNECT: [Command; 2] = [Command::ClearError, Command::EnableRobot];

/// What the robot is sent when the app stops: motion cleared, pump outputs off, and
/// (with `disable_on_exit`) disabled.
pub(crate) fn on_exit(config: &Mg400Config) -> Vec<Command> {
    let mut out = vec![Command::ResetRobot];
    for index in [config.pump.inflate_do, config.pump.vent_do] {
        out.push(Command::Do { index, on: false });
    }
    if config.disable_on_exit {
        out.push(Command::DisableRobot);
    }
    out
}

fn execute(clients: &mut Clients, request: Request) -> Result<(), ClientError> {
    for command in commands_for(request, &mut clients.speed_factor) {
        match command.port() {
            mg400::Port::Motion => clients.motion.send(&command)?,
            mg400::Port::Dashboard => clients.dashboard.send(&command)?,
        };
    }
    Ok(())
}

fn feedback_worker(config: Mg400Config, events: Sender<Event>, stop: Arc<AtomicBool>) {
    let [_, _, addr] = config.addrs();
    while !stop.load(Ordering::Relaxed) {
        let mut client = match FeedbackClient::connect(addr, config.timeout()) {
            Ok(c) => c,
            Err(e) => {
                let _ = events.send(Event::Fault(e.to_string()));
                std::thread::sleep(Duration::from_millis(200));
                continue;
            }
        };
        while !stop.load(Ordering::Relaxed) {
            match client.next_packet() {
                Ok(f) => {
                    if events.send(Event::Feedback(f)).is_err() {
                        return;
                    }
                }
                Err(e) => {
                    let _ = events.send(Event::Fault(e.to_string()));
                    break;
                }
            }
        }
    }
}
