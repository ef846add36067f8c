//! Light contact, as in the paper's §IV.B: capture the undeformed reference frame while the
//! palm is free, lower the palm at a set speed, and declare contact the moment SSIM to the
//! reference falls below a calibrated threshold, stopping the arm. The inverse detector (loss
//! of contact: SSIM rising above a second threshold) is here too, for the hold phase.
//!
//! - [`detect`]: the detectors and the safety rule as plain functions, with the first-touch
//!   guard ([`TouchGuard`], [`FirstTouch`]): every descent's indentation limit counts from the
//!   first frame below the free skin's noise floor, whatever the contact threshold.
//! - [`descent`]: one frame of the descent as a plain function ([`descent::descent_step`]).
//! - [`ContactPlugin`]: systems for reference capture, detection, descent and the guard, which
//!   publishes the limit as `tacpalm_core::DepthLimit`.

#![warn(missing_docs)]

pub mod descent;
pub mod detect;

mod plugin;

pub use detect::{ContactError, FirstTouch, Threshold, TouchGuard};
pub use plugin::{
    ContactConfig, ContactPlugin, Descent, MAX_DESCENT_SPEED_MM_S, SKIN_THICKNESS_MM,
};
