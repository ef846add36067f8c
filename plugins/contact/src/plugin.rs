//! The contact plugin: reference capture, contact and loss-of-contact detection, the
//! descent that stops on contact, and the guard that enforces the indentation limit — from
//! the first touch of every descent (SSIM below the free skin's noise floor) or the declared
//! contact, whichever comes first.

use bevy_app::{App, Plugin, Update};
use bevy_ecs::prelude::*;
use serde::{Deserialize, Serialize};
use tacpalm_core::{
    Arm, ArmIntent, ArmPose, Clock, ContactDetected, ContactLost, ContactRegained, ContactReset,
    ContactSettled, ContactState, ContactStatus, DepthLimit, Fault, MotionDone, Palm, Pose,
    ProcessedFrame, ReferenceFrame, Similarity, TacPalmSet, TouchRequested,
};

use crate::descent::{DescentFailure, DescentInput, descent_step};
use crate::detect::{
    ContactError, FirstTouch, Threshold, TouchGuard, depth_limit, is_contact, is_loss_of_contact,
    limit_reference_z, stop_short_z,
};

/// The skin's thickness, mm: the indentation limit must stay below it.
pub const SKIN_THICKNESS_MM: f64 = 5.0;

/// The fastest descent the contact plugin drives, mm/s: at 50 mm/s one 30 Hz frame is already
/// 1.7 mm of a 4 mm budget.
pub const MAX_DESCENT_SPEED_MM_S: f64 = 50.0;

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
    /// Deepest the palm may be driven past the first touch (with `touch_guard`) or the point
    /// where contact was declared, whichever came first, mm (paper: 4, the 5 mm skin less a
    /// 1 mm margin); in (0, 5).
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
    /// The first-touch guard: the indentation limit counts from the first frame below the free
    /// skin's noise floor, and a descent that reaches it without a declared contact stops with
    /// a fault. `None`: the limit counts from a declared contact only (a descent whose contact
    /// is never declared goes on to the floor).
    #[serde(default)]
    pub touch_guard: Option<TouchGuard>,
}

