//! The contact plugin: reference capture, contact and loss-of-contact detection, the
//! descent that stops on contact, and the guard that enforces the indentation limit.

use bevy_app::{App, Plugin, Update};
use bevy_ecs::prelude::*;
use serde::{Deserialize, Serialize};
use tacpalm_core::{
    Arm, ArmCommand, ArmPose, ContactDetected, ContactLost, ContactRegained, ContactSettled,
    ContactState, ContactStatus, Fault, MotionDone, Palm, Pose, ProcessedFrame, ReferenceFrame,
    Similarity, TacPalmSet, TouchRequested,
};

use crate::detect::{ContactError, Threshold, is_contact, is_loss_of_contact, lowest_safe_z};

/// Contact settings, as written in a scene file (thresholds usually come from a calibration).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ContactConfig {
    /// SSIM below this ⇒ contact.
    pub threshold: Threshold,
    /// SSIM above this after touching ⇒ contact lost; `None` disables the detector.
    pub loss_threshold: Option<Threshold>,
    /// Speed of the descent onto the object, mm/s.
    pub descent_speed_mm_s: f64,
    /// Frames to wait at the start (camera settling) before taking the reference.
    pub settle_frames: u32,
    /// Deepest the palm may be driven past the point where contact was declared, mm
    /// (paper: 4, the 5 mm skin less a 1 mm margin).
    pub max_indentation_mm: f64,
    /// Lowest palm height any command may ask for, robot base frame, mm.
    pub z_floor_mm: f64,
    /// Start lowering the palm as soon as the reference is taken.
    pub descend: bool,
    /// Declare contacts at all (`false`: a blind run — no contact, no loss of contact, and so
    /// no indentation limit relative to a contact).
    pub detect: bool,
    /// Touch-then-press: after contact is declared, press on by this much more, mm, then
    /// stop. `None`: stop at the moment of contact (the paper's method).
    pub press_mm: Option<f64>,
}

impl ContactConfig {
    /// Checks the settings that thresholds' own types cannot.
    pub fn validate(&self) -> Result<(), ContactError> {
        for (name, value) in [
            ("descent_speed_mm_s", self.descent_speed_mm_s),
            ("max_indentation_mm", self.max_indentation_mm),
        ] {
            if !(value > 0.0 && value.is_finite()) {
                return Err(ContactError::NotPositive { name, value });
            }
        }
        if let Some(press) = self.press_mm
            && !(press >= 0.0 && press <= self.max_indentation_mm)
        {
            return Err(ContactError::PressTooDeep {
                press_mm: press,
                limit_mm: self.max_indentation_mm,
            });
        }
        Ok(())
    }
}

/// Where the descent stands.
#[derive(Resource, Debug, Clone, Copy, PartialEq, Default)]
pub enum Descent {
    /// Waiting for the reference frame.
    #[default]
    Settling,
    /// Lowering the palm.
    Descending,
    /// Contact declared at this pose; pressing on by the configured travel.
    Pressing(Pose),
    /// Contact was declared and the arm stopped at this pose.
    Stopped(Pose),
    /// The palm reached the z floor without contact.
    Failed,
    /// Not driven by this plugin (`descend: false`).
    Idle,
}

/// Light-contact detection and the descent onto an object.
#[derive(Debug, Clone)]
pub struct ContactPlugin {
    config: ContactConfig,
}

impl ContactPlugin {
    /// A plugin for these settings; fails on settings that make no sense.
    pub fn new(config: ContactConfig) -> Result<Self, ContactError> {
        config.validate()?;
        Ok(Self { config })
    }
}

#[derive(Resource, Debug, Clone, Copy)]
struct Settings(ContactConfig);

impl Plugin for ContactPlugin {
    fn build(&self, app: &mut App) {
        app.insert_resource(Settings(self.config))
            .init_resource::<Descent>()
            .add_systems(
                Update,
                (
                    capture_reference,
                    start_retouch,
                    detect_contact,
                    detect_loss_of_contact,
                )
                    .chain()
                    .in_set(TacPalmSet::Detect),
            )
            .add_systems(Update, descend_until_contact.in_set(TacPalmSet::Descend))
            .add_systems(Update, limit_indentation.in_set(TacPalmSet::Guard));
    }
}

/// Takes the reference frame once the camera has settled, while the palm is still free.
fn capture_reference(
    settings: Res<Settings>,
    mut descent: ResMut<Descent>,
    palm: Single<(&ProcessedFrame, &mut ReferenceFrame), With<Palm>>,
) {
    let (frame, mut reference) = palm.into_inner();
    if reference.image.is_some() || frame.image.is_empty() {
        return;
    }
    if frame.sequence > u64::from(settings.0.settle_frames) {
        reference.image = Some(frame.image.clone());
        tracing::debug!(sequence = frame.sequence, "reference frame captured");
        if *descent == Descent::Settling {
            *descent = if settings.0.descend {
                Descent::Descending
            } else {
                Descent::Idle
            };
        }
    }
}

/// A re-touch: forgets the last contact and lowers the palm again from where it is.
fn start_retouch(
    mut requests: MessageReader<TouchRequested>,
    mut descent: ResMut<Descent>,
    mut state: Single<&mut ContactState, With<Palm>>,
) {
    if requests.read().count() == 0 {
        return;
    }
    **state = ContactState::default();
    *descent = Descent::Descending;
    tracing::debug!("re-touch: descending again");
}

