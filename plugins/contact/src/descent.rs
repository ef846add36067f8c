//! One frame of the descent as a plain function: the palm goes down on fresh frames, stops at
//! contact (or presses on, then stops), and fails at the z floor or the first-touch guard's
//! stop. The contact plugin runs it every frame; `tacpalm bench frame` times the same function.

use tacpalm_core::{ArmCommand, Pose};

use crate::{ContactConfig, Descent};

/// What the descent sees this frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DescentInput {
    /// The palm's measured pose (robot base frame).
    pub palm: Pose,
    /// The pose at which contact was declared this frame, if it was.
    pub contact: Option<Pose>,
    /// The arm reported arriving at its last target this frame.
    pub arrived: bool,
    /// This frame brought a new palm image (a dropped frame does not).
    pub fresh: bool,
    /// Once the skin has touched: the height (mm) where the first-touch guard stops the
    /// descent short of the indentation limit, if above the floor.
    pub guard_stop_z: Option<f64>,
}

/// Why a descent failed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DescentFailure {
    /// It reached the guard's stop without a declared contact: the contact threshold is too
    /// low for this object.
    GuardStop,
    /// It reached the z floor without feeling anything.
    Floor,
}

/// What one frame of the descent decides.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DescentStep {
    /// Where the descent stands after the frame.
    pub descent: Descent,
    /// The arm motion it asks for (robot base frame, mm/s), if any.
    pub command: Option<ArmCommand>,
    /// The pose the palm settled at, when the descent ended on a contact this frame.
    pub settled: Option<Pose>,
    /// Why the descent failed this frame, if it did.
    pub failure: Option<DescentFailure>,
}

/// One frame of the descent from `descent` with the settings `c`. Down only on fresh frames,
/// so the palm never goes more than one frame's travel past the last frame the detector has
/// seen; once the skin has touched, no lower than the guard's stop.
pub fn descent_step(descent: Descent, input: &DescentInput, c: &ContactConfig) -> DescentStep {
    let mut step = DescentStep {
        descent,
        command: None,
        settled: None,
        failure: None,
    };
    let speed = c.descent_speed_mm_s;
    let palm = input.palm;
    match descent {
        Descent::Descending => {
            if let Some(contact) = input.contact {
                match c.press_mm {
                    Some(press) if press > 0.0 => {
                        let target = Pose {
                            z: contact.z - press,
                            ..contact
                        };
                        step.command = Some(ArmCommand::move_to(target, speed));
                        step.descent = Descent::Pressing(contact);
                    }
                    _ => {
                        step.command = Some(ArmCommand::stop());
                        step.descent = Descent::Stopped(contact);
                        step.settled = Some(contact);
                    }
                }
            } else if let Some(stop_z) = input.guard_stop_z
                && (input.arrived || palm.z <= stop_z + 1e-9)
            {
                step.command = Some(ArmCommand::stop());
                step.descent = Descent::Failed;
                step.failure = Some(DescentFailure::GuardStop);
            } else if input.arrived && palm.z <= c.z_floor_mm + 1e-9 {
                step.command = Some(ArmCommand::stop());
                step.descent = Descent::Failed;
                step.failure = Some(DescentFailure::Floor);
            } else if !input.fresh {
                step.command = Some(ArmCommand::stop());
            } else {
                let z = input.guard_stop_z.unwrap_or(c.z_floor_mm);
                step.command = Some(ArmCommand::move_to(Pose { z, ..palm }, speed));
            }
        }
        Descent::Pressing(_) if input.arrived => {
            step.command = Some(ArmCommand::stop());
            step.descent = Descent::Stopped(palm);
            step.settled = Some(palm);
        }
        _ => {}
    }
    step
}
