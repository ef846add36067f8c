//! Grasp mechanics of the synthetic world, as plain functions: where closing fingers meet an
//! object ([`section`]), the fingers' forces ([`fingers`]), and what those forces do to it
//! while it lies on the table and once it is lifted ([`hold`]). Quasi-static: every frame
//! the object is moved to where the forces balance, or sinks at the rate the contacts' creep
//! allows. Parameters and their sources: `docs/sim-model.md`.

pub mod fingers;
pub mod hold;
pub mod section;

pub use fingers::{FingerContact, FingerModel, Squeeze, squeeze};
pub use hold::{FallCause, Fingers, ObjectInHand, Support, SupportModel, hold_step, settle};