/// Declares contact when SSIM falls below the threshold.
fn detect_contact(
    settings: Res<Settings>,
    palm: Single<(&Similarity, &mut ContactState), With<Palm>>,
    arm: Single<&ArmPose, With<Arm>>,
    mut detected: MessageWriter<ContactDetected>,
) {
    let (similarity, mut state) = palm.into_inner();
    let Some(ssim) = similarity.ssim else { return };
    if !settings.0.detect {
        return;
    }
    if state.status == ContactStatus::Free && is_contact(ssim, settings.0.threshold) {
        let pose = arm.0;
        *state = ContactState {
            status: ContactStatus::Touching,
            declared_at: Some(pose),
        };
        detected.write(ContactDetected {
            ssim,
            pose,
            sequence: similarity.sequence,
        });
        tracing::info!(ssim, z_mm = pose.z, "contact declared");
    }
}

/// Declares loss of contact when SSIM rises above the loss threshold while touching, and
/// its return when SSIM falls back to the threshold (the hold loop tightens in between).
fn detect_loss_of_contact(
    settings: Res<Settings>,
    palm: Single<(&Similarity, &mut ContactState), With<Palm>>,
    mut lost: MessageWriter<ContactLost>,
    mut regained: MessageWriter<ContactRegained>,
) {
    let Some(threshold) = settings.0.loss_threshold else {
        return;
    };
    let (similarity, mut state) = palm.into_inner();
    let Some(ssim) = similarity.ssim else { return };
    let sequence = similarity.sequence;
    match state.status {
        ContactStatus::Touching if is_loss_of_contact(ssim, threshold) => {
            state.status = ContactStatus::Lost;
            lost.write(ContactLost { ssim, sequence });
            tracing::info!(ssim, "contact lost");
        }
        ContactStatus::Lost if !is_loss_of_contact(ssim, threshold) => {
            state.status = ContactStatus::Touching;
            regained.write(ContactRegained { ssim, sequence });
            tracing::info!(ssim, "contact regained");
        }
        _ => {}
    }
}

/// Lowers the palm straight down until contact is declared, then stops the arm — at once, or
/// after pressing on by `press_mm` (touch-then-press). The palm moves down only on ticks with
/// a new frame: while frames are dropped it waits, so it never goes more than one frame's
/// travel past the last frame the detector has seen (else each lost frame would let it press
/// deeper before contact is declared).
#[allow(clippy::too_many_arguments)]
fn descend_until_contact(
    settings: Res<Settings>,
    mut descent: ResMut<Descent>,
    mut contacts: MessageReader<ContactDetected>,
    mut arrivals: MessageReader<MotionDone>,
    arm: Single<(&ArmPose, &mut ArmCommand), With<Arm>>,
    palm: Single<&ProcessedFrame, With<Palm>>,
    mut last_seen: Local<Option<u64>>,
    mut settled: MessageWriter<ContactSettled>,
    mut faults: MessageWriter<Fault>,
) {
    let (pose, mut command) = arm.into_inner();
    let fresh = *last_seen != Some(palm.sequence);
    *last_seen = Some(palm.sequence);
    let arrived = arrivals.read().count() > 0;
    let contact = contacts.read().last().copied();
    let speed = settings.0.descent_speed_mm_s;
    match *descent {
        Descent::Descending => {
            if let Some(contact) = contact {
                match settings.0.press_mm {
                    Some(press) if press > 0.0 => {
                        *command = ArmCommand::move_to(
                            Pose {
                                z: contact.pose.z - press,
                                ..contact.pose
                            },
                            speed,
                        );
                        *descent = Descent::Pressing(contact.pose);
                    }
                    _ => {
                        *command = ArmCommand::stop();
                        *descent = Descent::Stopped(contact.pose);
                        settled.write(ContactSettled { pose: contact.pose });
                    }
                }
            } else if arrived && pose.0.z <= settings.0.z_floor_mm + 1e-9 {
                *command = ArmCommand::stop();
                *descent = Descent::Failed;
                faults.write(Fault {
                    source: "contact",
                    reason: format!(
                        "lowered the palm to the z floor ({} mm) without feeling contact; check that an object is under the palm, or lower `contact.z_floor_mm`",
                        settings.0.z_floor_mm
                    ),
                });
            } else if !fresh {
                *command = ArmCommand::stop();
            } else {
                *command = ArmCommand::move_to(
                    Pose {
                        z: settings.0.z_floor_mm,
                        ..pose.0
                    },
                    speed,
                );
            }
        }
        Descent::Pressing(_) if arrived => {
            *command = ArmCommand::stop();
            *descent = Descent::Stopped(pose.0);
            settled.write(ContactSettled { pose: pose.0 });
        }
        _ => {}
    }
}

/// The safety rule: no command goes below the z floor or deeper than the indentation limit
/// past the point where contact was declared.
fn limit_indentation(
    settings: Res<Settings>,
    palm: Single<&ContactState, With<Palm>>,
    mut arm: Single<&mut ArmCommand, With<Arm>>,
    mut warned_for: Local<Option<f64>>,
) {
    let Some(target) = arm.target else { return };
    let lowest = lowest_safe_z(
        settings.0.z_floor_mm,
        palm.declared_at.map(|p| p.z),
        settings.0.max_indentation_mm,
    );
    if target.z < lowest {
        // Once per command, not once per frame it stays clamped.
        if *warned_for != Some(target.z) {
            tracing::warn!(
                asked = target.z,
                allowed = lowest,
                "command clamped by the indentation limit"
            );
            *warned_for = Some(target.z);
        }
        arm.target = Some(Pose {
            z: lowest,
            ..target
        });
    }
}
