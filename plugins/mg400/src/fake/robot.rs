//! The fake controller's robot: a kinematic model that answers commands as the MG400 does
//! (replies, ErrorIDs, modes), moves at the commanded speed, and can be told to fail.

use std::collections::VecDeque;

use super::kinematics;
use super::request;
use crate::command::ToolPose;
use crate::feedback::{Feedback, RobotMode};
use crate::workspace::Workspace;

/// Faults the fake controller injects, as asked: the ways a real controller, a network or a
/// hostile peer can misbehave, for testing the clients against them.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Faults {
    /// Enter error mode (9) after moving this long, ms (a collision mid-motion).
    pub error_after_motion_ms: Option<u64>,
    /// Close a command connection after it has answered this many commands.
    pub drop_after_commands: Option<usize>,
    /// Stop sending feedback after this many packets (the connection stays open).
    pub stall_feedback_after: Option<usize>,
    /// Answer the first command of this name (letter case aside, over every connection)
    /// with an endless stream of bytes and no `;`, until the client hangs up; the command is
    /// not carried out (the controller is wedged).
    pub stream_reply_to: Option<&'static str>,
    /// Write every reply this late, ms.
    pub reply_delay_ms: u64,
    /// Write the reply to the first command of this name this late: (name, ms).
    pub late_reply_to: Option<(&'static str, u64)>,
    /// Acknowledge `ResetRobot()` but let the motion queue run on (`EmergencyStop()` and
    /// `DisableRobot()` still stop it).
    pub ignore_reset: bool,
    /// Refuse `DisableRobot()` (ErrorID −1): the robot stays enabled.
    pub refuse_disable: bool,
    /// After this many packets, the feedback stream lies in this way.
    pub feedback_fault: Option<(usize, FeedbackFault)>,
    /// The feedback fault starts only once the tool is this far from home, mm (so a test
    /// can have it strike mid-motion whatever the machine's speed).
    pub lie_after_travel_mm: Option<f64>,
}

/// How the feedback stream lies (the robot itself moves as commanded).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum FeedbackFault {
    /// Report this tool pose (x, y, z mm, r °) instead of the real one: NaN, infinities,
    /// 1e300 or zeros.
    ToolPose([f64; 4]),
    /// Report the tool this far off in x, mm.
    Jump(f64),
    /// Report this robot mode number.
    Mode(u64),
    /// Send a packet every this many ms instead of every period.
    PeriodMs(u64),
}

/// The alarm code the fake raises on `EmergencyStop()`.
pub(super) const EMERGENCY_STOP_ALARM: i32 = 17;

/// The feedback's `RobotType` for the MG400 (Dobot's protocol documents: 1 = MG400,
/// 2 = M1 Pro).
pub const ROBOT_TYPE_MG400: u8 = 1;

/// Dobot's ErrorIDs the fake controller answers with.
pub(super) mod error_id {
    pub const NOT_EXECUTED: i32 = -1;
    pub const ALARM: i32 = -2;
    pub const UNKNOWN: i32 = -10000;
    pub const PARAM_COUNT: i32 = -20000;
    pub const PARAM_TYPE: i32 = -30000;
    pub const PARAM_RANGE: i32 = -40000;
}

/// What the dashboard's setting commands set (each for this session, as on the MG400).
#[derive(Debug, Clone, PartialEq)]
pub(super) struct Settings {
    /// `SpeedJ`, `SpeedL`, `AccJ`, `AccL`: percent (1–100).
    pub speed_j: f64,
    pub speed_l: f64,
    pub acc_j: f64,
    pub acc_l: f64,
    /// `CP`: percent (0–100).
    pub cp: f64,
    /// `User`, `Tool`: frame indices (0–9); every frame is the base / flange frame here.
    pub user: i64,
    pub tool: i64,
    /// `Arch` index (0–9), `LimZ` height (mm), `SetCollisionLevel` (0–5),
    /// `SetArmOrientation` (0/1).
    pub arch: i64,
    pub lim_z: Option<f64>,
    pub collision_level: i64,
    pub arm_orientation: i64,
    /// Payload from `EnableRobot(load,…)`, `PayLoad` / `SetPayLoad`: kg, kg·m², mm.
    pub load_kg: f64,
    pub inertia: f64,
    pub center_mm: [f64; 3],
}

