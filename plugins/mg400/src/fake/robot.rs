//! The fake controller's robot: a kinematic model that answers commands as the MG400 does
//! (replies, ErrorIDs, modes), moves at the commanded speed, and can be told to fail.

use std::collections::VecDeque;

use crate::command::ToolPose;
use crate::feedback::{Feedback, RobotMode};
use crate::workspace::{OutOfReach, Workspace};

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
const EMERGENCY_STOP_ALARM: i32 = 17;

/// Largest |r| a target may have, degrees.
const R_MAX_DEG: f64 = 360.0;

/// Dobot's ErrorIDs the fake controller answers with.
mod error_id {
    pub const NOT_EXECUTED: i32 = -1;
    pub const ALARM: i32 = -2;
    pub const UNKNOWN: i32 = -10000;
    pub const PARAM_COUNT: i32 = -20000;
    pub const PARAM_TYPE: i32 = -30000;
    pub const PARAM_RANGE: i32 = -40000;
}

/// The robot's state.
#[derive(Debug, Clone)]
pub struct FakeRobot {
    mode: RobotMode,
    pose: ToolPose,
    queue: VecDeque<ToolPose>,
    speed_factor: u8,
    outputs: u64,
    workspace: Workspace,
    max_speed_mm_s: f64,
    faults: Faults,
    moving_ms: f64,
    error_code: Option<i32>,
    lowest_z: f64,
    home: ToolPose,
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

    /// The faults it injects.
    pub fn faults(&self) -> Faults {
        self.faults
    }

    /// True while motions are queued or running.
    pub fn busy(&self) -> bool {
        !self.queue.is_empty()
    }

    /// The reply to one request `Name(params)` (any letter case), `ErrorID,{values},echo;`.
    pub fn handle(&mut self, request: &str) -> String {
        let echo = request.trim();
        let (id, values) = match split_request(echo) {
            Some((name, params)) => self.execute(&name.to_ascii_lowercase(), &params),
            None => (error_id::UNKNOWN, String::new()),
        };
        format!("{id},{{{values}}},{echo};")
    }

    fn execute(&mut self, name: &str, params: &[&str]) -> (i32, String) {
        let want = |n: usize| -> Result<Vec<f64>, i32> {
            if params.len() != n {
                return Err(error_id::PARAM_COUNT);
            }
            params
                .iter()
                .enumerate()
                .map(|(k, p)| {
                    p.trim()
                        .parse::<f64>()
                        .ok()
                        .filter(|v| v.is_finite())
                        .ok_or(error_id::PARAM_TYPE - (k as i32 + 1))
                })
                .collect()
        };
        let done = |r: Result<(), i32>| (r.err().unwrap_or(0), String::new());
        match name {
            "enablerobot" => done(want(0).map(|_| {
                if self.mode != RobotMode::Error {
                    self.mode = RobotMode::EnabledIdle;
                }
            })),
            "disablerobot" if self.faults.refuse_disable => (error_id::NOT_EXECUTED, String::new()),
            "disablerobot" => done(want(0).map(|_| {
                self.queue.clear();
                self.mode = RobotMode::Disabled;
            })),
            "emergencystop" => done(want(0).map(|_| {
                self.queue.clear();
                self.mode = RobotMode::Error;
                self.error_code = Some(EMERGENCY_STOP_ALARM);
            })),
            "clearerror" => done(want(0).map(|_| {
                self.error_code = None;
                if self.mode == RobotMode::Error {
                    self.mode = RobotMode::EnabledIdle;
                }
            })),
            "resetrobot" => done(want(0).map(|_| {
                if !self.faults.ignore_reset {
                    self.queue.clear();
                }
            })),
            "speedfactor" => done(want(1).and_then(|v| {
                let n = v[0];
                if n.fract() != 0.0 {
                    return Err(error_id::PARAM_TYPE - 1);
                }
                if !(1.0..=100.0).contains(&n) {
                    return Err(error_id::PARAM_RANGE - 1);
                }
                self.speed_factor = n as u8;
                Ok(())
            })),
            "do" | "tooldo" => done(want(2).and_then(|v| {
                let (index, state) = (v[0], v[1]);
                let max = if name == "do" { 24.0 } else { 2.0 };
                if !(index.fract() == 0.0 && (1.0..=max).contains(&index)) {
                    return Err(error_id::PARAM_RANGE - 1);
                }
                if state != 0.0 && state != 1.0 {
                    return Err(error_id::PARAM_RANGE - 2);
                }
                // Tool outputs are kept above the controller's 24.
                let bit = index as u32 - 1 + if name == "do" { 0 } else { 24 };
                if state == 1.0 {
                    self.outputs |= 1 << bit;
                } else {
                    self.outputs &= !(1 << bit);
                }
                Ok(())
            })),
            "robotmode" => match want(0) {
                Ok(_) => (0, self.mode.number().to_string()),
                Err(e) => (e, String::new()),
            },
            "getpose" => match want(0) {
                Ok(_) => {
                    let p = self.pose;
                    (
                        0,
                        format!(
                            "{:.6},{:.6},{:.6},{:.6},0.000000,0.000000",
                            p.x, p.y, p.z, p.r
                        ),
                    )
                }
                Err(e) => (e, String::new()),
            },
            "geterrorid" => match want(0) {
                Ok(_) => (
                    0,
                    match self.error_code {
                        Some(code) => format!("[[{code}],[],[],[],[],[],[]]"),
                        None => "[[],[],[],[],[],[],[]]".to_string(),
                    },
                ),
                Err(e) => (e, String::new()),
            },
            "movj" | "movl" => done(want(4).and_then(|v| self.queue_move(&v))),
            "sync" => done(want(0).map(|_| ())),
            _ => (error_id::UNKNOWN, String::new()),
        }
    }

