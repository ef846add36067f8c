//! The dashboard port's commands (29999), as Dobot's TCP/IP protocol documents them for the
//! MG400: control, settings, queries, I/O and Modbus. Which are modelled and which are
//! accepted without effect is listed in the [module documentation](super).

use std::collections::HashMap;

use super::kinematics;
use super::request::{Answer, Call, setting};
use super::robot::{EMERGENCY_STOP_ALARM, FakeRobot, Queued, error_id};
use crate::feedback::RobotMode;

/// Most Modbus masters at once (Dobot: 5, indices 0–4; 0 is the controller's own slave).
const MODBUS_MASTERS: usize = 5;
/// Most kilograms the MG400 carries (Dobot: 0.5 kg).
const MG400_LOAD_KG: f64 = 0.5;
/// Controller digital outputs and inputs, tool outputs and inputs (Dobot: DO 1–24 in the
/// MG400 document, DI 1–32, tool ports 1–2).
const DO_COUNT: i64 = 24;
const DI_COUNT: i64 = 32;
const TOOL_IO_COUNT: i64 = 2;

/// The Modbus masters: which indices are open, and an in-memory slave behind each — what is
/// written reads back; discrete inputs and input registers read 0. No socket is opened.
#[derive(Debug, Clone)]
pub(crate) struct Modbus {
    open: [bool; MODBUS_MASTERS],
    coils: HashMap<(usize, i64), f64>,
    holding: HashMap<(usize, i64), f64>,
}

impl Default for Modbus {
    fn default() -> Self {
        let mut open = [false; MODBUS_MASTERS];
        open[0] = true;
        Self {
            open,
            coils: HashMap::new(),
            holding: HashMap::new(),
        }
    }
}

/// Formats values for a reply: integers bare, others with six decimals (Dobot's format).
fn values(v: &[f64]) -> String {
    v.iter()
        .map(|x| {
            if x.fract() == 0.0 && x.abs() < 1e15 {
                format!("{}", *x as i64)
            } else {
                format!("{x:.6}")
            }
        })
        .collect::<Vec<_>>()
        .join(",")
}

/// Four numbers with six decimals: a pose or joint angles.
pub(super) fn four(v: [f64; 4]) -> String {
    format!("{:.6},{:.6},{:.6},{:.6}", v[0], v[1], v[2], v[3])
}

impl FakeRobot {
    /// The answer to a dashboard command, or `None` if `name` is not one.
    pub(super) fn dashboard(&mut self, name: &str, call: &Call) -> Option<Answer> {
        self.control(name, call)
            .or_else(|| self.setting(name, call))
            .or_else(|| self.query(name, call))
            .or_else(|| self.io(name, call))
            .or_else(|| self.modbus(name, call))
    }