impl Default for Settings {
    fn default() -> Self {
        Self {
            speed_j: 100.0,
            speed_l: 100.0,
            acc_j: 100.0,
            acc_l: 100.0,
            cp: 0.0,
            user: 0,
            tool: 0,
            arch: 0,
            lim_z: None,
            collision_level: 0,
            arm_orientation: 0,
            load_kg: 0.0,
            inertia: 0.0,
            center_mm: [0.0; 3],
        }
    }
}

/// A digital output a move sets on its way (`MovLIO`, `MovJIO`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct IoTrigger {
    /// 0: `distance` is a percentage of the path; 1: mm from the start (≥ 0) or from the
    /// target (< 0).
    pub mode: u8,
    pub distance: f64,
    /// Output bit (DO index − 1) and state.
    pub bit: u32,
    pub on: bool,
}

/// One entry of the motion queue.
#[derive(Debug, Clone, PartialEq)]
pub(super) enum Queued {
    /// Move in a straight line to `target` at `ratio` percent of the speed the speed factor
    /// allows; `io` outputs are set on the way (`start`: where the move began, once begun).
    Move {
        target: ToolPose,
        ratio: f64,
        io: Vec<IoTrigger>,
        start: Option<ToolPose>,
    },
    /// `wait(ms)`: hold the queue.
    Wait { left_ms: f64 },
}

/// A running `MoveJog`: the axis (0–3: x, y, z, r or J1–J4) and direction.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Jog {
    pub joint: bool,
    pub axis: usize,
    pub sign: f64,
}

/// Jog speeds at 100 % speed factor: Cartesian, mm/s (r: °/s), and joint, °/s. Dobot does
/// not document its jog speeds; these are the fake's.
pub(super) const JOG_MM_S: f64 = 50.0;
pub(super) const JOG_DEG_S: f64 = 20.0;

/// The robot's state.
#[derive(Debug, Clone)]
pub struct FakeRobot {
    pub(super) mode: RobotMode,
    pub(super) pose: ToolPose,
    pub(super) queue: VecDeque<Queued>,
    pub(super) speed_factor: u8,
    pub(super) outputs: u64,
    pub(super) workspace: Workspace,
    pub(super) max_speed_mm_s: f64,
    pub(super) faults: Faults,
    pub(super) moving_ms: f64,
    pub(super) error_code: Option<i32>,
    pub(super) lowest_z: f64,
    pub(super) home: ToolPose,
    pub(super) settings: Settings,
    pub(super) jog: Option<Jog>,
    pub(super) modbus: super::dashboard::Modbus,
}

impl FakeRobot {
    /// A disabled robot at `home`, with this workspace, linear speed at 100 % (mm/s) and
    /// faults.
    pub fn new(home: ToolPose, workspace: Workspace, max_speed_mm_s: f64, faults: Faults) -> Self {
        Self {
            mode: RobotMode::Disabled,
            pose: home,
            queue: VecDeque::new(),
            speed_factor: 100,
            outputs: 0,
            workspace,
            max_speed_mm_s,
            faults,
            moving_ms: 0.0,
            error_code: None,
            lowest_z: home.z,
            home,
            settings: Settings::default(),
            jog: None,
            modbus: Default::default(),
        }
    }

    /// How far the tool is from where it started, mm.
    pub fn travelled_mm(&self) -> f64 {
        let (p, h) = (self.pose, self.home);
        ((p.x - h.x).powi(2) + (p.y - h.y).powi(2) + (p.z - h.z).powi(2)).sqrt()
    }

    /// The lowest the tool has been since start, mm (what a test checks a depth limit on).
    pub fn lowest_z(&self) -> f64 {
        self.lowest_z
    }

    /// The tool's true pose now.
    pub fn pose(&self) -> ToolPose {
        self.pose
    }

    /// The joint angles now, degrees (J1–J4), as `GetAngle()` reports them.
    pub fn joints_deg(&self) -> [f64; 4] {
        kinematics::angles(self.pose)
    }

    /// The faults it injects.
    pub fn faults(&self) -> Faults {
        self.faults
    }

    /// True while motions are queued or running (a jog included).
    pub fn busy(&self) -> bool {
        !self.queue.is_empty() || self.jog.is_some()
    }

    /// The reply to one request `Name(params)` (any letter case), `ErrorID,{values},echo;`.
    pub fn handle(&mut self, request: &str) -> String {
        let echo = request.trim();
        let answer = match request::parse(echo) {
            Some((name, call)) => {
                let name = name.to_ascii_lowercase();
                self.dashboard(&name, &call)
                    .or_else(|| self.motion(&name, &call))
                    .unwrap_or(Err(error_id::UNKNOWN))
            }
            None => Err(error_id::UNKNOWN),
        };
        let (id, values) = match answer {
            Ok(values) => (0, values),
            Err(id) => (id, String::new()),
        };
        format!("{id},{{{values}}},{echo};")
    }

