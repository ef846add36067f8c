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

impl Mg400Config {
    /// Checks the settings.
    pub fn validate(&self) -> Result<(), Mg400ConfigError> {
        let bad = |name, why: String| Err(Mg400ConfigError { name, why });
        if self.timeout_ms == 0 {
            return bad("timeout_ms", "must be at least 1".into());
        }
        if !(self.max_speed_mm_s > 0.0 && self.max_speed_mm_s.is_finite()) {
            return bad(
                "max_speed_mm_s",
                format!("must be positive, got {}", self.max_speed_mm_s),
            );
        }
        if !(self.speed_limit_mm_s > 0.0 && self.speed_limit_mm_s.is_finite()) {
            return bad(
                "speed_limit_mm_s",
                format!("must be positive, got {}", self.speed_limit_mm_s),
            );
        }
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
}
