//! What the strategy's systems share: the scene's settings, as a resource, and the arrival
//! test for waypoints.

use bevy_ecs::prelude::*;
use tacpalm_core::{Pose, wrap_deg};

use crate::StrategyConfig;

/// The scene's strategy settings, for the systems.
#[derive(Resource, Debug, Clone, Copy)]
pub(crate) struct StrategySettings(pub(crate) StrategyConfig);

/// True when `pose` is within `tolerance_mm` of `target` (and a tenth of it in degrees).
pub(crate) fn arrived(pose: &Pose, target: &Pose, tolerance_mm: f64) -> bool {
    pose.planar_distance(target) < tolerance_mm
        && (pose.z - target.z).abs() < tolerance_mm
        && wrap_deg(pose.yaw - target.yaw, 360.0).abs() < tolerance_mm / 10.0
}
