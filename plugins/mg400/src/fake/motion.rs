//! The motion port's commands (30003), as Dobot's TCP/IP protocol documents them for the
//! MG400, and the jog. Every move is run as straight-line segments at the Cartesian speed
//! its ratio allows (see the [module documentation](super)).

use super::dashboard::ratio_of;
use super::kinematics;
use super::request::{Answer, Call};
use super::robot::{FakeRobot, IoTrigger, JOG_DEG_S, JOG_MM_S, Jog, Queued, error_id};
use crate::command::ToolPose;
use crate::feedback::RobotMode;
use crate::workspace::OutOfReach;

/// Largest |r| a target may have, degrees.
const R_MAX_DEG: f64 = 360.0;
/// Most digital output index a `MovLIO`/`MovJIO` group may set (Dobot: 1–24).
const IO_MAX: i64 = 24;

/// The optional settings of joint-interpolated and of linear moves, with their ranges.
const JOINT_SETTINGS: [(&str, f64, f64); 5] = [
    ("User", 0.0, 9.0),
    ("Tool", 0.0, 9.0),
    ("SpeedJ", 1.0, 100.0),
    ("AccJ", 1.0, 100.0),
    ("CP", 0.0, 100.0),
];
const LINEAR_SETTINGS: [(&str, f64, f64); 5] = [
    ("User", 0.0, 9.0),
    ("Tool", 0.0, 9.0),
    ("SpeedL", 1.0, 100.0),
    ("AccL", 1.0, 100.0),
    ("CP", 0.0, 100.0),
];

impl FakeRobot {
    /// The answer to a motion command, or `None` if `name` is not one.
    pub(super) fn motion(&mut self, name: &str, call: &Call) -> Option<Answer> {
        let joint = matches!(
            name,
            "movj" | "movjio" | "jointmovj" | "relmovj" | "relmovjuser" | "reljointmovj"
        );
        let (allowed, key, global) = if joint {
            (&JOINT_SETTINGS, "speedj", self.settings.speed_j)
        } else {
            (&LINEAR_SETTINGS, "speedl", self.settings.speed_l)
        };
        let r = match name {
            "movj" | "movl" => self.positional_move(call, 4, allowed, key, global, |p| p),
            "relmovj" | "relmovl" => {
                let from = self.queue_end();
                self.positional_move(call, 4, allowed, key, global, |d| offset(from, d))
            }
            // The offsets are along the user frame, which is the base frame in the fake.
            "relmovjuser" | "relmovluser" => {
                let from = self.queue_end();
                call.expect_positional(&[5])
                    .and_then(|()| call.int_in(4, 0, 9))
                    .and_then(|_| {
                        self.positional_move(call, 5, allowed, key, global, |d| offset(from, d))
                    })
            }
            "jointmovj" | "reljointmovj" => self.joint_move(name == "reljointmovj", call, global),
            "movlio" | "movjio" => self.io_move(call, allowed, key, global),
            "arc" => self.arc(call, global),
            "circle" => self.circle(call, global),
            "movejog" => self.move_jog(call),
            "sync" | "syncall" => call.expect(&[0]),
            // No extension axis (rail) is fitted to the fake.
            "movjext" => Err(error_id::NOT_EXECUTED),
            _ => return None,
        };
        Some(r.map(|()| String::new()))
    }

    /// A move to four positional numbers (mapped through `to`) with optional settings.
    fn positional_move(
        &mut self,
        call: &Call,
        count: usize,
        allowed: &[(&str, f64, f64)],
        key: &str,
        global: f64,
        to: impl Fn(ToolPose) -> ToolPose,
    ) -> Result<(), i32> {
        call.expect_positional(&[count])?;
        let settings = call.settings(allowed)?;
        let target = to(pose_at(call, 0)?);
        self.queue_move(target, ratio_of(&settings, key, global), Vec::new())
    }

    fn joint_move(&mut self, relative: bool, call: &Call, global: f64) -> Result<(), i32> {
        call.expect_positional(&[4])?;
        let settings = call.settings(&JOINT_SETTINGS[2..])?;
        let mut j = [call.num(0)?, call.num(1)?, call.num(2)?, call.num(3)?];
        if relative {
            let from = kinematics::angles(self.queue_end());
            for k in 0..4 {
                j[k] += from[k];
            }
        }
        kinematics::in_range(j).map_err(|k| error_id::PARAM_RANGE - k as i32)?;
        let target = kinematics::forward(j);
        self.queue_move(target, ratio_of(&settings, "speedj", global), Vec::new())
    }