    /// The end of the queue: where the next queued move starts from.
    pub(super) fn queue_end(&self) -> ToolPose {
        self.queue
            .iter()
            .rev()
            .find_map(|q| match q {
                Queued::Move { target, .. } => Some(*target),
                Queued::Wait { .. } => None,
            })
            .unwrap_or(self.pose)
    }

    /// Moves `dt_ms` milliseconds along the queue (or the jog).
    pub fn step(&mut self, dt_ms: f64) {
        if self.jog.is_some() {
            self.step_jog(dt_ms);
            self.lowest_z = self.lowest_z.min(self.pose.z);
            return;
        }
        if self.queue.is_empty() {
            if self.mode == RobotMode::Running {
                self.mode = RobotMode::EnabledIdle;
            }
            return;
        }
        if !matches!(self.mode, RobotMode::EnabledIdle | RobotMode::Running) {
            return;
        }
        self.mode = RobotMode::Running;
        if let Some(Queued::Wait { left_ms }) = self.queue.front_mut() {
            *left_ms -= dt_ms;
            if *left_ms <= 0.0 {
                self.queue.pop_front();
            }
            return;
        }
        self.moving_ms += dt_ms;
        if let Some(after) = self.faults.error_after_motion_ms
            && self.moving_ms >= after as f64
        {
            self.mode = RobotMode::Error;
            self.error_code = Some(22); // a collision-detected alarm
            self.queue.clear();
            return;
        }
        self.step_move(dt_ms);
        self.lowest_z = self.lowest_z.min(self.pose.z);
    }

    fn step_move(&mut self, dt_ms: f64) {
        let p = self.pose;
        let speed_factor = f64::from(self.speed_factor);
        let Some(Queued::Move {
            target,
            ratio,
            io,
            start,
        }) = self.queue.front_mut()
        else {
            return;
        };
        let target = *target;
        let from = *start.get_or_insert(p);
        let speed = self.max_speed_mm_s * speed_factor / 100.0 * *ratio / 100.0;
        let step = speed * dt_ms / 1000.0;
        let (dx, dy, dz) = (target.x - p.x, target.y - p.y, target.z - p.z);
        let dist = (dx * dx + dy * dy + dz * dz).sqrt();
        let arrived = dist <= step;
        if arrived {
            self.pose = target;
        } else {
            let k = step / dist;
            let r_step = (target.r - p.r).clamp(-180.0 * dt_ms / 1000.0, 180.0 * dt_ms / 1000.0);
            self.pose = ToolPose {
                x: p.x + dx * k,
                y: p.y + dy * k,
                z: p.z + dz * k,
                r: p.r + r_step,
            };
        }
        // Outputs whose trigger point the tool has passed.
        let total = distance(from, target);
        let done = distance(from, self.pose);
        let mut fired = Vec::new();
        io.retain(|t| {
            let at = match t.mode {
                0 => total * t.distance / 100.0,
                _ if t.distance >= 0.0 => t.distance,
                _ => total + t.distance,
            };
            let pass = arrived || done >= at;
            if pass {
                fired.push(*t);
            }
            !pass
        });
        for t in fired {
            self.set_output(t.bit, t.on);
        }
        if arrived {
            self.queue.pop_front();
            if self.queue.is_empty() {
                self.mode = RobotMode::EnabledIdle;
            }
        }
    }

    /// Sets or clears one output bit.
    pub(super) fn set_output(&mut self, bit: u32, on: bool) {
        if on {
            self.outputs |= 1 << bit;
        } else {
            self.outputs &= !(1 << bit);
        }
    }

    /// The feedback packet for now (`now_ms`: Unix ms), true to the robot's state.
    pub fn feedback(&self, now_ms: i64) -> Feedback {
        let p = self.pose;
        let target = match self.queue.front() {
            Some(Queued::Move { target, .. }) => *target,
            _ => p,
        };
        let [j1, j2, j3, j4] = self.joints_deg();
        Feedback {
            digital_inputs: 0,
            digital_outputs: self.outputs,
            mode: self.mode,
            timestamp_ms: now_ms,
            speed_scaling: f64::from(self.speed_factor),
            joints_deg: [j1, j2, j3, j4, 0.0, 0.0],
            tool_actual: [p.x, p.y, p.z, p.r, 0.0, 0.0],
            tool_target: [target.x, target.y, target.z, target.r, 0.0, 0.0],
            queue_running: self.busy(),
            enabled: !matches!(self.mode, RobotMode::Disabled),
            error: self.mode == RobotMode::Error,
            robot_type: ROBOT_TYPE_MG400,
        }
    }
}

