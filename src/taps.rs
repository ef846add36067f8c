//! A tap sequence through the app, on the robot or the synthetic world alike: for each tap
//! the palm moves above the pose, descends to it at the descent speed, waits for the frames
//! to settle, takes the newest frame, and rises again. Every limit of a run holds — the arm's
//! one owner clamps each command to the z floor and to the indentation limit past this tap's
//! contact (the contact plugin forgets the last one before each tap), the robot's guard and
//! the frame watchdog stop the run on a fault, and Ctrl-C ends it at the next frame.

use std::collections::VecDeque;

use bevy_app::{App, Plugin, Update};
use bevy_ecs::prelude::*;
use image::GrayImage;
use tacpalm_core::{
    Arm, ArmCommand, ArmIntent, ArmPose, Clock, ContactReset, Fault, Palm, Pose, ProcessedFrame,
    ReferenceFrame, SensorFrame, Similarity, TacPalmSet,
};

/// How close the arm must come to a target to have arrived: mm and degrees.
const ARRIVED_MM: f64 = 0.2;
const ARRIVED_DEG: f64 = 0.5;

/// One tap: where the palm waits above it, and the pose it descends to (robot base frame).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tap {
    /// Its number in the whole sequence (a dataset row).
    pub index: usize,
    /// Above the pose, free of the object.
    pub above: Pose,
    /// The pose at the tap's depth.
    pub target: Pose,
}

/// What a tap took.
#[derive(Debug, Clone, PartialEq)]
pub struct TapTaken {
    /// The tap.
    pub tap: Tap,
    /// The pose the arm was commanded to at the bottom (the tap's, or the indentation limit's
    /// where that clamped it), robot base frame.
    pub commanded: Pose,
    /// The pose the arm reported there.
    pub measured: Pose,
    /// The newest processed frame there.
    pub processed: GrayImage,
    /// The newest raw frame there.
    pub raw: GrayImage,
    /// Its SSIM to the free reference.
    pub ssim: Option<f64>,
    /// The SSIM of the newest frame when the palm had come to rest above the pose (free).
    pub free_ssim: Option<f64>,
    /// Each new frame's (arm z mm, SSIM) on the way down, in order.
    pub descent: Vec<(f64, f64)>,
}

/// Speeds and waits of a tap sequence.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TapSettings {
    /// Moves between taps, mm/s.
    pub move_speed_mm_s: f64,
    /// The descent onto the object and the rise, mm/s.
    pub descent_speed_mm_s: f64,
    /// New frames to wait at the bottom before taking one.
    pub settle_frames: u32,
    /// Longest a move may take before the sequence gives up with a fault, s.
    pub move_timeout_s: f64,
    /// Height the palm comes from and goes back to, above every object in reach, robot base
    /// frame z, mm: it enters over the first tap and leaves over the last at this height.
    pub travel_z_mm: f64,
}

/// The taps still to do, the one under way and what the done ones took (drained by the
/// caller).
#[derive(Resource, Debug)]
pub struct TapQueue {
    pending: VecDeque<Tap>,
    current: Option<(Tap, Phase, f64)>,
    /// Taps taken since the caller last drained them, in order.
    pub taken: Vec<TapTaken>,
    settings: TapSettings,
    /// Whether the palm has come down from the travel height to the first tap.
    entered: bool,
    /// Whether the palm is back at the travel height after the last tap.
    left: bool,
    /// The tap under way's free SSIM and descent ([`TapTaken`]).
    free_ssim: Option<f64>,
    descent: Vec<(f64, f64)>,
    /// The last frame the descent noted.
    noted: Option<u64>,
}

impl TapQueue {
    /// Whether every tap is done and the palm is back at the travel height.
    pub fn finished(&self) -> bool {
        self.pending.is_empty() && self.current.is_none() && self.left
    }
}

/// Where the tap under way is.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Phase {
    /// Over the first tap at the travel height.
    Enter,
    ToAbove,
    Down,
    Settle {
        frames: u32,
        last: u64,
    },
    Up,
    /// Back at the travel height after the last tap.
    Leave,
}

/// Runs `taps` in order with `settings`.
pub struct TapPlugin {
    taps: Vec<Tap>,
    settings: TapSettings,
}

impl TapPlugin {
    /// A sequence of `taps`.
    pub fn new(taps: Vec<Tap>, settings: TapSettings) -> Self {
        Self { taps, settings }
    }
}

impl Plugin for TapPlugin {
    fn build(&self, app: &mut App) {
        app.insert_resource(TapQueue {
            pending: self.taps.iter().copied().collect(),
            current: None,
            taken: Vec::new(),
            settings: self.settings,
            entered: false,
            left: self.taps.is_empty(),
            free_ssim: None,
            descent: Vec::new(),
            noted: None,
        })
        .add_systems(Update, step_taps.in_set(TacPalmSet::Decide));
    }
}