    /// `MovLIO` / `MovJIO`: a target, then `{Mode,Distance,Index,Status}` groups.
    fn io_move(
        &mut self,
        call: &Call,
        allowed: &[(&str, f64, f64)],
        key: &str,
        global: f64,
    ) -> Result<(), i32> {
        if call.positional.len() < 5 {
            return Err(error_id::PARAM_COUNT);
        }
        let settings = call.settings(allowed)?;
        let target = pose_at(call, 0)?;
        let mut io = Vec::new();
        for k in 4..call.positional.len() {
            let g = call.group(k)?;
            let range = error_id::PARAM_RANGE - (k as i32 + 1);
            let [mode, distance, index, status] = g[..] else {
                return Err(range);
            };
            let fine = (mode == 0.0 && (0.0..=100.0).contains(&distance))
                || (mode == 1.0 && distance.is_finite());
            let index_ok = index.fract() == 0.0 && (1.0..=IO_MAX as f64).contains(&index);
            if !fine || !index_ok || !(status == 0.0 || status == 1.0) {
                return Err(range);
            }
            io.push(IoTrigger {
                mode: mode as u8,
                distance,
                bit: index as u32 - 1,
                on: status == 1.0,
            });
        }
        self.queue_move(target, ratio_of(&settings, key, global), io)
    }

    /// `Arc(P1,P2)`: run as two straight segments, through the middle point to the end.
    fn arc(&mut self, call: &Call, global: f64) -> Result<(), i32> {
        call.expect_positional(&[8])?;
        let settings = call.settings(&LINEAR_SETTINGS)?;
        let (mid, end) = (pose_at(call, 0)?, pose_at(call, 4)?);
        self.check_target(mid, 0)?;
        self.check_target(end, 4)?;
        let ratio = ratio_of(&settings, "speedl", global);
        self.queue_move(mid, ratio, Vec::new())?;
        self.queue_move(end, ratio, Vec::new())
    }

    /// `Circle`: Dobot's document writes `Circle(count,{P1},{P2})`, the Python client
    /// `Circle(P1,P2,count)` (nine numbers); either is run as `count` laps of the triangle
    /// start → P1 → P2 → start.
    fn circle(&mut self, call: &Call, global: f64) -> Result<(), i32> {
        let settings = call.settings(&LINEAR_SETTINGS)?;
        let (count, p1, p2, at) = match call.positional.len() {
            3 => {
                let g = |k| -> Result<ToolPose, i32> {
                    match call.group(k)?[..] {
                        [x, y, z, r] => Ok(ToolPose { x, y, z, r }),
                        _ => Err(error_id::PARAM_RANGE - (k as i32 + 1)),
                    }
                };
                (
                    call.int_in(0, 1, i64::from(u16::MAX))?,
                    g(1)?,
                    g(2)?,
                    [1, 2],
                )
            }
            9 => (
                call.int_in(8, 1, i64::from(u16::MAX))?,
                pose_at(call, 0)?,
                pose_at(call, 4)?,
                [0, 4],
            ),
            _ => return Err(error_id::PARAM_COUNT),
        };
        self.check_target(p1, at[0])?;
        self.check_target(p2, at[1])?;
        let (start, ratio) = (self.queue_end(), ratio_of(&settings, "speedl", global));
        for _ in 0..count {
            for p in [p1, p2, start] {
                self.queue_move(p, ratio, Vec::new())?;
            }
        }
        Ok(())
    }

