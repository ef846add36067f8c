//! The robot section of a scene.

use std::net::{IpAddr, Ipv4Addr, SocketAddr};
use std::time::Duration;

use mg400::Workspace;
use serde::{Deserialize, Serialize};

/// Which of the controller's digital outputs switch the MVPB pump box (installation-specific:
/// check the wiring).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PumpWiring {
    /// Output (from 1) that runs the pump into the fingers.
    pub inflate_do: u8,
    /// Output (from 1) that opens the vent valve.
    pub vent_do: u8,
}

impl Default for PumpWiring {
    fn default() -> Self {
        Self {
            inflate_do: 1,
            vent_do: 2,
        }
    }
}

/// How to reach and drive the MG400, as written in a scene file.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Mg400Config {
    /// The controller's address (factory default on LAN1: 192.168.1.6).
    pub host: IpAddr,
    /// Dashboard port.
    pub dashboard_port: u16,
    /// Motion port.
    pub motion_port: u16,
    /// Real-time feedback port.
    pub feedback_port: u16,
    /// Connect and reply timeout, ms.
    pub timeout_ms: u64,
    /// Linear speed at 100 % speed factor, mm/s: commanded speeds are sent as a speed factor of
    /// this (1 % steps).
    pub max_speed_mm_s: f64,
    /// A motion counts as done within this distance of its target, mm.
    pub arrival_tolerance_mm: f64,
    /// The pump box's outputs.
    pub pump: PumpWiring,
    /// Send `DisableRobot()` when the app stops.
    pub disable_on_exit: bool,
    /// Targets outside this are not sent (a fault instead).
    pub workspace: Workspace,
    /// No move is sent faster than this, mm/s.
    pub speed_limit_mm_s: f64,
    /// No new palm frame for this long (wall clock) stops the arm and switches the pump off;
    /// absent: no watchdog.
    pub frame_watchdog_ms: Option<u64>,
    /// Longest gap between two feedback packets, ms (the MG400 sends one every 8): a longer one
    /// stops the arm, since the guard cannot watch it. The default, 200 ms, leaves room for a
    /// loaded PC that is not real-time (1 mm of travel unwatched at a 5 mm/s descent).
    pub max_feedback_gap_ms: u64,
    /// How long the arm may take to act on a command the controller acknowledged, ms: the
    /// guard allows this long of travel past a stop point (at the speed the arm had) and
    /// stops a descent this early before the depth limit; a stop that has not slowed the arm
    /// after it becomes the emergency stop.
    pub reaction_ms: u64,
}

impl Default for Mg400Config {
    fn default() -> Self {
        Self {
            host: IpAddr::V4(Ipv4Addr::new(192, 168, 1, 6)),
            dashboard_port: 29999,
            motion_port: 30003,
            feedback_port: 30004,
            timeout_ms: 1000,
            max_speed_mm_s: 300.0,
            arrival_tolerance_mm: 0.05,
            pump: PumpWiring::default(),
            disable_on_exit: true,
            workspace: Workspace::default(),
            speed_limit_mm_s: 100.0,
            frame_watchdog_ms: Some(500),
            max_feedback_gap_ms: 200,
            reaction_ms: 50,
        }
    }
}

/// A robot setting that cannot work.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("robot setting `{name}`: {why}")]
pub struct Mg400ConfigError {
    name: &'static str,
    why: String,
}

/// The MG400's fastest tool speed, mm/s (no setting may ask for more).
pub const MG400_MAX_SPEED_MM_S: f64 = 1000.0;

impl Mg400Config {
    /// Checks every setting against what the MG400 and the safety checks can work with.
    pub fn validate(&self) -> Result<(), Mg400ConfigError> {
        let bad = |name, why: String| Err(Mg400ConfigError { name, why });
        let within = |name, v: u64, lo: u64, hi: u64| {
            if (lo..=hi).contains(&v) {
                Ok(())
            } else {
                bad(name, format!("must be {lo}–{hi} ms, got {v}"))
            }
        };
        within("timeout_ms", self.timeout_ms, 1, 10_000)?;
        within("max_feedback_gap_ms", self.max_feedback_gap_ms, 16, 1000)?;
        within("reaction_ms", self.reaction_ms, 1, 1000)?;
        if let Some(ms) = self.frame_watchdog_ms {
            within("frame_watchdog_ms", ms, 10, 10_000)?;
        }
        if !(self.max_speed_mm_s > 0.0 && self.max_speed_mm_s <= MG400_MAX_SPEED_MM_S) {
            return bad(
                "max_speed_mm_s",
                format!(
                    "must be in (0, {MG400_MAX_SPEED_MM_S}] mm/s, got {}",
                    self.max_speed_mm_s
                ),
            );
        }
        if !(self.speed_limit_mm_s > 0.0 && self.speed_limit_mm_s <= self.max_speed_mm_s) {
            return bad(
                "speed_limit_mm_s",
                format!(
                    "must be in (0, max_speed_mm_s = {}] mm/s, got {}",
                    self.max_speed_mm_s, self.speed_limit_mm_s
                ),
            );
        }
        if !(self.arrival_tolerance_mm > 0.0 && self.arrival_tolerance_mm <= 5.0) {
            return bad(
                "arrival_tolerance_mm",
                format!("must be in (0, 5] mm, got {}", self.arrival_tolerance_mm),
            );
        }
        check_workspace(&self.workspace).or_else(|why| bad("workspace", why))?;
        let PumpWiring {
            inflate_do,
            vent_do,
        } = self.pump;
        for (name, d) in [("pump.inflate_do", inflate_do), ("pump.vent_do", vent_do)] {
            if !(1..=24).contains(&d) {
                return bad(name, format!("the MG400 has outputs 1–24, got {d}"));
            }
        }
        if inflate_do == vent_do {
            return bad("pump.vent_do", "must differ from pump.inflate_do".into());
        }
        Ok(())
    }

