//! The grasp strategy's decisions, from tactile estimates and arm feedback only (paper
//! §IV.E): where the palm goes next after each touch. Curved tops are servoed until the
//! estimated offset and yaw fall below a tolerance; edged tops are explored by tapping until
//! an edge is seen, then across to the opposite edge, which gives the object's width and its
//! centre. Every decision is a plain function of the arm pose and the estimate, so it is
//! unit-tested without an `App`, and it can never see the synthetic world's ground truth
//! (this crate does not depend on it).
//!
//! - [`touch`]: a re-touch — lift, move (and turn) at the lifted height; a descent follows.
//! - [`servo`]: pre-grasp adjustment on curved tops.
//! - [`explore`]: tapping exploration on edged tops, the width `W = D1 + 24·n + D2`.
//! - [`reach`]: the grasp pressure from the object's measured width and the gripper's nominal
//!   reach; objects the fingers cannot hold are refused before the grasp.
//! - [`grasp`]: after the adjustment — close, lift, hold with the loss-of-contact loop, carry
//!   to a known place, release.
//! - [`StrategyPlugin`]: the systems that run these after every touch, through the phases of
//!   [`GraspPhase`] (`plugin`; the grasp's own systems in `grasp_systems`).

#![warn(missing_docs)]

pub mod explore;
pub mod grasp;
pub mod reach;
pub mod servo;
pub mod touch;

mod grasp_systems;
mod plugin;
mod settings;

pub use explore::{EdgeEstimate, EdgeExplorer, ExploreStep, TapConfig, adjustment_angle_deg};
pub use grasp::{GraspConfig, PlaceConfig};
pub use plugin::{Approach, GraspPhase, StrategyConfig, StrategyLog, StrategyPlugin, TopKind};
pub use reach::{CurvedShape, Width};
pub use servo::{CurvedEstimate, ServoConfig, ServoStep, servo_step};
pub use touch::retouch;

/// Why the strategy gave up on a trial.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StrategyError {
    /// The curved-top servo did not converge within its adjustment limit.
    #[error(
        "pose adjustment did not converge after {adjustments} adjustments (last estimate \
         {offset_mm:.2} mm, {yaw_deg:.2}° off); raise `max_adjustments` or the tolerances, or \
         check the pose model on this object"
    )]
    NotConverged {
        /// Adjustments made.
        adjustments: u32,
        /// Last estimated offset, mm.
        offset_mm: f64,
        /// Last estimated yaw error, degrees.
        yaw_deg: f64,
    },
    /// Tapping found no edge within its tap limit.
    #[error(
        "no {which} edge after {taps} taps of {across_mm} mm; the object may be wider than \
         the search covers (raise `max_taps`) or not under the palm"
    )]
    NoEdge {
        /// `first` or `opposite`.
        which: &'static str,
        /// Taps made.
        taps: u32,
        /// Length of each tap, mm.
        across_mm: f64,
    },
    /// Refused before the grasp: the object is wider than the finger roots.
    #[error(
        "refused: the object is {width_mm:.1} mm wide ({how}), wider than the finger roots \
         ({roots_mm:.1} mm apart): the fingertips would land on its top"
    )]
    TooWide {
        /// The object's width across the closing axis, mm.
        width_mm: f64,
        /// How the width was measured.
        how: &'static str,
        /// Twice the fingers' nominal root radius, mm.
        roots_mm: f64,
    },
    /// Refused before the grasp: reaching the object needs more than the gripper's cap.
    #[error(
        "refused: the object is {width_mm:.1} mm wide ({how}); the fingers reach it at \
         {needed_kpa:.1} kPa, above the gripper's cap of {max_kpa:.1} kPa"
    )]
    BeyondCap {
        /// The object's width across the closing axis, mm.
        width_mm: f64,
        /// How the width was measured.
        how: &'static str,
        /// The pressure that reaches it, kPa.
        needed_kpa: f64,
        /// The gripper's cap, kPa.
        max_kpa: f64,
    },
    /// The touch at the grasp pose is not above the support the scene states.
    #[error(
        "the palm touched at z = {touch_z_mm:.1} mm, not above the support \
         (`strategy.grasp.support_z_mm` = {support_z_mm:.1} mm): the stated support height \
         is wrong for this object"
    )]
    BelowSupport {
        /// Where contact was declared at the grasp pose, robot base z, mm.
        touch_z_mm: f64,
        /// The stated support height, robot base z, mm.
        support_z_mm: f64,
    },
    /// A setting is out of range.
    #[error("strategy setting `{name}` = {value} must be positive and finite")]
    BadSetting {
        /// The setting.
        name: &'static str,
        /// Its value.
        value: f64,
    },
    /// A setting is outside its range.
    #[error("strategy setting `{name}` = {value} must be {rule}")]
    OutOfRange {
        /// The setting.
        name: &'static str,
        /// Its value, as written.
        value: String,
        /// The allowed values, with the unit.
        rule: &'static str,
    },
}

/// Largest distance a strategy setting may move the palm, mm: 2 m, several times the MG400's
/// reach (440 mm).
pub const MAX_TRAVEL_MM: f64 = 2000.0;

/// Most adjustments or taps a trial may allow: at a few seconds each, a run of an hour.
pub const MAX_STEPS: u32 = 1000;

/// Checks that every named setting is finite and within `[lo, hi]`; `rule` says so in words.
pub(crate) fn check_range(
    settings: &[(&'static str, f64)],
    lo: f64,
    hi: f64,
    rule: &'static str,
) -> Result<(), StrategyError> {
    match settings
        .iter()
        .find(|(_, v)| !(v.is_finite() && (lo..=hi).contains(v)))
    {
        Some(&(name, value)) => Err(StrategyError::OutOfRange {
            name,
            value: format!("{value:?}"),
            rule,
        }),
        None => Ok(()),
    }
}

/// Checks that a count is in [`lo`, [`MAX_STEPS`]], `lo` 0 or 1.
pub(crate) fn check_steps(name: &'static str, value: u32, lo: u32) -> Result<(), StrategyError> {
    if (lo..=MAX_STEPS).contains(&value) {
        Ok(())
    } else {
        Err(StrategyError::OutOfRange {
            name,
            value: value.to_string(),
            rule: if lo == 0 {
                "in [0, 1000]"
            } else {
                "in [1, 1000]"
            },
        })
    }
}

/// Checks that every named setting is positive and finite.
pub(crate) fn check_positive(settings: &[(&'static str, f64)]) -> Result<(), StrategyError> {
    match settings.iter().find(|(_, v)| !(*v > 0.0 && v.is_finite())) {
        Some(&(name, value)) => Err(StrategyError::BadSetting { name, value }),
        None => Ok(()),
    }
}
