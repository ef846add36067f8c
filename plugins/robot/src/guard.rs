//! The feedback guard: every packet of the 8 ms stream is checked against what the robot may
//! do — a finite pose inside the workspace, above the allowed depth, moving no faster than the
//! speed limit and the way it was last told to, in an enabled mode, packets on time. It
//! compares *measurements* with limits, so it holds whatever the commands were and however
//! late they went out. Plain data and functions; the feedback thread runs it.

use std::collections::VecDeque;
use std::time::{Duration, Instant};

use mg400::{Feedback, RobotMode, ToolPose, Workspace};

/// Slack for measurement noise and the controller's own rounding, mm.
const POSITION_SLACK_MM: f64 = 0.3;
/// How far outside the configured workspace a measured pose may read before it is a breach
/// (the robot may stand on its border), mm.
const WORKSPACE_SLACK_MM: f64 = 2.0;
/// Speeds are measured over at least this long: a controller's packets can repeat a pose
/// (its sampling and its sending are not in step), so one gap may show no motion.
const SPEED_WINDOW: Duration = Duration::from_millis(40);

/// Below this measured speed the arm counts as standing still, mm/s.
pub(crate) const STILL_MM_S: f64 = 1.0;

/// The guard's fixed settings, from the robot section of the scene.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GuardSettings {
    /// Where the tool may be.
    pub workspace: Workspace,
    /// The fastest the app may move the tool, mm/s.
    pub speed_limit_mm_s: f64,
    /// The fastest the MG400 can move the tool (100 % speed factor), mm/s.
    pub max_speed_mm_s: f64,
    /// Longest gap between two feedback packets, ms (the MG400 sends one every 8).
    pub max_packet_gap_ms: u64,
    /// How long the arm may take to act on a command once the controller has acknowledged
    /// it, ms: the travel allowed past a stop point is this long at the speed it had.
    pub reaction_ms: u64,
}

/// What the app has asked for, as the guard sees it (written by the plugin and the command
/// worker, read on every packet).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GuardInputs {
    /// Lowest allowed tool height now, mm (the contact plugin's `DepthLimit`).
    pub lowest_z_mm: f64,
    /// The last motion the controller acknowledged: its target (`None`: stop) and when.
    pub acknowledged: Option<(Option<ToolPose>, Instant)>,
    /// Longest recent reply time of the controller (how late a stop may act).
    pub reply_latency: Duration,
    /// The robot should be enabled (after connecting, until the exit sequence).
    pub armed: bool,
}

impl Default for GuardInputs {
    fn default() -> Self {
        Self {
            lowest_z_mm: f64::NEG_INFINITY,
            acknowledged: None,
            reply_latency: Duration::ZERO,
            armed: false,
        }
    }
}

/// A breach: what the measurements show that must not be.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Breach {
    /// The packet's tool pose is not a pose.
    #[error(
        "feedback reports the tool at ({0:?}): not a finite pose; the controller or the link is corrupt"
    )]
    NotFinite([f64; 4]),
    /// Outside the workspace.
    #[error("the measured tool pose is outside the workspace: {0}")]
    OutOfWorkspace(mg400::OutOfReach),
    /// Below the allowed depth, or about to be.
    #[error(
        "the measured palm is at z {z_mm:.2} mm{ahead}, below the lowest allowed {lowest_mm:.2} mm (the z floor, or the touch less the indentation limit)",
        ahead = if *predicted { " and still descending (it cannot stop in time)" } else { "" }
    )]
    TooDeep {
        /// Measured height, mm.
        z_mm: f64,
        /// The limit, mm.
        lowest_mm: f64,
        /// The limit is not yet passed, but will be before a stop can act.
        predicted: bool,
    },
    /// A jump no arm can make between two packets.
    #[error(
        "the measured tool moved {distance_mm:.1} mm in {gap_ms:.0} ms between two feedback packets, faster than the MG400 can move: corrupt feedback"
    )]
    Jump {
        /// Distance, mm.
        distance_mm: f64,
        /// Time between the packets, ms.
        gap_ms: f64,
    },
    /// Faster than the speed limit.
    #[error("the tool moves at {speed_mm_s:.0} mm/s, over the speed limit of {limit_mm_s:.0} mm/s")]
    TooFast {
        /// Measured speed, mm/s.
        speed_mm_s: f64,
        /// The limit, mm/s.
        limit_mm_s: f64,
    },
    /// The robot went below where its last acknowledged command should have left it.
    #[error(
        "the robot went down to z {z_mm:.3} mm, below {expected_mm:.3} mm where its last acknowledged command ({command}) should have stopped it: it is not obeying"
    )]
    Disobeying {
        /// Measured height, mm.
        z_mm: f64,
        /// The lowest the command allows, mm.
        expected_mm: f64,
        /// The command, in words.
        command: String,
    },
    /// A mode the run cannot be in.
    #[error("the robot reports mode {0} ({words}) while the run needs it enabled", words = mode_words(*.0))]
    Mode(u64),
    /// Packets too far apart.
    #[error(
        "feedback packets arrive {gap_ms} ms apart; the MG400 sends one every 8 ms (limit {limit_ms} ms): the link is too slow to watch the arm"
    )]
    SlowFeedback {
        /// The gap, ms.
        gap_ms: u128,
        /// The limit, ms.
        limit_ms: u64,
    },
}

