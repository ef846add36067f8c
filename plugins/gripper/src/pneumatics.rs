//! The chamber-pressure model of the soft fingers and the pump box, kPa above ambient, s.
//!
//! - Inflating: the diaphragm pump's flow falls as the back pressure nears its stall
//!   pressure, `dP/dt = rate · (1 − P / stall)`.
//! - Venting: the chamber empties through the vent valve, `dP/dt = −P / vent_time`.
//! - Holding: both valves shut; seals leak slowly, `dP/dt = −P / leak_time`.
//!
//! Each law is integrated exactly over a step, so the result does not depend on the frame
//! rate. The controller uses the nominal values to estimate the pressure it cannot measure;
//! the synthetic world uses the same laws with each finger's own deviations.

use serde::{Deserialize, Serialize};
use tacpalm_core::PumpCommand;

use crate::GripperError;

/// Pneumatic parameters of one finger and the pump box, as written in a scene file.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Pneumatics {
    /// Initial rise rate while inflating from ambient, kPa/s.
    pub inflate_rate_kpa_s: f64,
    /// Pressure at which the pump stalls, kPa.
    pub stall_kpa: f64,
    /// Time constant of venting, s.
    pub vent_time_s: f64,
    /// Time constant of the leak with both valves shut, s.
    pub leak_time_s: f64,
}

impl Default for Pneumatics {
    fn default() -> Self {
        Self {
            inflate_rate_kpa_s: 40.0,
            stall_kpa: 80.0,
            vent_time_s: 0.2,
            leak_time_s: 200.0,
        }
    }
}

impl Pneumatics {
    /// Checks every parameter.
    pub fn validate(&self) -> Result<(), GripperError> {
        for (name, value) in [
            ("inflate_rate_kpa_s", self.inflate_rate_kpa_s),
            ("stall_kpa", self.stall_kpa),
            ("vent_time_s", self.vent_time_s),
            ("leak_time_s", self.leak_time_s),
        ] {
            if !(value > 0.0 && value.is_finite()) {
                return Err(GripperError::BadSetting {
                    name,
                    value,
                    hint: "",
                });
            }
        }
        Ok(())
    }

    /// The chamber pressure after `dt_s` seconds with the valves set to `valves`, starting
    /// from `pressure_kpa`.
    pub fn next_pressure(&self, pressure_kpa: f64, valves: PumpCommand, dt_s: f64) -> f64 {
        match valves {
            PumpCommand::Inflate => {
                let k = self.inflate_rate_kpa_s / self.stall_kpa;
                self.stall_kpa - (self.stall_kpa - pressure_kpa) * (-k * dt_s).exp()
            }
            PumpCommand::Vent => pressure_kpa * (-dt_s / self.vent_time_s).exp(),
            PumpCommand::Hold => pressure_kpa * (-dt_s / self.leak_time_s).exp(),
        }
    }

    /// The same finger with its flow rate scaled by `flow` and its leak time by `seal`
    /// (a finger's deviation from the nominal one; 1 and 1 give the nominal finger).
    pub fn scaled(&self, flow: f64, seal: f64) -> Self {
        Self {
            inflate_rate_kpa_s: self.inflate_rate_kpa_s * flow,
            leak_time_s: self.leak_time_s * seal,
            ..*self
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn integration_is_exact_whatever_the_step() {
        let p = Pneumatics::default();
        for valves in [PumpCommand::Inflate, PumpCommand::Vent, PumpCommand::Hold] {
            let once = p.next_pressure(10.0, valves, 1.0);
            let mut many = 10.0;
            for _ in 0..30 {
                many = p.next_pressure(many, valves, 1.0 / 30.0);
            }
            assert!((once - many).abs() < 1e-9, "{valves:?}: {once} vs {many}");
        }
    }

    #[test]
    fn inflating_rises_towards_stall_venting_falls_to_ambient_holding_leaks_slowly() {
        let p = Pneumatics::default();
        let up = p.next_pressure(0.0, PumpCommand::Inflate, 0.1);
        assert!((up - 3.95).abs() < 0.05, "{up}");
        assert!(p.next_pressure(79.0, PumpCommand::Inflate, 10.0) < p.stall_kpa);
        assert!(p.next_pressure(30.0, PumpCommand::Vent, 2.0) < 0.01);
        let held = p.next_pressure(30.0, PumpCommand::Hold, 5.0);
        assert!(held < 30.0 && held > 29.0, "{held}");
    }
}