    fn control(&mut self, name: &str, call: &Call) -> Option<Answer> {
        let done = |r: Result<(), i32>| r.map(|()| String::new());
        Some(match name {
            "enablerobot" => done(call.expect(&[0, 1, 4]).and_then(|()| {
                if !call.positional.is_empty() {
                    self.settings.load_kg = call.num_in(0, 0.0, MG400_LOAD_KG)?;
                }
                if call.positional.len() == 4 {
                    for k in 0..3 {
                        self.settings.center_mm[k] = call.num_in(k + 1, -500.0, 500.0)?;
                    }
                }
                if self.mode != RobotMode::Error {
                    self.mode = RobotMode::EnabledIdle;
                }
                Ok(())
            })),
            "disablerobot" if self.faults.refuse_disable => Err(error_id::NOT_EXECUTED),
            "disablerobot" => done(call.expect(&[0]).map(|()| {
                self.queue.clear();
                self.jog = None;
                self.mode = RobotMode::Disabled;
            })),
            "emergencystop" => done(call.expect(&[0]).map(|()| {
                self.queue.clear();
                self.jog = None;
                self.mode = RobotMode::Error;
                self.error_code = Some(EMERGENCY_STOP_ALARM);
            })),
            "clearerror" => done(call.expect(&[0]).map(|()| {
                self.error_code = None;
                if self.mode == RobotMode::Error {
                    self.mode = RobotMode::EnabledIdle;
                }
            })),
            "resetrobot" => done(call.expect(&[0]).map(|()| {
                if !self.faults.ignore_reset {
                    self.queue.clear();
                    self.jog = None;
                }
            })),
            // `Pause()` holds the TCP motion queue (mode 10); `Continue()` resumes it.
            "pause" => done(call.expect(&[0]).map(|()| {
                if matches!(self.mode, RobotMode::EnabledIdle | RobotMode::Running) {
                    self.mode = RobotMode::Other(10);
                }
            })),
            "continue" => done(call.expect(&[0]).map(|()| {
                if self.mode == RobotMode::Other(10) {
                    self.mode = RobotMode::EnabledIdle;
                }
            })),
            // Drag mode (6): refused in alarm; the fake's arm is not dragged by anyone.
            "startdrag" => done(call.expect(&[0]).and_then(|()| match self.mode {
                RobotMode::EnabledIdle => {
                    self.mode = RobotMode::Other(6);
                    Ok(())
                }
                _ => Err(error_id::NOT_EXECUTED),
            })),
            "stopdrag" => done(call.expect(&[0]).map(|()| {
                if self.mode == RobotMode::Other(6) {
                    self.mode = RobotMode::EnabledIdle;
                }
            })),
            // No projects are stored on the fake: none can run, so there is none to stop.
            "runscript" => call.expect(&[1]).and_then(|()| call.text(0)).and(Err(-1)),
            "stopscript" | "pausescript" | "continuescript" => done(call.expect(&[0])),
            // `wait(ms)` is a queue command: the queue holds that long.
            "wait" => done(call.expect(&[1]).and_then(|()| {
                let ms = call.int_in(0, 1, 3_600_000 - 1)?;
                self.queue.push_back(Queued::Wait { left_ms: ms as f64 });
                Ok(())
            })),
            _ => return None,
        })
    }

    fn setting(&mut self, name: &str, call: &Call) -> Option<Answer> {
        let s = &mut self.settings;
        let ratio = |r: &mut f64, lo: i64| {
            call.expect(&[1])
                .and_then(|()| call.int_in(0, lo, 100))
                .map(|v| *r = v as f64)
        };
        let index = |i: &mut i64, hi: i64| {
            call.expect(&[1])
                .and_then(|()| call.int_in(0, 0, hi))
                .map(|v| *i = v)
        };
        let r = match name {
            "speedfactor" => call
                .expect(&[1])
                .and_then(|()| call.int_in(0, 1, 100))
                .map(|v| self.speed_factor = v as u8),
            "speedj" => ratio(&mut s.speed_j, 1),
            "speedl" => ratio(&mut s.speed_l, 1),
            "accj" => ratio(&mut s.acc_j, 1),
            "accl" => ratio(&mut s.acc_l, 1),
            "cp" => ratio(&mut s.cp, 0),
            "user" => index(&mut s.user, 9),
            "tool" => index(&mut s.tool, 9),
            "arch" => index(&mut s.arch, 9),
            "setcollisionlevel" => index(&mut s.collision_level, 5),
            // M1 Pro only in Dobot's document (hand system 0/1): stored, no effect here.
            "setarmorientation" => index(&mut s.arm_orientation, 1),
            "limz" => {
                let (lo, hi) = (self.workspace.z_min_mm, self.workspace.z_max_mm);
                call.expect(&[1])
                    .and_then(|()| call.num_in(0, lo, hi))
                    .map(|z| s.lim_z = Some(z))
            }
            // `PayLoad(weight,inertia)` (the Python client) and `SetPayLoad(weight[,inertia])`
            // (Dobot's 4-axis document).
            "payload" | "setpayload" => {
                let counts: &[usize] = if name == "payload" { &[2] } else { &[1, 2] };
                call.expect(counts).and_then(|()| {
                    s.load_kg = call.num_in(0, 0.0, MG400_LOAD_KG)?;
                    if call.positional.len() == 2 {
                        s.inertia = call.num_in(1, 0.0, f64::MAX)?;
                    }
                    Ok(())
                })
            }
            _ => return None,
        };
        Some(r.map(|()| String::new()))
    }

