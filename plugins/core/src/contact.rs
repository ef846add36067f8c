//! Similarity to the reference and the contact state decided from it.

use bevy_ecs::prelude::*;
use serde::{Deserialize, Serialize};

use crate::Pose;

/// SSIM between the newest processed frame and the reference frame.
#[derive(Component, Debug, Default, Clone, Copy, PartialEq)]
pub struct Similarity {
    /// SSIM in [−1, 1]; `None` until a reference exists.
    pub ssim: Option<f64>,
    /// The frame sequence it was measured on.
    pub sequence: u64,
}

/// Whether the palm touches something, as decided from SSIM.
#[derive(Debug, Default, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum ContactStatus {
    /// No contact declared yet (or released).
    #[default]
    Free,
    /// Contact declared: SSIM fell below the contact threshold.
    Touching,
    /// Contact lost after touching: SSIM rose above the loss-of-contact threshold.
    Lost,
}

/// The palm's contact state.
#[derive(Component, Debug, Default, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ContactState {
    /// Current status.
    pub status: ContactStatus,
    /// Arm pose at the moment contact was declared (robot base frame).
    pub declared_at: Option<Pose>,
}

/// The deepest the palm may be driven now, robot base frame: written every frame by the
/// contact plugin's guard (`TacPalmSet::Guard`), read by robot plugins to check the
/// *measured* tool height on their own.
#[derive(Resource, Debug, Clone, Copy, PartialEq)]
pub struct DepthLimit {
    /// Lowest allowed palm height, mm: the z floor, or the first touch / declared contact
    /// height less the indentation limit, whichever is higher.
    pub lowest_z_mm: f64,
    /// Height at which the limit's reference touch happened, mm; `None` before any touch.
    pub touch_z_mm: Option<f64>,
    /// The indentation limit past that touch, mm.
    pub max_indentation_mm: f64,
}

impl Default for DepthLimit {
    /// No limit yet: no floor, no touch, the paper's 4 mm.
    fn default() -> Self {
        Self {
            lowest_z_mm: f64::NEG_INFINITY,
            touch_z_mm: None,
            max_indentation_mm: 4.0,
        }
    }
}

/// The newest estimate of what the palm touches and where, from the frame at contact.
#[derive(Component, Debug, Default, Clone, PartialEq, Serialize, Deserialize)]
pub struct PoseEstimate {
    /// The predicted class (`sphere`, `ellipsoid+`, `edge-`, …); empty before the first estimate.
    pub class: String,
    /// The model set that made it (`M1`, `M2`, `M3`, `Single`).
    pub model_set: String,
    /// Relative X of the contact feature, palm frame, mm (`None` where the class has none).
    pub x_mm: Option<f64>,
    /// Relative Y, palm frame, mm.
    pub y_mm: Option<f64>,
    /// Relative yaw, degrees.
    pub yaw_deg: Option<f64>,
    /// Depth, mm (a one-shape model set that learned it).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub z_mm: Option<f64>,
    /// Rotation about the palm's x axis, degrees (a one-shape model set that learned it).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rx_deg: Option<f64>,
    /// Rotation about the palm's y axis, degrees (a one-shape model set that learned it).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ry_deg: Option<f64>,
    /// An edge class that placed the edge outside the perceptual field: a flat top.
    pub flat_top: bool,
    /// The frame it was estimated from.
    pub sequence: u64,
}