/// Straight-line distance between two poses' positions, mm.
pub(super) fn distance(a: ToolPose, b: ToolPose) -> f64 {
    ((a.x - b.x).powi(2) + (a.y - b.y).powi(2) + (a.z - b.z).powi(2)).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::reply::{DobotError, parse_reply};

    fn robot(faults: Faults) -> FakeRobot {
        FakeRobot::new(
            ToolPose {
                x: 300.0,
                y: 0.0,
                z: 0.0,
                r: 0.0,
            },
            Workspace::default(),
            300.0,
            faults,
        )
    }

    fn ask(r: &mut FakeRobot, text: &str) -> crate::reply::Reply {
        parse_reply(&r.handle(text)).expect("a well-formed reply")
    }

    #[test]
    fn answers_in_dobots_format_and_moves_once_enabled() {
        let mut r = robot(Faults::default());
        assert_eq!(
            ask(&mut r, "MovL(300,10,0,0)").check(),
            Err(DobotError::NotExecuted)
        );
        assert!(ask(&mut r, "enablerobot()").check().is_ok());
        assert_eq!(ask(&mut r, "RobotMode()").values, vec!["5"]);
        assert!(ask(&mut r, "SpeedFactor(10)").check().is_ok());
        assert!(
            ask(&mut r, "MovL(300.000000,30.000000,0.000000,0.000000)")
                .check()
                .is_ok()
        );
        for _ in 0..130 {
            r.step(8.0);
        }
        // 30 mm/s for 1 s: at the target, idle again.
        let f = r.feedback(0);
        assert!((f.tool_actual[1] - 30.0).abs() < 1e-9, "{f:?}");
        assert_eq!(f.mode, RobotMode::EnabledIdle);
        let pose = ask(&mut r, "GetPose()").numbers().unwrap();
        assert!((pose[1] - 30.0).abs() < 1e-6);
    }

    #[test]
    fn bad_requests_get_dobots_error_ids() {
        let mut r = robot(Faults::default());
        ask(&mut r, "EnableRobot()");
        assert_eq!(
            ask(&mut r, "Mov(1,2,3,4)").check(),
            Err(DobotError::UnknownCommand)
        );
        assert_eq!(
            ask(&mut r, "MovL(1,2,3)").check(),
            Err(DobotError::WrongParameterCount)
        );
        assert_eq!(
            ask(&mut r, "MovL(300,x,0,0)").check(),
            Err(DobotError::WrongParameterType { param: 2 })
        );
        assert_eq!(
            ask(&mut r, "MovL(900,0,0,0)").check(),
            Err(DobotError::ParameterOutOfRange { param: 1 })
        );
        assert_eq!(
            ask(&mut r, "SpeedFactor(0)").check(),
            Err(DobotError::ParameterOutOfRange { param: 1 })
        );
        assert!(ask(&mut r, "DO(2,1)").check().is_ok());
        assert!(r.feedback(0).digital_outputs & 0b10 != 0);
        assert_eq!(
            ask(&mut r, "garbage()").check(),
            Err(DobotError::UnknownCommand)
        );
    }

    #[test]
    fn an_injected_error_mid_motion_stops_it_until_cleared() {
        let mut r = robot(Faults {
            error_after_motion_ms: Some(100),
            ..Faults::default()
        });
        ask(&mut r, "EnableRobot()");
        ask(&mut r, "MovL(300,100,0,0)");
        for _ in 0..20 {
            r.step(8.0);
        }
        let f = r.feedback(0);
        assert_eq!(f.mode, RobotMode::Error);
        assert!(f.error && f.tool_actual[1] < 100.0);
        assert_eq!(
            ask(&mut r, "GetErrorID()").values,
            vec!["[[22],[],[],[],[],[],[]]"]
        );
        assert_eq!(
            ask(&mut r, "MovL(300,0,0,0)").check(),
            Err(DobotError::Alarm)
        );
        ask(&mut r, "ClearError()");
        assert_eq!(r.feedback(0).mode, RobotMode::EnabledIdle);
    }
}
