//! The worker threads. One sends the app's commands (dashboard and motion ports) in order; one
//! reads the feedback stream and runs the [`Guard`] on every packet; one holds a connection of
//! its own for stopping — the guard's halts, the safe stop's and the exit sequence — so a stop
//! never waits behind a command stuck on the other connection. All report as events instead
//! of blocking the app.

use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use crossbeam_channel::{Receiver, Sender, bounded, unbounded};
use mg400::{ClientError, Command, CommandClient, Feedback, FeedbackClient, ToolPose};

use crate::Mg400Config;
use crate::guard::{Guard, GuardInputs, GuardSettings};
use crate::stopper::{ExitReport, Order, run_stopper};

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
    /// Something is not right yet; the plain-words reason.
    Warning(String),
}

/// Robot links started and not yet shut down, in this process.
static LIVE: AtomicUsize = AtomicUsize::new(0);

/// How many robot links this process has open (a signal handler holds off while any is).
pub fn robots_connected() -> usize {
    LIVE.load(Ordering::Relaxed)
}

/// Replies slower than this share of the timeout are a warning; this many in a row, a fault.
const SLOW_SHARE: f64 = 0.5;
const SLOW_IN_A_ROW: u32 = 3;

/// What the threads share: the guard's inputs and the state of the stop.
#[derive(Debug, Default)]
pub(crate) struct Watch {
    pub(crate) inputs: GuardInputs,
    /// A stop was ordered: no motion command goes out any more.
    pub(crate) halted: bool,
    /// When the first stop was ordered (the exit sequence aside).
    pub(crate) halted_at: Option<Instant>,
    /// When the stop connection's `ResetRobot()` was acknowledged.
    pub(crate) reset_acked: Option<Instant>,
    /// The emergency stop was ordered.
    pub(crate) escalated: bool,
    /// Why the guard ordered it (the exit report repeats it: the app may have stopped
    /// reading faults by then).
    pub(crate) escalation: Option<String>,
    /// The app is stopping: the command worker sends nothing more.
    pub(crate) closing: bool,
    /// The newest packet and when it came.
    pub(crate) last_feedback: Option<(Feedback, Instant)>,
    /// The tool's measured speed over the last 40 ms or so, mm/s (0 before the first packet);
    /// NaN after a broken stream or a packet with no pose.
    pub(crate) speed_mm_s: f64,
}

/// The shared [`Watch`].
#[derive(Debug, Clone, Default)]
pub(crate) struct Shared(Arc<Mutex<Watch>>);

impl Shared {
    pub(crate) fn lock(&self) -> MutexGuard<'_, Watch> {
        // A thread that panicked mid-update leaves usable data: safety state must stay readable.
        self.0.lock().unwrap_or_else(|e| e.into_inner())
    }
}

/// The running workers; [`Workers::shut_down`] runs the exit sequence (dropping them does too).
pub(crate) struct Workers {
    requests: Option<Sender<Request>>,
    pub(crate) events: Receiver<Event>,
    orders: Sender<Order>,
    shared: Shared,
    stop: Arc<AtomicBool>,
    commands: Option<JoinHandle<()>>,
    others: Vec<JoinHandle<()>>,
    exit: Option<ExitReport>,
}

impl Workers {
    /// Hands `request` to the command worker.
    pub(crate) fn send(&self, request: Request) {
        if let Some(r) = &self.requests {
            let _ = r.send(request);
        }
    }

    /// Stops the arm on the stop connection and switches the pump outputs off; from now on
    /// no motion command is sent. Idempotent.
    pub(crate) fn halt(&self) {
        halt(&self.shared, &self.orders);
    }

    /// The guard's inputs, to update.
    pub(crate) fn shared(&self) -> &Shared {
        &self.shared
    }

    /// Runs the exit sequence once (motion cleared, pump outputs off, the robot disabled if
    /// configured, each checked against the controller's reply and then the feedback) and
    /// stops the threads; what was left unsafe, if anything.
    pub(crate) fn shut_down(&mut self) -> ExitReport {
        if let Some(report) = &self.exit {
            return report.clone();
        }
        {
            let mut w = self.shared.lock();
            w.closing = true;
            w.halted = true;
            w.inputs.armed = false;
        }
        // Closing the channel ends the command worker's loop; it sends nothing more.
        self.requests = None;
        if let Some(t) = self.commands.take() {
            let _ = t.join();
        }
        let (tx, rx) = bounded(1);
        let report = match self.orders.send(Order::Exit(tx)) {
            Ok(()) => rx.recv().unwrap_or_else(|_| ExitReport::lost()),
            Err(_) => ExitReport::lost(),
        };
        self.stop.store(true, Ordering::Relaxed);
        for t in self.others.drain(..) {
            let _ = t.join();
        }
        self.exit = Some(report.clone());
        LIVE.fetch_sub(1, Ordering::Relaxed);
        report
    }
}

