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

/// The newest estimate of what the palm touches and where, from the frame at contact.
#[derive(Component, Debug, Default, Clone, PartialEq, Serialize, Deserialize)]
pub struct PoseEstimate {
    /// The predicted class (`sphere`, `ellipsoid+`, `edge-`, …); empty before the first estimate.
    pub class: String,
    /// The model set that made it (`M1`, `M2`, `M3`).
    pub model_set: String,
    /// Relative X of the contact feature, palm frame, mm (`None` where the class has none).
    pub x_mm: Option<f64>,
    /// Relative Y, palm frame, mm.
    pub y_mm: Option<f64>,
    /// Relative yaw, degrees.
    pub yaw_deg: Option<f64>,
    /// An edge class that placed the edge outside the perceptual field: a flat top.
    pub flat_top: bool,
    /// The frame it was estimated from.
    pub sequence: u64,
}
