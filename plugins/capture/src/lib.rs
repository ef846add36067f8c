//! Frame sources other than the synthetic world. [`ReplayPlugin`] plays a folder of recorded
//! palm frames (`image_{n}.png`, as `tacpalm collect` and Bristol datasets name them, or any
//! PNGs in name order) into the palm's `SensorFrame`, one per app frame, so recorded data runs
//! through exactly the sensor, contact and perception plugins a live camera feeds. The arm
//! stands still: a replay has no robot.
//!
//! The USB camera (nokhwa, behind a `camera` feature) is the next source; it is not here yet.

#![warn(missing_docs)]

mod replay;

pub use replay::{ReplayConfig, ReplayError, ReplayPlugin, frame_paths};