    fn queue_move(&mut self, v: &[f64]) -> Result<(), i32> {
        match self.mode {
            RobotMode::Error => return Err(error_id::ALARM),
            RobotMode::Disabled => return Err(error_id::NOT_EXECUTED),
            _ => {}
        }
        let target = ToolPose {
            x: v[0],
            y: v[1],
            z: v[2],
            r: v[3],
        };
        // Dobot flags the parameter that is out of range: x for the reach, z for the height.
        match self.workspace.check(target.x, target.y, target.z) {
            Err(OutOfReach::Height { .. }) => return Err(error_id::PARAM_RANGE - 3),
            Err(_) => return Err(error_id::PARAM_RANGE - 1),
            Ok(()) => {}
        }
        if target.r.abs() > R_MAX_DEG {
            return Err(error_id::PARAM_RANGE - 4);
        }
        self.queue.push_back(target);
        Ok(())
    }

    /// Moves `dt_ms` milliseconds along the queue.
    pub fn step(&mut self, dt_ms: f64) {
        let Some(&target) = self.queue.front() else {
            if self.mode == RobotMode::Running {
                self.mode = RobotMode::EnabledIdle;
            }
            return;
        };
        if !matches!(self.mode, RobotMode::EnabledIdle | RobotMode::Running) {
            return;
        }
        self.mode = RobotMode::Running;
        self.moving_ms += dt_ms;
        if let Some(after) = self.faults.error_after_motion_ms
            && self.moving_ms >= after as f64
        {
            self.mode = RobotMode::Error;
            self.error_code = Some(22); // a collision-detected alarm
            self.queue.clear();
            return;
        }
        let speed = self.max_speed_mm_s * f64::from(self.speed_factor) / 100.0;
        let step = speed * dt_ms / 1000.0;
        let p = self.pose;
        let (dx, dy, dz) = (target.x - p.x, target.y - p.y, target.z - p.z);
        let dist = (dx * dx + dy * dy + dz * dz).sqrt();
        if dist <= step {
            self.pose = target;
            self.queue.pop_front();
            if self.queue.is_empty() {
                self.mode = RobotMode::EnabledIdle;
            }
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
        self.lowest_z = self.lowest_z.min(self.pose.z);
    }

    /// The feedback packet for now (`now_ms`: Unix ms), true to the robot's state.
    pub fn feedback(&self, now_ms: i64) -> Feedback {
        let p = self.pose;
        let target = self.queue.front().copied().unwrap_or(p);
        Feedback {
            digital_inputs: 0,
            digital_outputs: self.outputs,
            mode: self.mode,
            timestamp_ms: now_ms,
            speed_scaling: f64::from(self.speed_factor),
            joints_deg: [0.0; 6],
            tool_actual: [p.x, p.y, p.z, p.r, 0.0, 0.0],
            tool_target: [target.x, target.y, target.z, target.r, 0.0, 0.0],
            queue_running: self.busy(),
            enabled: !matches!(self.mode, RobotMode::Disabled),
            error: self.mode == RobotMode::Error,
            robot_type: 0,
        }
    }
}

/// `Name(p1,p2)` → (name, [p1, p2]); `None` if it is not of that shape.
fn split_request(text: &str) -> Option<(&str, Vec<&str>)> {
    let (name, rest) = text.split_once('(')?;
    let params = rest.strip_suffix(')')?;
    if name.is_empty() || !name.chars().all(|c| c.is_ascii_alphanumeric()) {
        return None;
    }
    let params = if params.trim().is_empty() {
        Vec::new()
    } else {
        params.split(',').collect()
    };
    Some((name, params))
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