    fn query(&mut self, name: &str, call: &Call) -> Option<Answer> {
        let frames = [("User", 0.0, 9.0), ("Tool", 0.0, 9.0)];
        Some(match name {
            "robotmode" => call.expect(&[0]).map(|()| self.mode.number().to_string()),
            // Every user and tool frame is the base / flange frame in the fake.
            "getpose" => call
                .expect_positional(&[0])
                .and_then(|()| call.settings(&frames))
                .map(|_| {
                    let p = self.pose;
                    four([p.x, p.y, p.z, p.r])
                }),
            "getangle" => call.expect(&[0]).map(|()| four(self.joints_deg())),
            "geterrorid" => call.expect(&[0]).map(|()| match self.error_code {
                Some(code) => format!("[[{code}],[],[],[],[],[],[]]"),
                None => "[[],[],[],[],[],[],[]]".to_string(),
            }),
            "positivesolution" => call.expect(&[6]).and_then(|()| {
                let j = [call.num(0)?, call.num(1)?, call.num(2)?, call.num(3)?];
                call.int_in(4, 0, 9)?;
                call.int_in(5, 0, 9)?;
                kinematics::in_range(j).map_err(|k| error_id::PARAM_RANGE - k as i32)?;
                let p = kinematics::forward(j);
                Ok(four([p.x, p.y, p.z, p.r]))
            }),
            // The MG400 has one elbow-up solution in range: `isJointNear` and `JointNear`
            // are accepted and change nothing.
            "inversesolution" => call.expect(&[6, 7, 8]).and_then(|()| {
                let (x, y, z, r) = (call.num(0)?, call.num(1)?, call.num(2)?, call.num(3)?);
                call.int_in(4, 0, 9)?;
                call.int_in(5, 0, 9)?;
                if call.positional.len() >= 7 {
                    call.int_in(6, 0, 1)?;
                }
                let j = kinematics::inverse(crate::command::ToolPose { x, y, z, r })
                    .filter(|&j| kinematics::in_range(j).is_ok())
                    .ok_or(error_id::NOT_EXECUTED)?;
                Ok(four(j))
            }),
            _ => return None,
        })
    }

    fn io(&mut self, name: &str, call: &Call) -> Option<Answer> {
        Some(match name {
            // Queue and immediate forms alike take effect at once in the fake.
            "do" | "doexecute" | "tooldo" | "tooldoexecute" => call.expect(&[2]).and_then(|()| {
                let tool = name.starts_with("tool");
                let max = if tool { TOOL_IO_COUNT } else { DO_COUNT };
                let index = call.int_in(0, 1, max)?;
                let on = call.int_in(1, 0, 1)? == 1;
                // Tool outputs are kept above the controller's 24.
                let bit = index as u32 - 1 + if tool { DO_COUNT as u32 } else { 0 };
                self.set_output(bit, on);
                Ok(String::new())
            }),
            "dogroup" => {
                let n = call.positional.len();
                if n == 0 || !n.is_multiple_of(2) || n > 64 || !call.keywords.is_empty() {
                    return Some(Err(error_id::PARAM_COUNT));
                }
                (0..n / 2)
                    .map(|k| {
                        Ok((
                            call.int_in(2 * k, 1, DO_COUNT)?,
                            call.int_in(2 * k + 1, 0, 1)?,
                        ))
                    })
                    .collect::<Result<Vec<_>, i32>>()
                    .map(|pairs| {
                        for (index, on) in pairs {
                            self.set_output(index as u32 - 1, on == 1);
                        }
                        String::new()
                    })
            }
            // Nothing is wired to the fake's inputs: they read 0.
            "di" => call
                .expect(&[1])
                .and_then(|()| call.int_in(0, 1, DI_COUNT))
                .map(|_| "0".to_string()),
            "tooldi" => call
                .expect(&[1])
                .and_then(|()| call.int_in(0, 1, TOOL_IO_COUNT))
                .map(|_| "0".to_string()),
            _ => return None,
        })
    }