impl Drop for Workers {
    fn drop(&mut self) {
        // Only a sequence nobody asked for is reported here; `shut_down`'s caller has its own.
        if self.exit.is_some() {
            return;
        }
        let report = self.shut_down();
        if !report.is_clean() {
            tracing::error!("{report}");
        }
    }
}

/// Orders the stop once; later calls do nothing.
fn halt(shared: &Shared, orders: &Sender<Order>) {
    let first = {
        let mut w = shared.lock();
        let first = !std::mem::replace(&mut w.halted, true);
        if first {
            w.halted_at = Some(Instant::now());
        }
        first
    };
    if first {
        let _ = orders.send(Order::Halt);
    }
}

/// Starts the three workers.
pub(crate) fn start(config: Mg400Config) -> Workers {
    let (requests, incoming) = unbounded();
    let (events, outgoing) = unbounded();
    let (orders, order_rx) = unbounded();
    let stop = Arc::new(AtomicBool::new(false));
    let shared = Shared::default();
    LIVE.fetch_add(1, Ordering::Relaxed);
    let commands = {
        let (events, shared, orders) = (events.clone(), shared.clone(), orders.clone());
        std::thread::spawn(move || command_worker(config, incoming, events, shared, orders))
    };
    let stopper = {
        let (events, shared) = (events.clone(), shared.clone());
        std::thread::spawn(move || run_stopper(config, order_rx, events, shared))
    };
    let feedback = {
        let (stop, shared, orders) = (stop.clone(), shared.clone(), orders.clone());
        std::thread::spawn(move || feedback_worker(config, events, shared, orders, stop))
    };
    Workers {
        requests: Some(requests),
        events: outgoing,
        orders,
        shared,
        stop,
        commands: Some(commands),
        others: vec![stopper, feedback],
        exit: None,
    }
}

struct Clients {
    dashboard: CommandClient,
    motion: CommandClient,
    speed_factor: Option<u8>,
    slow_in_a_row: u32,
}

/// Opens the dashboard and motion connections and sends the connect sequence.
fn connect(
    config: &Mg400Config,
    shared: &Shared,
    events: &Sender<Event>,
) -> Result<Clients, ClientError> {
    let [dash, motion, _] = config.addrs();
    let mut clients = Clients {
        dashboard: CommandClient::connect(dash, config.timeout())?,
        motion: CommandClient::connect(motion, config.timeout())?,
        speed_factor: None,
        slow_in_a_row: 0,
    };
    for command in &ON_CONNECT {
        send_one(config, &mut clients, command, shared, events)?;
    }
    Ok(clients)
}

fn command_worker(
    config: Mg400Config,
    requests: Receiver<Request>,
    events: Sender<Event>,
    shared: Shared,
    orders: Sender<Order>,
) {
    let fault = |e: &dyn std::fmt::Display| {
        let _ = events.send(Event::Fault(e.to_string()));
    };
    let mut clients = match connect(&config, &shared, &events) {
        Ok(c) => c,
        Err(e) => {
            fault(&e);
            halt(&shared, &orders);
            // Drain requests so senders never block, until the app stops.
            while requests.recv().is_ok() {}
            return;
        }
    };
    shared.lock().inputs.armed = true;
    while let Ok(request) = requests.recv() {
        let (halted, closing) = {
            let w = shared.lock();
            (w.halted, w.closing)
        };
        if closing || (halted && !allowed_after_halt(request)) {
            continue;
        }
        match execute(&config, &mut clients, request, &shared, &events) {
            Ok(()) => {}
            Err(e) => {
                // The connection is out of step or gone: nothing queued behind the failed
                // command may go out. The stop goes on the stop connection.
                fault(&e);
                halt(&shared, &orders);
            }
        }
    }
}