impl ContactConfig {
    /// Checks the settings that thresholds' own types cannot (they are in (0, 1), so finite).
    pub fn validate(&self) -> Result<(), ContactError> {
        if !(self.max_indentation_mm > 0.0 && self.max_indentation_mm < SKIN_THICKNESS_MM) {
            return Err(ContactError::OutOfRange {
                name: "max_indentation_mm",
                value: self.max_indentation_mm,
                range: "(0, 5) mm",
                why: ": the skin is 5 mm thick (the paper's rule is 4 mm)",
            });
        }
        if !(self.descent_speed_mm_s > 0.0 && self.descent_speed_mm_s <= MAX_DESCENT_SPEED_MM_S) {
            return Err(ContactError::OutOfRange {
                name: "descent_speed_mm_s",
                value: self.descent_speed_mm_s,
                range: "(0, 50] mm/s",
                why: ": a faster descent travels most of the 4 mm budget between two frames",
            });
        }
        if !self.z_floor_mm.is_finite() {
            return Err(ContactError::OutOfRange {
                name: "z_floor_mm",
                value: self.z_floor_mm,
                range: "finite mm",
                why: "",
            });
        }
        if let Some(guard) = &self.touch_guard {
            guard.validate(self.max_indentation_mm)?;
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
    /// The palm reached the z floor, or the first-touch guard's stop short of the indentation
    /// limit, without a declared contact (a fault says which).
    Failed,
    /// Not driven by this plugin (`descend: false`).
    Idle,
}

/// The first touch of the current descent, as the guard follows it.
#[derive(Resource, Debug, Clone, Copy, Default)]
struct TouchWatch {
    first: FirstTouch,
    /// The similarity sequence last observed: each frame counts once.
    seen: Option<u64>,
}

impl TouchWatch {
    /// The first touch's reference height, mm, if the guard is on and the skin touched.
    fn reference_z(&self, guard: Option<&TouchGuard>) -> Option<f64> {
        guard.and_then(|g| self.first.reference_z(g.felt_within_mm))
    }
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
struct ContactSettings(ContactConfig);

impl Plugin for ContactPlugin {
    fn build(&self, app: &mut App) {
        let c = self.config;
        app.insert_resource(ContactSettings(c))
            .init_resource::<Descent>()
            .init_resource::<TouchWatch>()
            .insert_resource(depth_limit(c.z_floor_mm, None, c.max_indentation_mm))
            .add_systems(
                Update,
                (
                    capture_reference,
                    start_retouch,
                    forget_contact,
                    watch_first_touch,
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
    settings: Res<ContactSettings>,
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

/// A re-touch: forgets the last contact and first touch, and lowers the palm again from where
/// it is.
fn start_retouch(
    mut requests: MessageReader<TouchRequested>,
    mut descent: ResMut<Descent>,
    mut watch: ResMut<TouchWatch>,
    mut state: Single<&mut ContactState, With<Palm>>,
) {
    if requests.read().count() == 0 {
        return;
    }
    **state = ContactState::default();
    watch.first = FirstTouch::default();
    *descent = Descent::Descending;
    tracing::debug!("re-touch: descending again");
}

/// A reset: forgets the last contact and first touch, leaving the descent as it is (a tap
/// sequence lowers the palm itself; the limit then counts from its next contact).
fn forget_contact(
    mut requests: MessageReader<ContactReset>,
    mut watch: ResMut<TouchWatch>,
    mut state: Single<&mut ContactState, With<Palm>>,
) {
    if requests.read().count() == 0 {
        return;
    }
    **state = ContactState::default();
    watch.first = FirstTouch::default();
    tracing::debug!("contact reset");
}

/// Follows each new frame's SSIM against the free skin's noise floor, for the guard: the
/// height of the last frame that looked free, and of the first that did not.
fn watch_first_touch(
    settings: Res<ContactSettings>,
    mut watch: ResMut<TouchWatch>,
    similarity: Single<&Similarity, With<Palm>>,
    arm: Single<&ArmPose, With<Arm>>,
) {
    let (Some(guard), Some(ssim)) = (settings.0.touch_guard, similarity.ssim) else {
        return;
    };
    if !settings.0.detect || watch.seen == Some(similarity.sequence) {
        return;
    }
    watch.seen = Some(similarity.sequence);
    if watch.first.observe(ssim, arm.0.z, guard.threshold) {
        tracing::info!(
            ssim,
            z_mm = arm.0.z,
            "first touch: SSIM below the free skin's noise floor"
        );
    }
}

/// Declares contact when SSIM falls below the threshold.
fn detect_contact(
    settings: Res<ContactSettings>,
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
    settings: Res<ContactSettings>,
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
/// after pressing on by `press_mm` (touch-then-press): [`descent_step`] on the frame's facts.
/// The palm moves down only on ticks with a new frame (else each lost frame would let it press
/// deeper before contact is declared). With the first-touch guard, once the skin has touched
/// the descent aims no lower than one frame's travel and the latency's above the indentation
/// limit, and arriving there without a declared contact is a fault: the contact threshold is
/// too low for this object.
#[allow(clippy::too_many_arguments)]
fn descend_until_contact(
    settings: Res<ContactSettings>,
    clock: Res<Clock>,
    watch: Res<TouchWatch>,
    mut descent: ResMut<Descent>,
    mut contacts: MessageReader<ContactDetected>,
    mut arrivals: MessageReader<MotionDone>,
    arm: Single<&ArmPose, With<Arm>>,
    palm: Single<&ProcessedFrame, With<Palm>>,
    mut intents: MessageWriter<ArmIntent>,
    mut last_seen: Local<Option<u64>>,
    mut settled: MessageWriter<ContactSettled>,
    mut faults: MessageWriter<Fault>,
) {
    let pose = *arm;
    let fresh = *last_seen != Some(palm.sequence);
    *last_seen = Some(palm.sequence);
    let arrived = arrivals.read().count() > 0;
    let contact = contacts.read().last().copied();
    let c = &settings.0;
    let speed = c.descent_speed_mm_s;
    // Once the skin has touched: where the descent stops short of the limit (if above the floor).
    let guard_stop_z = c.touch_guard.and_then(|g| {
        let reference = watch.reference_z(Some(&g))?;
        let limit = depth_limit(c.z_floor_mm, Some(reference), c.max_indentation_mm);
        let stop = stop_short_z(limit.lowest_z_mm, speed, clock.step_s, g.latency_s);
        (stop > c.z_floor_mm).then_some(stop)
    });
    let input = DescentInput {
        palm: pose.0,
        contact: contact.map(|detected| detected.pose),
        arrived,
        fresh,
        guard_stop_z,
    };
    let step = descent_step(*descent, &input, c);
    *descent = step.descent;
    if let Some(command) = step.command {
        intents.write(ArmIntent::contact(command));
    }
    if let Some(pose) = step.settled {
        settled.write(ContactSettled { pose });
    }
    let reason = match step.failure {
        None => return,
        Some(DescentFailure::GuardStop) => {
            let reason = guard_fault_reason(c, &watch.first, pose.0.z);
            tracing::warn!("{reason}");
            reason
        }
        Some(DescentFailure::Floor) => format!(
            "lowered the palm to the z floor ({} mm) without feeling contact; check that an object is under the palm, or lower `contact.z_floor_mm`",
            c.z_floor_mm
        ),
    };
    faults.write(Fault {
        source: "contact",
        reason,
    });
}

/// Why the guard stopped a descent: how far past the first touch, and what to do.
fn guard_fault_reason(c: &ContactConfig, first: &FirstTouch, z_mm: f64) -> String {
    let past = first.touch_z_mm.map_or(0.0, |t| t - z_mm);
    let lowest = first
        .min_ssim
        .map_or(String::new(), |s| format!(" (lowest SSIM {s:.3})"));
    format!(
        "pressed {past:.1} mm past first touch without SSIM crossing the contact threshold {:.3}{lowest}; the threshold is too low for this object: the palm stopped short of the {} mm indentation limit. Use touch-then-press (`contact.touch`) or a threshold calibrated on objects like this one",
        c.threshold.get(),
        c.max_indentation_mm
    )
}

/// The safety rule: no command goes below the z floor or deeper than the indentation limit
/// past the first touch or the declared contact, whichever came first. Publishes the limit
/// as [`DepthLimit`] every frame: the arm's owner clamps every command to it, and robot
/// plugins check the measured pose against it.
fn limit_indentation(
    settings: Res<ContactSettings>,
    watch: Res<TouchWatch>,
    mut limit: ResMut<DepthLimit>,
    palm: Single<&ContactState, With<Palm>>,
) {
    let c = &settings.0;
    let reference = limit_reference_z(
        watch.reference_z(c.touch_guard.as_ref()),
        palm.declared_at.map(|p| p.z),
    );
    let now = depth_limit(c.z_floor_mm, reference, c.max_indentation_mm);
    if *limit != now {
        *limit = now;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn config() -> ContactConfig {
        ContactConfig {
            threshold: Threshold::new(0.62).unwrap(),
            loss_threshold: None,
            descent_speed_mm_s: 5.0,
            settle_frames: 5,
            max_indentation_mm: 4.0,
            z_floor_mm: -95.0,
            descend: true,
            detect: true,
            press_mm: None,
            touch_guard: Some(TouchGuard {
                threshold: Threshold::new(0.963).unwrap(),
                felt_within_mm: 0.65,
                latency_s: 0.0,
            }),
        }
    }

    /// A way to break the settings, the field it breaks, and the range the error must name.
    type Case = (fn(&mut ContactConfig), &'static str, &'static str);

    #[test]
    fn settings_out_of_their_physical_range_are_refused_naming_field_and_range() {
        assert!(config().validate().is_ok());
        let cases: [Case; 8] = [
            (
                |c| c.max_indentation_mm = 1e9,
                "max_indentation_mm",
                "(0, 5) mm",
            ),
            (
                |c| c.max_indentation_mm = 5.0,
                "max_indentation_mm",
                "(0, 5) mm",
            ),
            (
                |c| c.max_indentation_mm = f64::NAN,
                "max_indentation_mm",
                "(0, 5) mm",
            ),
            (
                |c| c.descent_speed_mm_s = 0.0,
                "descent_speed_mm_s",
                "(0, 50] mm/s",
            ),
            (
                |c| c.descent_speed_mm_s = 51.0,
                "descent_speed_mm_s",
                "(0, 50] mm/s",
            ),
            (
                |c| c.descent_speed_mm_s = f64::INFINITY,
                "descent_speed_mm_s",
                "(0, 50] mm/s",
            ),
            (|c| c.z_floor_mm = f64::NAN, "z_floor_mm", "finite"),
            (
                |c| c.touch_guard.as_mut().unwrap().felt_within_mm = 4.5,
                "touch_guard.felt_within_mm",
                "[0, max_indentation_mm) mm",
            ),
        ];
        for (break_it, field, range) in cases {
            let mut c = config();
            break_it(&mut c);
            let e = c.validate().unwrap_err().to_string();
            assert!(e.contains(field) && e.contains(range), "{field}: {e}");
        }
        let mut c = config();
        c.press_mm = Some(4.5);
        assert!(
            c.validate()
                .unwrap_err()
                .to_string()
                .contains("indentation limit")
        );
    }
}