    /// `MoveJog(axis,…)` starts a jog; `MoveJog()` or any other axis text stops it.
    fn move_jog(&mut self, call: &Call) -> Result<(), i32> {
        call.settings(&[
            ("CoordType", 0.0, 2.0),
            ("User", 0.0, 9.0),
            ("Tool", 0.0, 9.0),
        ])?;
        call.expect_positional(&[0, 1])?;
        let axis = call.positional.first().map(|a| a.to_ascii_lowercase());
        let jog = axis.as_deref().and_then(|a| {
            let (name, sign) = match (a.strip_suffix('+'), a.strip_suffix('-')) {
                (Some(n), _) => (n, 1.0),
                (_, Some(n)) => (n, -1.0),
                _ => return None,
            };
            let (joint, axis) = match name {
                "x" => (false, 0),
                "y" => (false, 1),
                "z" => (false, 2),
                "r" => (false, 3),
                "j1" => (true, 0),
                "j2" => (true, 1),
                "j3" => (true, 2),
                "j4" => (true, 3),
                _ => return None,
            };
            Some(Jog { joint, axis, sign })
        });
        let Some(jog) = jog else {
            self.stop_jog();
            return Ok(());
        };
        self.can_move()?;
        self.jog = Some(jog);
        self.mode = RobotMode::Other(11);
        Ok(())
    }

    pub(super) fn stop_jog(&mut self) {
        if self.jog.take().is_some() && self.mode == RobotMode::Other(11) {
            self.mode = RobotMode::EnabledIdle;
        }
    }

    /// One jog step: along the axis at the jog speed, stopping at the workspace's edge or a
    /// joint's end.
    pub(super) fn step_jog(&mut self, dt_ms: f64) {
        let Some(jog) = self.jog else { return };
        if self.mode != RobotMode::Other(11) {
            self.jog = None;
            return;
        }
        let factor = f64::from(self.speed_factor) / 100.0;
        let next = if jog.joint {
            let mut j = kinematics::angles(self.pose);
            j[jog.axis] += jog.sign * JOG_DEG_S * factor * dt_ms / 1000.0;
            if kinematics::in_range(j).is_err() {
                return self.stop_jog();
            }
            kinematics::forward(j)
        } else {
            let mut v = [self.pose.x, self.pose.y, self.pose.z, self.pose.r];
            v[jog.axis] += jog.sign * JOG_MM_S * factor * dt_ms / 1000.0;
            ToolPose {
                x: v[0],
                y: v[1],
                z: v[2],
                r: v[3],
            }
        };
        if self.check_target(next, 0).is_err() {
            return self.stop_jog();
        }
        self.pose = next;
    }

    /// −1 while disabled, −2 in alarm; otherwise motion may be queued.
    fn can_move(&self) -> Result<(), i32> {
        match self.mode {
            RobotMode::Error => Err(error_id::ALARM),
            RobotMode::Disabled | RobotMode::Other(6) => Err(error_id::NOT_EXECUTED),
            _ => Ok(()),
        }
    }

    /// The target within reach, or the range ErrorID of the parameter that is not: `first`
    /// is the index (from 0) of the target's x among the positional parameters.
    fn check_target(&self, target: ToolPose, first: usize) -> Result<(), i32> {
        let at = |k: usize| error_id::PARAM_RANGE - (first + k) as i32;
        // Dobot flags the parameter that is out of range: x for the reach, z for the height.
        match self.workspace.check(target.x, target.y, target.z) {
            Err(OutOfReach::Height { .. }) => return Err(at(3)),
            Err(_) => return Err(at(1)),
            Ok(()) => {}
        }
        if target.r.abs() > R_MAX_DEG {
            return Err(at(4));
        }
        Ok(())
    }

    fn queue_move(&mut self, target: ToolPose, ratio: f64, io: Vec<IoTrigger>) -> Result<(), i32> {
        self.can_move()?;
        self.check_target(target, 0)?;
        self.stop_jog();
        self.queue.push_back(Queued::Move {
            target,
            ratio,
            io,
            start: None,
        });
        Ok(())
    }
}

/// Positional parameters `k..k + 4` as a pose.
fn pose_at(call: &Call, k: usize) -> Result<ToolPose, i32> {
    Ok(ToolPose {
        x: call.num(k)?,
        y: call.num(k + 1)?,
        z: call.num(k + 2)?,
        r: call.num(k + 3)?,
    })
}

/// `from` moved by the offsets in `d`.
fn offset(from: ToolPose, d: ToolPose) -> ToolPose {
    ToolPose {
        x: from.x + d.x,
        y: from.y + d.y,
        z: from.z + d.z,
        r: from.r + d.r,
    }
}
