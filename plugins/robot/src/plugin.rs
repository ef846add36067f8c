//! The MG400 plugin's systems: feedback in (before the frame), commands out (after it),
//! and wall-clock pacing (a real arm moves in real time).

use std::time::Instant;

use bevy_app::{App, First, Last, Plugin, Startup, Update};
use bevy_ecs::prelude::*;
use mg400::{RobotMode, ToolPose, motion_done};
use tacpalm_core::{
    Arm, ArmCommand, ArmPose, Clock, DepthLimit, Fault, FrameCaptured, FrameSet, Gripper,
    MotionDone, Pose, PumpCommand, SafeStop, TacPalmSet,
};

use mg400::Command;

use crate::stopper::ExitReport;
use crate::worker::{Event, ON_CONNECT, Request, Workers, commands_for, on_exit, start};
use crate::{Mg400Config, Mg400ConfigError};

/// Drives the MG400 (or the fake controller) as the app's arm and pump outputs. The world
/// that renders frames (the synthetic one, or a camera) is another plugin; this one spawns
/// nothing and expects an `Arm` entity.
#[derive(Debug, Clone)]
pub struct Mg400Plugin {
    config: Mg400Config,
    dry_run: bool,
    spawns_arm: bool,
}

impl Mg400Plugin {
    /// A plugin for these settings; fails on settings that cannot work.
    pub fn new(config: Mg400Config) -> Result<Self, Mg400ConfigError> {
        config.validate()?;
        Ok(Self {
            config,
            dry_run: false,
            spawns_arm: false,
        })
    }

    /// The same, spawning the `Arm` entity itself (when no world plugin does, as with a
    /// camera); its pose is the robot's from the first feedback on.
    pub fn spawning_arm(mut self) -> Self {
        self.spawns_arm = true;
        self
    }

    /// The same, but printing every command it would send (port and wire text) to stdout
    /// instead of connecting. Something else must move the `Arm` (the synthetic world's
    /// kinematic arm): no feedback arrives.
    pub fn dry_run(config: Mg400Config) -> Result<Self, Mg400ConfigError> {
        Ok(Self {
            dry_run: true,
            ..Self::new(config)?
        })
    }
}

/// Prints `commands` as a dry run shows them.
fn print_commands(commands: &[Command]) {
    for c in commands {
        println!("{:>5}  {}", c.port().number(), c.to_wire());
    }
}

#[derive(Resource)]
struct Link {
    config: Mg400Config,
    dry_run: Option<DryRun>,
    workers: Option<Workers>,
    /// The target last sent, and whether its arrival was announced.
    target: Option<Pose>,
    arrived: bool,
    valves: Option<PumpCommand>,
    in_error: bool,
    frame_started: Option<Instant>,
    last_frame: Option<Instant>,
    watchdog_tripped: bool,
    /// Commands refused before they went out (a target outside the workspace), reported with
    /// the next frame's feedback.
    refusals: Vec<String>,
}

/// The robot plugin's commands going out (in `TacPalmSet::Actuate`); an app with another
/// plugin acting in the same set (the synthetic world's hand) orders the two through it.
#[derive(SystemSet, Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct RobotActuation;

impl Plugin for Mg400Plugin {
    fn build(&self, app: &mut App) {
        app.insert_resource(Link {
            config: self.config,
            dry_run: self.dry_run.then(|| DryRun {
                config: self.config,
                speed_factor: None,
            }),
            workers: None,
            target: None,
            arrived: false,
            valves: None,
            in_error: false,
            frame_started: None,
            last_frame: None,
            watchdog_tripped: false,
            refusals: Vec::new(),
        })
        .add_systems(
            Update,
            (
                send_motion,
                send_pump_outputs,
                halt_on_safe_stop,
                share_depth_limit,
            )
                .chain()
                .in_set(TacPalmSet::Actuate)
                .in_set(RobotActuation),
        );
        if self.spawns_arm {
            app.add_systems(Startup, spawn_arm);
        }
        app.add_systems(First, read_feedback.in_set(FrameSet::Feedback));
        if self.dry_run {
            app.add_systems(Startup, print_connect);
        } else {
            app.add_systems(Startup, start_workers).add_systems(
                Last,
                (watch_frames, pace_to_wall_clock)
                    .chain()
                    .in_set(FrameSet::End),
            );
        }
    }
}

/// A dry run's printer: what would be sent on connecting, per request, and on exit.
struct DryRun {
    config: Mg400Config,
    speed_factor: Option<u8>,
}

impl DryRun {
    fn send(&mut self, request: Request) {
        print_commands(&commands_for(request, &mut self.speed_factor));
    }
}