fn mode_words(n: u64) -> &'static str {
    match n {
        1 => "initialising",
        2 => "brake open",
        4 => "disabled",
        6 => "backdrive",
        8 => "recording",
        10 => "paused",
        11 => "jogging",
        _ => "unknown",
    }
}

/// What the guard remembers between packets.
#[derive(Debug, Clone, Default)]
pub struct Guard {
    last: Option<(Instant, [f64; 4])>,
    /// Recent poses, the oldest at least [`SPEED_WINDOW`] old once there are enough.
    recent: VecDeque<(Instant, [f64; 4])>,
    /// Downward speed over the speed window, mm/s (negative: rising).
    down_mm_s: f64,
    speed_mm_s: f64,
    seen_enabled: bool,
    /// The acknowledged command being watched and the lowest z it allows.
    watching: Option<(Instant, f64, String)>,
    /// The stop being watched: when it was acknowledged, and the speed then, mm/s.
    stop_seen: Option<(Instant, f64)>,
}

impl Guard {
    /// Measured speed over the last 40 ms or so, mm/s; NaN after a packet with no pose in it.
    pub fn speed_mm_s(&self) -> f64 {
        self.speed_mm_s
    }

    /// Checks one packet, received at `now`; the first breach found, if any.
    pub fn check(
        &mut self,
        settings: &GuardSettings,
        inputs: &GuardInputs,
        f: &Feedback,
        now: Instant,
    ) -> Result<(), Breach> {
        let pose = plausible_pose(f, &settings.workspace).inspect_err(|_| {
            // No speed can be told from a packet that holds no pose.
            self.speed_mm_s = f64::NAN;
            self.down_mm_s = f64::NAN;
            self.recent.clear();
        })?;
        let z = pose[2];
        let last = self.last.replace((now, pose));
        self.measure_speed(now, pose);
        if let Some((then, before)) = last {
            self.check_step(settings, then, before, now, pose)?;
        }
        self.check_mode(inputs.armed, f.mode)?;
        self.check_depth(settings, inputs, z)?;
        self.check_obedience(settings, inputs, z)
    }

    /// The gap, the jump and the speed between two packets.
    fn check_step(
        &mut self,
        settings: &GuardSettings,
        then: Instant,
        before: [f64; 4],
        now: Instant,
        pose: [f64; 4],
    ) -> Result<(), Breach> {
        let gap = now.saturating_duration_since(then);
        if gap > Duration::from_millis(settings.max_packet_gap_ms) {
            return Err(Breach::SlowFeedback {
                gap_ms: gap.as_millis(),
                limit_ms: settings.max_packet_gap_ms,
            });
        }
        // Packets can arrive bunched; never divide by less than a millisecond.
        let dt = gap.as_secs_f64().max(1e-3);
        let d = distance_mm(&before, &pose);
        // The controller's own packets are 8 ms apart whatever the arrival times: allow the
        // arm's top speed over the longer of the two, and a millimetre.
        let reach = settings.max_speed_mm_s * dt.max(0.008) * 1.5 + 1.0;
        if d > reach {
            return Err(Breach::Jump {
                distance_mm: d,
                gap_ms: gap.as_secs_f64() * 1e3,
            });
        }
        let limit = settings.speed_limit_mm_s * 1.2 + 2.0;
        if self.speed_mm_s > limit {
            return Err(Breach::TooFast {
                speed_mm_s: self.speed_mm_s,
                limit_mm_s: settings.speed_limit_mm_s,
            });
        }
        Ok(())
    }

    /// Speed and downward speed between `pose` and the newest pose at least a speed window
    /// older (or the oldest kept).
    fn measure_speed(&mut self, now: Instant, pose: [f64; 4]) {
        self.recent.push_back((now, pose));
        while self.recent.len() > 2
            && self
                .recent
                .get(1)
                .is_some_and(|(t, _)| now.saturating_duration_since(*t) >= SPEED_WINDOW)
        {
            self.recent.pop_front();
        }
        let Some(&(then, before)) = self.recent.front() else {
            return;
        };
        let dt = now.saturating_duration_since(then).as_secs_f64().max(0.008);
        let d = distance_mm(&before, &pose);
        self.speed_mm_s = d / dt;
        self.down_mm_s = (before[2] - pose[2]) / dt;
    }

