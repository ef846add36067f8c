//! The fingers' nominal reach: how far an unloaded fingertip closes with chamber pressure.
//! The strategy uses it to choose a pressure that reaches the object it measured, and to
//! refuse objects the fingers cannot hold ([`tacpalm_core::FingerReach`]).
//!
//! It is a *nominal* model, not a measurement: a straight line through two stated figures of
//! the paper's two-finger gripper. The paper gives no reach curve; the figures are the design
//! assumptions `docs/sim-model.md` states for the fingers: roots 45 mm from the palm axis
//! (objects up to 90 mm fit between them, the paper's "graspable with one hand"), and a free
//! fingertip that closes 1 mm per kPa (at 25 kPa it just reaches the 40 mm palm's rim, at
//! 45 kPa the axis). The synthetic world's fingers (`tacpalm_sim`'s `FingerModel`) default to
//! the same numbers by construction (a test there pins them). On a real gripper, measure the
//! free fingertip's radius at two pressures and write them in the scene
//! (`gripper: (reach: (…))`); the strategy's reach margin (`strategy.grasp.reach_margin_mm`)
//! absorbs a few millimetres of difference.

use serde::{Deserialize, Serialize};
use tacpalm_core::FingerReach;

use crate::GripperError;

/// The nominal reach model, as written in a scene file (`gripper: (reach: (…))`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NominalReach {
    /// Distance of the finger roots from the palm axis, mm; in (0, 500]. Objects wider than
    /// twice this cannot be gripped: the fingertips land on their top.
    pub root_radius_mm: f64,
    /// How far an unloaded fingertip closes towards the palm axis per kPa, mm/kPa; in
    /// (0, 100].
    pub closing_mm_per_kpa: f64,
}

impl Default for NominalReach {
    fn default() -> Self {
        Self {
            root_radius_mm: 45.0,
            closing_mm_per_kpa: 1.0,
        }
    }
}

impl NominalReach {
    /// Checks both figures are finite and in range; the error names the field.
    pub fn validate(&self) -> Result<(), GripperError> {
        for (name, value, hi, hint) in [
            (
                "reach.root_radius_mm",
                self.root_radius_mm,
                500.0,
                " and at most 500 mm",
            ),
            (
                "reach.closing_mm_per_kpa",
                self.closing_mm_per_kpa,
                100.0,
                " and at most 100 mm/kPa",
            ),
        ] {
            if !(value > 0.0 && value <= hi) {
                return Err(GripperError::BadSetting { name, value, hint });
            }
        }
        Ok(())
    }

    /// The reach the gripper entity carries: this model with the gripper's cap `max_kpa`.
    pub fn with_cap(&self, max_kpa: f64) -> FingerReach {
        FingerReach {
            root_radius_mm: self.root_radius_mm,
            closing_mm_per_kpa: self.closing_mm_per_kpa,
            max_kpa,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_nominal_fingers_just_reach_the_palm_rim_at_25_kpa() {
        let reach = NominalReach::default().with_cap(60.0);
        assert_eq!(reach.free_radius_mm(25.0), 20.0);
        assert_eq!(reach.free_radius_mm(0.0), 45.0);
        assert_eq!(reach.max_kpa, 60.0);
    }

    #[test]
    fn bad_figures_name_their_field() {
        for (reach, name) in [
            (
                NominalReach {
                    root_radius_mm: f64::NAN,
                    ..NominalReach::default()
                },
                "reach.root_radius_mm",
            ),
            (
                NominalReach {
                    closing_mm_per_kpa: 0.0,
                    ..NominalReach::default()
                },
                "reach.closing_mm_per_kpa",
            ),
            (
                NominalReach {
                    root_radius_mm: 501.0,
                    ..NominalReach::default()
                },
                "reach.root_radius_mm",
            ),
        ] {
            let e = reach.validate().unwrap_err().to_string();
            assert!(e.contains(name), "{name}: {e}");
        }
    }
}