fn spawn_arm(mut commands: Commands) {
    commands.spawn(Arm);
}

/// A dry run shows the connect sequence first.
fn print_connect() {
    print_commands(&ON_CONNECT);
}

impl Drop for DryRun {
    fn drop(&mut self) {
        print_commands(&on_exit(&self.config));
    }
}

impl Link {
    /// Hands `request` to the workers, or prints it in a dry run.
    fn send(&mut self, request: Request) {
        if let Some(dry) = &mut self.dry_run {
            dry.send(request);
        } else if let Some(w) = &self.workers {
            w.send(request);
        }
    }
}

/// When the arm was first halted after a fault (wall clock), if it was: from then on no
/// motion command went out. `None` without a robot, or before a halt.
pub fn halted_at(world: &World) -> Option<Instant> {
    let link = world.get_resource::<Link>()?;
    link.workers.as_ref()?.shared().lock().halted_at
}

/// Runs the robot's exit sequence now — motion cleared, pump outputs off, the robot disabled
/// if configured, each confirmed by the controller and then by its feedback — and says what
/// it left unsafe. `None` when the app drives no robot (or it was shut down already). Call it
/// once the app has stopped; dropping the app runs the same sequence, reporting only to the
/// log.
pub fn shut_down_robot(world: &mut World) -> Option<ExitReport> {
    let mut link = world.get_resource_mut::<Link>()?;
    let mut workers = link.workers.take()?;
    Some(workers.shut_down())
}

fn start_workers(mut link: ResMut<Link>) {
    let config = link.config;
    link.workers = Some(start(config));
    tracing::info!(host = %config.host, "MG400 workers started");
}

fn to_pose(t: &[f64; 6]) -> Pose {
    Pose::new(t[0], t[1], t[2], t[3])
}

fn to_tool(p: &Pose) -> ToolPose {
    ToolPose {
        x: p.x,
        y: p.y,
        z: p.z,
        r: p.yaw,
    }
}

/// Takes the newest feedback as the arm's pose; announces arrivals; reports faults (the
/// workers', and the commands refused last frame).
fn read_feedback(
    mut link: ResMut<Link>,
    mut arm: Single<&mut ArmPose, With<Arm>>,
    mut done: MessageWriter<MotionDone>,
    mut faults: MessageWriter<Fault>,
) {
    for reason in link.refusals.drain(..) {
        faults.write(Fault {
            source: "mg400",
            reason,
        });
    }
    let Some(workers) = &link.workers else { return };
    let mut newest = None;
    let mut reasons = Vec::new();
    for event in workers.events.try_iter() {
        match event {
            Event::Feedback(f) => newest = Some(f),
            Event::Fault(reason) => reasons.push(reason),
            Event::Warning(reason) => tracing::warn!("mg400: {reason}"),
        }
    }
    for reason in reasons {
        faults.write(Fault {
            source: "mg400",
            reason,
        });
    }
    let Some(f) = newest else { return };
    // A pose the robot cannot be at (the guard has already stopped the arm and said why) is
    // not taken as the arm's.
    if crate::guard::plausible_pose(&f, &link.config.workspace).is_ok() {
        arm.0 = to_pose(&f.tool_actual);
    }
    if f.mode == RobotMode::Error && !link.in_error {
        faults.write(Fault {
            source: "mg400",
            reason: "the robot went into error mode (alarm); read GetErrorID() for the Dobot error, clear it with ClearError() once safe".into(),
        });
    }
    link.in_error = f.mode == RobotMode::Error;
    let tolerance = link.config.arrival_tolerance_mm;
    if let Some(target) = link.target
        && !link.arrived
        && motion_done(&f, &to_tool(&target), tolerance)
    {
        link.arrived = true;
        done.write(MotionDone { pose: arm.0 });
    }
}