    fn modbus(&mut self, name: &str, call: &Call) -> Option<Answer> {
        let open = |m: &super::dashboard::Modbus, k: usize| -> Result<usize, i32> {
            let i = call.int_in(k, 0, MODBUS_MASTERS as i64 - 1)? as usize;
            if m.open[i] {
                Ok(i)
            } else {
                Err(error_id::NOT_EXECUTED)
            }
        };
        let m = &mut self.modbus;
        Some(match name {
            "modbuscreate" => call.expect(&[3, 4]).and_then(|()| {
                call.text(0)?;
                call.int_in(1, 0, 65535)?;
                call.int_in(2, 0, 255)?;
                if call.positional.len() == 4 {
                    call.int_in(3, 0, 1)?;
                }
                let i = m
                    .open
                    .iter()
                    .position(|o| !o)
                    .ok_or(error_id::NOT_EXECUTED)?;
                m.open[i] = true;
                Ok(i.to_string())
            }),
            "modbusclose" => call.expect(&[1]).and_then(|()| {
                let i = open(m, 0)?;
                m.open[i] = i == 0;
                Ok(String::new())
            }),
            "getinbits" | "getcoils" => call.expect(&[3]).and_then(|()| {
                let i = open(m, 0)?;
                let addr = call.int_in(1, 0, 65535)?;
                let count = call.int_in(2, 1, 16)?;
                let store = if name == "getcoils" {
                    Some(&m.coils)
                } else {
                    None
                };
                let read = |a| store.and_then(|s| s.get(&(i, a)).copied()).unwrap_or(0.0);
                Ok(values(&(addr..addr + count).map(read).collect::<Vec<_>>()))
            }),
            "getinregs" | "getholdregs" => call.expect(&[3, 4]).and_then(|()| {
                let i = open(m, 0)?;
                let addr = call.int_in(1, 0, 65535)?;
                let count = call.int_in(2, 1, 4)?;
                let width = value_type(call, 3)?;
                let store = if name == "getholdregs" {
                    Some(&m.holding)
                } else {
                    None
                };
                let read = |k: i64| {
                    let a = addr + k * width;
                    store.and_then(|s| s.get(&(i, a)).copied()).unwrap_or(0.0)
                };
                Ok(values(&(0..count).map(read).collect::<Vec<_>>()))
            }),
            "setcoils" | "setholdregs" => call.expect(&[4, 5]).and_then(|()| {
                let coils = name == "setcoils";
                if coils && call.positional.len() == 5 {
                    return Err(error_id::PARAM_COUNT);
                }
                let i = open(m, 0)?;
                let addr = call.int_in(1, 0, 65535)?;
                let count = call.int_in(2, 1, if coils { 16 } else { 4 })?;
                let table = call.group(3)?;
                if table.len() != count as usize {
                    return Err(error_id::PARAM_RANGE - 4);
                }
                let width = if coils { 1 } else { value_type(call, 4)? };
                let store = if coils { &mut m.coils } else { &mut m.holding };
                for (k, v) in table.into_iter().enumerate() {
                    store.insert((i, addr + k as i64 * width), v);
                }
                Ok(String::new())
            }),
            _ => return None,
        })
    }
}

/// Registers a value of the optional type parameter `k` takes: U16 (the default) 1, U32
/// and F32 2, F64 4.
fn value_type(call: &Call, k: usize) -> Result<i64, i32> {
    if call.positional.len() <= k {
        return Ok(1);
    }
    match call.text(k)?.to_ascii_uppercase().as_str() {
        "U16" => Ok(1),
        "U32" | "F32" => Ok(2),
        "F64" => Ok(4),
        _ => Err(error_id::PARAM_TYPE - (k as i32 + 1)),
    }
}

/// The `SpeedJ`/`SpeedL` ratio a motion command runs at: its own setting, else the global.
pub(super) fn ratio_of(settings: &[(String, f64)], key: &str, global: f64) -> f64 {
    setting(settings, key).unwrap_or(global)
}