    fn check_mode(&mut self, armed: bool, mode: RobotMode) -> Result<(), Breach> {
        match mode {
            RobotMode::EnabledIdle | RobotMode::Running => {
                self.seen_enabled = true;
                Ok(())
            }
            // Error mode is the plugin's own fault, with the alarm's advice.
            RobotMode::Error => Ok(()),
            // Before the robot has first shown it is enabled, it may still be enabling.
            other if armed && self.seen_enabled => Err(Breach::Mode(other.number())),
            _ => Ok(()),
        }
    }

    /// Height of travel the arm may still make before a stop sent now acts, mm.
    fn stopping_travel_mm(&self, settings: &GuardSettings, inputs: &GuardInputs) -> f64 {
        let reaction = Duration::from_millis(settings.reaction_ms) + inputs.reply_latency;
        // `max` keeps 0 for NaN (no speed known yet).
        self.down_mm_s.max(0.0) * reaction.as_secs_f64()
    }

    /// Below the limit; or still on a motion that goes below it, too close to stop in time.
    fn check_depth(
        &self,
        settings: &GuardSettings,
        inputs: &GuardInputs,
        z: f64,
    ) -> Result<(), Breach> {
        let lowest = inputs.lowest_z_mm;
        if z < lowest - POSITION_SLACK_MM {
            return Err(Breach::TooDeep {
                z_mm: z,
                lowest_mm: lowest,
                predicted: false,
            });
        }
        let heading_past = match inputs.acknowledged {
            Some((Some(target), _)) => target.z < lowest - POSITION_SLACK_MM,
            // A stop acknowledged, or none yet: only moving down is suspicious here, and
            // the obedience check covers it.
            _ => false,
        };
        if heading_past && z - self.stopping_travel_mm(settings, inputs) < lowest {
            return Err(Breach::TooDeep {
                z_mm: z,
                lowest_mm: lowest,
                predicted: true,
            });
        }
        Ok(())
    }

    /// Below where the last acknowledged command allows, with the travel it may take to act.
    fn check_obedience(
        &mut self,
        settings: &GuardSettings,
        inputs: &GuardInputs,
        z: f64,
    ) -> Result<(), Breach> {
        let Some((target, at)) = inputs.acknowledged else {
            return Ok(());
        };
        if self
            .watching
            .as_ref()
            .is_none_or(|(since, ..)| *since != at)
        {
            let travel = self.stopping_travel_mm(settings, inputs);
            let (floor, words) = match target {
                Some(t) => (t.z.min(z - travel), format!("a move to z {:.2} mm", t.z)),
                None => (z - travel, "a stop".to_string()),
            };
            self.watching = Some((at, floor - POSITION_SLACK_MM, words));
        }
        match &self.watching {
            Some((_, expected, words)) if z < *expected => Err(Breach::Disobeying {
                z_mm: z,
                expected_mm: *expected,
                command: words.clone(),
            }),
            _ => Ok(()),
        }
    }

    /// True when the arm, `reaction_ms` after a stop was acknowledged at `acked`, still moves
    /// and has not slowed to half the speed it had then: the stop did not take, and it is
    /// time for the emergency stop.
    pub fn still_moving_after(
        &mut self,
        settings: &GuardSettings,
        acked: Instant,
        now: Instant,
    ) -> bool {
        if self.stop_seen.is_none_or(|(at, _)| at != acked) {
            self.stop_seen = Some((acked, self.speed_mm_s));
        }
        let at_stop = self.stop_seen.map_or(0.0, |(_, v)| v);
        now.saturating_duration_since(acked) > Duration::from_millis(settings.reaction_ms)
            && self.speed_mm_s > STILL_MM_S
            && self.speed_mm_s >= 0.5 * at_stop
    }
}

/// Straight-line distance between two tool poses' positions, mm (their r aside).
fn distance_mm(a: &[f64; 4], b: &[f64; 4]) -> f64 {
    ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2) + (b[2] - a[2]).powi(2)).sqrt()
}

/// The packet's tool pose (x, y, z mm, r °) if it is one the robot can be at: finite, and
/// inside `workspace` (give or take a couple of millimetres).
pub fn plausible_pose(f: &Feedback, workspace: &Workspace) -> Result<[f64; 4], Breach> {
    let [x, y, z, r, ..] = f.tool_actual;
    let pose = [x, y, z, r];
    if !pose.iter().all(|v| v.is_finite()) {
        return Err(Breach::NotFinite(pose));
    }
    widen(workspace, WORKSPACE_SLACK_MM)
        .check(x, y, z)
        .map_err(Breach::OutOfWorkspace)?;
    Ok(pose)
}

fn widen(w: &Workspace, by: f64) -> Workspace {
    Workspace {
        min_reach_mm: w.min_reach_mm - by,
        max_reach_mm: w.max_reach_mm + by,
        z_min_mm: w.z_min_mm - by,
        z_max_mm: w.z_max_mm + by,
    }
}

#[cfg(test)]
mod tests;