/// Whether `pose` is at `target`: within 0.2 mm and 0.5°.
pub(crate) fn at(pose: &Pose, target: &Pose) -> bool {
    let d = (pose.x - target.x)
        .hypot(pose.y - target.y)
        .hypot(pose.z - target.z);
    d < ARRIVED_MM && tacpalm_core::wrap_deg(pose.yaw - target.yaw, 360.0).abs() < ARRIVED_DEG
}

/// The palm's frames as the tap reads them.
type PalmView<'a> = (
    &'a SensorFrame,
    &'a ProcessedFrame,
    &'a Similarity,
    &'a ReferenceFrame,
);

/// Moves the tap under way on by what the arm and camera did this frame.
#[allow(clippy::too_many_arguments)] // a system: each parameter is one thing it reads or sends
fn step_taps(
    mut queue: ResMut<TapQueue>,
    clock: Res<Clock>,
    arm: Single<(&ArmPose, &ArmCommand), With<Arm>>,
    palm: Single<PalmView, With<Palm>>,
    mut intents: MessageWriter<ArmIntent>,
    mut resets: MessageWriter<ContactReset>,
    mut faults: MessageWriter<Fault>,
) {
    let (pose, command) = (arm.0.0, *arm.1);
    let (raw, processed, similarity, reference) = *palm;
    if reference.image.is_none() {
        return; // the reference of the free skin comes first
    }
    let s = queue.settings;
    let travel = |p: Pose| Pose {
        z: s.travel_z_mm,
        ..p
    };
    let move_to = |target: Pose, speed| ArmIntent::strategy(ArmCommand::move_to(target, speed));
    let Some((tap, phase, since)) = queue.current.or_else(|| {
        let tap = queue.pending.front().copied()?;
        resets.write(ContactReset);
        let (target, phase) = match queue.entered {
            true => (tap.above, Phase::ToAbove),
            false => (travel(tap.above), Phase::Enter),
        };
        intents.write(move_to(target, s.move_speed_mm_s));
        queue.pending.pop_front();
        Some((tap, phase, clock.now_s))
    }) else {
        return;
    };
    if phase == Phase::Down
        && queue.noted != Some(similarity.sequence)
        && let Some(ssim) = similarity.ssim
    {
        queue.noted = Some(similarity.sequence);
        queue.descent.push((pose.z, ssim));
    }
    let next = match phase {
        Phase::Enter if at(&pose, &travel(tap.above)) => {
            queue.entered = true;
            intents.write(move_to(tap.above, s.move_speed_mm_s));
            Some(Phase::ToAbove)
        }
        Phase::ToAbove if at(&pose, &tap.above) => {
            queue.free_ssim = similarity.ssim;
            queue.descent.clear();
            intents.write(ArmIntent::strategy(ArmCommand::move_to(
                tap.target,
                s.descent_speed_mm_s,
            )));
            Some(Phase::Down)
        }
        // Down to the commanded pose: the tap's, or the limit's where that clamped it.
        Phase::Down if clock.now_s > since && command.target.is_some_and(|t| at(&pose, &t)) => {
            Some(Phase::Settle {
                frames: 0,
                last: processed.sequence,
            })
        }
        Phase::Settle { frames, last } if processed.sequence != last => {
            if frames + 1 < s.settle_frames {
                Some(Phase::Settle {
                    frames: frames + 1,
                    last: processed.sequence,
                })
            } else {
                let queue = &mut *queue;
                queue.taken.push(TapTaken {
                    tap,
                    commanded: command.target.unwrap_or(pose),
                    measured: pose,
                    processed: processed.image.clone(),
                    raw: raw.image.clone(),
                    ssim: similarity.ssim,
                    free_ssim: queue.free_ssim,
                    descent: std::mem::take(&mut queue.descent),
                });
                intents.write(ArmIntent::strategy(ArmCommand::move_to(
                    tap.above,
                    s.descent_speed_mm_s,
                )));
                Some(Phase::Up)
            }
        }
        Phase::Up if at(&pose, &tap.above) && !queue.pending.is_empty() => {
            queue.current = None;
            return;
        }
        Phase::Up if at(&pose, &tap.above) => {
            intents.write(move_to(travel(tap.above), s.move_speed_mm_s));
            Some(Phase::Leave)
        }
        Phase::Leave if at(&pose, &travel(tap.above)) => {
            queue.left = true;
            queue.current = None;
            return;
        }
        _ => None,
    };
    match next {
        Some(phase) => queue.current = Some((tap, phase, clock.now_s)),
        None if clock.now_s - since > s.move_timeout_s => {
            faults.write(Fault {
                source: "taps",
                reason: format!(
                    "tap {}: the arm did not get on from {phase:?} in {} s (it is at {pose:?})",
                    tap.index, s.move_timeout_s
                ),
            });
            queue.current = None;
            queue.pending.clear();
        }
        None => queue.current = Some((tap, phase, since)),
    }
}