/// After a stop, only what makes the robot safer still goes out.
fn allowed_after_halt(request: Request) -> bool {
    matches!(request, Request::Stop | Request::Output { on: false, .. })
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

fn execute(
    config: &Mg400Config,
    clients: &mut Clients,
    request: Request,
    shared: &Shared,
    events: &Sender<Event>,
) -> Result<(), ClientError> {
    for command in commands_for(request, &mut clients.speed_factor) {
        // A stop ordered while this request waited: its motion must not go out.
        if matches!(command, Command::MovL(_)) && shared.lock().halted {
            return Ok(());
        }
        send_one(config, clients, &command, shared, events)?;
    }
    Ok(())
}

/// Sends one command on its port, notes how long the reply took, and tells the guard what
/// motion the controller acknowledged.
fn send_one(
    config: &Mg400Config,
    clients: &mut Clients,
    command: &Command,
    shared: &Shared,
    events: &Sender<Event>,
) -> Result<(), ClientError> {
    let client = match command.port() {
        mg400::Port::Motion => &mut clients.motion,
        mg400::Port::Dashboard => &mut clients.dashboard,
    };
    let sent = client.send(command);
    let latency = client.last_latency();
    note_latency(
        config,
        &mut clients.slow_in_a_row,
        command,
        latency,
        shared,
        events,
    )?;
    sent?;
    let acknowledged = match *command {
        Command::MovL(to) => Some(Some(to)),
        Command::ResetRobot => Some(None),
        _ => None,
    };
    if let Some(target) = acknowledged {
        shared.lock().inputs.acknowledged = Some((target, Instant::now()));
    }
    Ok(())
}

/// Keeps the guard's view of the controller's reply time; a slow reply is a warning, several
/// in a row a fault (an error returned).
fn note_latency(
    config: &Mg400Config,
    slow_in_a_row: &mut u32,
    command: &Command,
    latency: Duration,
    shared: &Shared,
    events: &Sender<Event>,
) -> Result<(), ClientError> {
    {
        let mut w = shared.lock();
        // The longest of the last reply and a decaying memory of earlier ones.
        w.inputs.reply_latency = latency.max(w.inputs.reply_latency.mul_f64(0.8));
    }
    let slow = latency.as_secs_f64() > config.timeout().as_secs_f64() * SLOW_SHARE;
    if !slow {
        *slow_in_a_row = 0;
        return Ok(());
    }
    *slow_in_a_row += 1;
    let words = format!(
        "the MG400 took {} ms to answer `{}` (timeout {} ms)",
        latency.as_millis(),
        command.to_wire(),
        config.timeout_ms
    );
    if *slow_in_a_row >= SLOW_IN_A_ROW {
        return Err(ClientError::Slow(format!(
            "{words}, the {SLOW_IN_A_ROW}rd slow reply in a row: a stop would act too late; check the network and the controller's load"
        )));
    }
    let _ = events.send(Event::Warning(words));
    Ok(())
}

fn guard_settings(config: &Mg400Config) -> GuardSettings {
    GuardSettings {
        workspace: config.workspace,
        speed_limit_mm_s: config.speed_limit_mm_s,
        max_speed_mm_s: config.max_speed_mm_s,
        max_packet_gap_ms: config.max_feedback_gap_ms,
        reaction_ms: config.reaction_ms,
    }
}

fn feedback_worker(
    config: Mg400Config,
    events: Sender<Event>,
    shared: Shared,
    orders: Sender<Order>,
    stop: Arc<AtomicBool>,
) {
    let [_, _, addr] = config.addrs();
    let settings = guard_settings(&config);
    let mut guard = Guard::default();
    let fault = |reason: String| {
        let _ = events.send(Event::Fault(reason));
    };
    while !stop.load(Ordering::Relaxed) {
        let mut client = match FeedbackClient::connect(addr, config.timeout()) {
            Ok(c) => c,
            Err(e) => {
                fault(e.to_string());
                halt(&shared, &orders);
                std::thread::sleep(Duration::from_millis(200));
                continue;
            }
        };
        client.set_packet_timeout(Duration::from_millis(config.max_feedback_gap_ms));
        while !stop.load(Ordering::Relaxed) {
            let f = match client.next_packet() {
                Ok(f) => f,
                Err(e) => {
                    // Unwatched, the arm's speed is unknown.
                    shared.lock().speed_mm_s = f64::NAN;
                    fault(e.to_string());
                    halt(&shared, &orders);
                    break;
                }
            };
            let now = Instant::now();
            if let Err(reason) = watch_packet(&settings, &mut guard, &shared, &orders, &f, now) {
                fault(reason);
            }
            if events.send(Event::Feedback(f)).is_err() {
                return;
            }
        }
    }
}

/// Runs the guard on one packet: a breach halts the arm (the reason returned, once); a stop
/// that did not take is escalated to the emergency stop.
fn watch_packet(
    settings: &GuardSettings,
    guard: &mut Guard,
    shared: &Shared,
    orders: &Sender<Order>,
    f: &Feedback,
    now: Instant,
) -> Result<(), String> {
    let (inputs, halted, reset_acked, escalated, closing) = {
        let mut w = shared.lock();
        w.last_feedback = Some((*f, now));
        (w.inputs, w.halted, w.reset_acked, w.escalated, w.closing)
    };
    let breach = guard.check(settings, &inputs, f, now);
    shared.lock().speed_mm_s = guard.speed_mm_s();
    if let Some(acked) = reset_acked
        && !escalated
        && guard.still_moving_after(settings, acked, now)
    {
        let why = format!(
            "the arm still moves at {:.1} mm/s {} ms after the controller acknowledged ResetRobot(): EmergencyStop() and DisableRobot() sent",
            guard.speed_mm_s(),
            now.saturating_duration_since(acked).as_millis()
        );
        {
            let mut w = shared.lock();
            w.escalated = true;
            w.escalation = Some(why.clone());
        }
        let _ = orders.send(Order::EmergencyStop);
        return Err(why);
    }
    match breach {
        // Once stopped (or stopping at exit) a breach adds nothing but noise.
        Err(b) if !halted && !closing => {
            halt(shared, orders);
            Err(format!("{b}; arm stopped, pump outputs off"))
        }
        _ => Ok(()),
    }
}