/// Sends a move when the commanded target changes, a stop when the command is cleared. The
/// controller queues motions, so a move that replaces one still running stops it first
/// (otherwise the old one — say, a descent to the floor — would run to its end). A target
/// outside the workspace is not sent: the arm stops, and a fault says why with the next
/// frame's feedback.
fn send_motion(
    mut link: ResMut<Link>,
    command: Single<&ArmCommand, With<Arm>>,
    stop: Res<SafeStop>,
) {
    let config = link.config;
    // After the safe stop latched, no motion goes out, whatever a later system asked.
    let wanted = command.target.filter(|_| !stop.is_stopped());
    let same = match (wanted, link.target) {
        (Some(a), Some(b)) => a.planar_distance(&b) < 1e-6 && a.z == b.z && a.yaw == b.yaw,
        (None, None) => true,
        _ => false,
    };
    if same {
        return;
    }
    let mut wanted = wanted;
    if let Some(to) = wanted
        && let Err(reason) = config.workspace.check(to.x, to.y, to.z)
    {
        link.refusals
            .push(format!("{reason}; not sent, arm stopped"));
        wanted = None;
    }
    // In a dry run nothing reports arrivals: every replacing move counts as replacing a
    // running one.
    let running = link.target.is_some() && !link.arrived;
    if running || wanted.is_none() {
        link.send(Request::Stop);
    }
    if let Some(to) = wanted {
        link.send(Request::Move {
            to: to_tool(&to),
            speed_factor: config.speed_factor(command.speed_mm_s),
        });
    }
    link.target = wanted;
    link.arrived = false;
}

/// Switches the pump box's outputs when the valve state changes.
fn send_pump_outputs(mut link: ResMut<Link>, valves: Option<Single<&PumpCommand, With<Gripper>>>) {
    let Some(valves) = valves else { return };
    let valves = **valves;
    if link.valves == Some(valves) {
        return;
    }
    let wiring = link.config.pump;
    let (inflate, vent) = match valves {
        PumpCommand::Inflate => (true, false),
        PumpCommand::Vent => (false, true),
        PumpCommand::Hold => (false, false),
    };
    // Close before open, so inflate and vent are never both on.
    let mut order = [(wiring.inflate_do, inflate), (wiring.vent_do, vent)];
    order.sort_by_key(|&(_, on)| on);
    for (index, on) in order {
        link.send(Request::Output { index, on });
    }
    link.valves = Some(valves);
}

/// Once the safe stop has latched, for any reason: the stop connection stops the arm and
/// switches the pump outputs off, without waiting behind commands on the other connection,
/// and the command worker sends no motion any more.
fn halt_on_safe_stop(link: Res<Link>, stop: Res<SafeStop>) {
    if stop.is_stopped()
        && let Some(w) = &link.workers
    {
        w.halt();
    }
}

/// Hands the contact plugin's depth limit to the feedback guard, which checks the measured
/// tool height against it on every packet.
fn share_depth_limit(link: Res<Link>, limit: Option<Res<DepthLimit>>) {
    let (Some(w), Some(limit)) = (&link.workers, limit) else {
        return;
    };
    w.shared().lock().inputs.lowest_z_mm = limit.lowest_z_mm;
}

/// True when the last palm frame (at `last`) is older than `limit_ms` at `now`.
pub(crate) fn frames_stalled(last: Instant, now: Instant, limit_ms: u64) -> bool {
    now.saturating_duration_since(last) > std::time::Duration::from_millis(limit_ms)
}

/// The frame watchdog: no new palm frame for too long stops the arm and switches the pump off.
fn watch_frames(
    mut link: ResMut<Link>,
    mut frames: MessageReader<FrameCaptured>,
    mut faults: MessageWriter<Fault>,
) {
    let Some(limit) = link.config.frame_watchdog_ms else {
        return;
    };
    let now = Instant::now();
    if frames.read().count() > 0 {
        link.last_frame = Some(now);
        link.watchdog_tripped = false;
        return;
    }
    let Some(last) = link.last_frame else { return };
    if link.watchdog_tripped || !frames_stalled(last, now, limit) {
        return;
    }
    link.watchdog_tripped = true;
    if let Some(w) = &link.workers {
        w.halt();
    }
    link.target = None;
    link.valves = Some(PumpCommand::Hold);
    faults.write(Fault {
        source: "mg400",
        reason: format!(
            "no new palm frame for {limit} ms: arm stopped, pump outputs off; check the camera"
        ),
    });
}

/// Keeps each frame at least one frame period long in wall-clock time.
fn pace_to_wall_clock(mut link: ResMut<Link>, clock: Res<Clock>) {
    let period = std::time::Duration::from_secs_f64(clock.step_s.max(0.0));
    if let Some(started) = link.frame_started {
        let spent = started.elapsed();
        if spent < period {
            std::thread::sleep(period - spent);
        }
    }
    link.frame_started = Some(Instant::now());
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Duration;

    #[test]
    fn the_watchdog_trips_only_past_its_limit() {
        let last = Instant::now();
        assert!(!frames_stalled(
            last,
            last + Duration::from_millis(400),
            500
        ));
        assert!(frames_stalled(last, last + Duration::from_millis(501), 500));
        // A clock that went backwards is no stall.
        assert!(!frames_stalled(last + Duration::from_millis(10), last, 500));
    }
}