    /// The three addresses.
    pub(crate) fn addrs(&self) -> [SocketAddr; 3] {
        [self.dashboard_port, self.motion_port, self.feedback_port]
            .map(|p| SocketAddr::new(self.host, p))
    }

    pub(crate) fn timeout(&self) -> Duration {
        Duration::from_millis(self.timeout_ms)
    }

    /// The speed factor (percent, 1–100) for a commanded speed, never above the speed limit.
    pub(crate) fn speed_factor(&self, speed_mm_s: f64) -> u8 {
        let speed = speed_mm_s.min(self.speed_limit_mm_s);
        (speed / self.max_speed_mm_s * 100.0)
            .round()
            .clamp(1.0, 100.0) as u8
    }
}

/// A workspace must lie inside the MG400's published one, and be a region.
fn check_workspace(w: &Workspace) -> Result<(), String> {
    let max = Workspace::default();
    let (reach, z) = ((w.min_reach_mm, w.max_reach_mm), (w.z_min_mm, w.z_max_mm));
    let inside = |(lo, hi): (f64, f64), (min, max): (f64, f64)| lo >= min && hi <= max && lo < hi;
    if !inside(reach, (max.min_reach_mm, max.max_reach_mm)) {
        return Err(format!(
            "reach {}–{} mm must be a range within the MG400's {}–{} mm",
            reach.0, reach.1, max.min_reach_mm, max.max_reach_mm
        ));
    }
    if !inside(z, (max.z_min_mm, max.z_max_mm)) {
        return Err(format!(
            "height {}–{} mm must be a range within the MG400's {}–{} mm",
            z.0, z.1, max.z_min_mm, max.z_max_mm
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn speeds_become_speed_factors_and_bad_wiring_is_refused() {
        let c = Mg400Config::default();
        assert_eq!(c.speed_factor(20.0), 7);
        assert_eq!(c.speed_factor(0.1), 1);
        // The 100 mm/s limit: a third of the 300 mm/s at 100 %.
        assert_eq!(c.speed_factor(1e4), 33);
        let same = Mg400Config {
            pump: PumpWiring {
                inflate_do: 3,
                vent_do: 3,
            },
            ..c
        };
        assert!(same.validate().unwrap_err().to_string().contains("vent_do"));
        assert!(c.validate().is_ok());
    }

    #[test]
    fn settings_out_of_the_robots_range_are_refused_by_name() {
        let c = Mg400Config::default();
        let refused = |bad: Mg400Config, name: &str| {
            let e = bad.validate().expect_err(name).to_string();
            assert!(e.contains(name), "{e}");
        };
        refused(
            Mg400Config {
                speed_limit_mm_s: 1e9,
                ..c
            },
            "speed_limit_mm_s",
        );
        refused(
            Mg400Config {
                speed_limit_mm_s: f64::NAN,
                ..c
            },
            "speed_limit_mm_s",
        );
        refused(
            Mg400Config {
                max_speed_mm_s: -1.0,
                ..c
            },
            "max_speed_mm_s",
        );
        refused(
            Mg400Config {
                arrival_tolerance_mm: f64::NAN,
                ..c
            },
            "arrival_tolerance_mm",
        );
        refused(
            Mg400Config {
                frame_watchdog_ms: Some(0),
                ..c
            },
            "frame_watchdog_ms",
        );
        refused(Mg400Config { timeout_ms: 0, ..c }, "timeout_ms");
        refused(
            Mg400Config {
                reaction_ms: 0,
                ..c
            },
            "reaction_ms",
        );
        refused(
            Mg400Config {
                max_feedback_gap_ms: 5000,
                ..c
            },
            "max_feedback_gap_ms",
        );
        let huge = Workspace {
            min_reach_mm: 0.0,
            max_reach_mm: 1e9,
            ..Workspace::default()
        };
        refused(
            Mg400Config {
                workspace: huge,
                ..c
            },
            "workspace",
        );
        let nan = Workspace {
            z_min_mm: f64::NAN,
            ..Workspace::default()
        };
        refused(
            Mg400Config {
                workspace: nan,
                ..c
            },
            "workspace",
        );
        let tighter = Workspace {
            z_min_mm: -100.0,
            ..Workspace::default()
        };
        assert!(
            Mg400Config {
                workspace: tighter,
                ..c
            }
            .validate()
            .is_ok()
        );
    }
}
