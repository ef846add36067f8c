//! The playback: a recording as the app's world, with every frame's decisions checked.

use bevy_app::{App, Plugin, Startup, Update};
use bevy_ecs::prelude::*;
use tacpalm_core::{
    Arm, ArmPose, Clock, Fault, FrameCaptured, MotionDone, Palm, SensorFrame, TacPalmSet,
};

use crate::format::{RecordingError, RecordingReader};
use crate::sets::RecordSet;
use crate::snapshot::{DecisionSide, Decisions, FaultIds, first_difference};

/// Plays a recording into the app in place of the world (camera, robot or synthetic world):
/// each app frame gets the recorded palm frame, arm pose and command, arrivals and world
/// faults, and the decisions the pipeline makes from them are compared with the recorded ones
/// ([`PlaybackCheck`]). The first difference ends the run with a fault.
#[derive(Debug)]
pub struct PlaybackPlugin {
    reader: std::sync::Mutex<Option<RecordingReader>>,
}

impl PlaybackPlugin {
    /// Plays what `reader` has left (open it with [`RecordingReader::open`]).
    pub fn new(reader: RecordingReader) -> Self {
        Self {
            reader: std::sync::Mutex::new(Some(reader)),
        }
    }
}

/// Where the replay stands: frames compared, and the first difference if there was one.
#[derive(Resource, Debug, Clone, Default, PartialEq)]
pub struct PlaybackCheck {
    /// App frames whose decisions were compared.
    pub frames_compared: u64,
    /// The first frame whose decisions (or timing) differ from the recording.
    pub divergence: Option<Divergence>,
    /// The recording could not be read on (the frames before were compared).
    pub error: Option<String>,
    /// Recorded frames left unplayed when the replayed run ended (see [`count_unplayed`]).
    pub unplayed: u64,
}

impl PlaybackCheck {
    /// The replay ran every recorded frame and every decision came out the same.
    pub fn identical(&self) -> bool {
        self.divergence.is_none() && self.error.is_none() && self.unplayed == 0
    }
}

/// The first difference between a recording and its replay.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Divergence {
    /// The app frame.
    pub frame: u64,
    /// What differs (`arm`, `pump`, `fingers`, `contact`, `phase`, `events`, `clock`, `end`).
    pub field: String,
    /// The recording's value.
    pub recorded: String,
    /// The replay's value.
    pub replayed: String,
}

impl std::fmt::Display for Divergence {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "frame {}: {} differs (recorded {}, replayed {})",
            self.frame, self.field, self.recorded, self.replayed
        )
    }
}

#[derive(Resource, Debug)]
struct Playback {
    reader: Option<RecordingReader>,
    expected: Option<Decisions>,
    faults: FaultIds,
}

impl Plugin for PlaybackPlugin {
    fn build(&self, app: &mut App) {
        let reader = self.reader.lock().ok().and_then(|mut r| r.take());
        app.insert_resource(Playback {
            reader,
            expected: None,
            faults: FaultIds::default(),
        })
        .init_resource::<PlaybackCheck>()
        .add_systems(Startup, spawn_palm_and_arm)
        .add_systems(Update, play_world_input.in_set(TacPalmSet::Capture))
        .add_systems(
            Update,
            (compare_decisions, stop_at_divergence)
                .chain()
                .in_set(RecordSet::Decisions),
        );
        crate::sets::configure(app);
    }
}

fn spawn_palm_and_arm(mut commands: Commands) {
    commands.spawn(Palm);
    commands.spawn((Arm, ArmPose::default()));
}

/// The world's input of this app frame, from the recording.
#[allow(clippy::too_many_arguments)] // a system: each parameter is one thing the world sets
fn play_world_input(
    mut playback: ResMut<Playback>,
    mut check: ResMut<PlaybackCheck>,
    clock: Res<Clock>,
    mut palm: Single<&mut SensorFrame, With<Palm>>,
    mut arm: Single<&mut ArmPose, With<Arm>>,
    mut captured: MessageWriter<FrameCaptured>,
    mut done: MessageWriter<MotionDone>,
    mut faults: MessageWriter<Fault>,
) {
    let playback = &mut *playback;
    if check.divergence.is_some() || check.error.is_some() {
        return;
    }
    let Some(reader) = playback.reader.as_mut() else {
        return;
    };
    let frame = match reader.next_frame() {
        Ok(Some(frame)) => frame,
        Ok(None) => {
            let ended = Divergence {
                frame: clock.frame,
                field: "end".into(),
                recorded: "the recording ends before this frame".into(),
                replayed: "the replayed run goes on".into(),
            };
            stop(&mut faults, &mut playback.faults, ended.to_string());
            check.divergence = Some(ended);
            return;
        }
        Err(e) => {
            stop(&mut faults, &mut playback.faults, e.to_string());
            check.error = Some(e.to_string());
            return;
        }
    };
    let record = frame.record;
    if record.frame != clock.frame || record.time_s.to_bits() != clock.now_s.to_bits() {
        let off = Divergence {
            frame: clock.frame,
            field: "clock".into(),
            recorded: format!("frame {} at {} s", record.frame, record.time_s),
            replayed: format!("frame {} at {} s", clock.frame, clock.now_s),
        };
        stop(&mut faults, &mut playback.faults, off.to_string());
        check.divergence = Some(off);
        return;
    }
    let input = record.input;
    if let Some(image) = frame.image {
        palm.image = image;
    }
    palm.sequence = input.frame_sequence;
    palm.timestamp_s = input.frame_timestamp_s;
    arm.0 = input.arm_pose;
    for sequence in input.captured {
        captured.write(FrameCaptured { sequence });
    }
    for pose in input.motion_done {
        done.write(MotionDone { pose });
    }
    for fault in input.faults {
        let id = faults.write(Fault {
            source: static_source(&fault.source),
            reason: fault.reason,
        });
        playback.faults.mark(id);
    }
    playback.expected = Some(record.decisions);
}

/// Compares this frame's decisions with the recorded ones.
fn compare_decisions(
    mut playback: ResMut<Playback>,
    mut check: ResMut<PlaybackCheck>,
    mut decisions: DecisionSide,
    clock: Res<Clock>,
) {
    let playback = &mut *playback;
    let replayed = decisions.read(&mut playback.faults);
    let Some(recorded) = playback.expected.take() else {
        return;
    };
    check.frames_compared += 1;
    if let Some(d) = first_difference(&recorded, &replayed) {
        check.divergence = Some(Divergence {
            frame: clock.frame,
            field: d.field.into(),
            recorded: d.recorded,
            replayed: d.replayed,
        });
    }
}

/// The first difference stops the run, with a fault saying where.
fn stop_at_divergence(
    mut playback: ResMut<Playback>,
    check: Res<PlaybackCheck>,
    clock: Res<Clock>,
    mut faults: MessageWriter<Fault>,
) {
    if let Some(d) = &check.divergence
        && d.frame == clock.frame
        && check.is_changed()
    {
        stop(&mut faults, &mut playback.faults, d.to_string());
    }
}

/// Ends the run: a fault from the replay itself.
fn stop(faults: &mut MessageWriter<Fault>, ids: &mut FaultIds, reason: String) {
    let id = faults.write(Fault {
        source: "replay",
        reason,
    });
    ids.mark(id);
}

/// After the replayed run has ended: counts the recorded frames it did not play into
/// [`PlaybackCheck::unplayed`] and returns the check.
pub fn count_unplayed(world: &mut World) -> Result<PlaybackCheck, RecordingError> {
    let mut unplayed = 0;
    if let Some(mut playback) = world.get_resource_mut::<Playback>()
        && let Some(reader) = playback.reader.as_mut()
    {
        while reader.next_frame()?.is_some() {
            unplayed += 1;
        }
    }
    let mut check = world
        .get_resource::<PlaybackCheck>()
        .cloned()
        .unwrap_or_default();
    check.unplayed = unplayed;
    Ok(check)
}

/// A fault's source as the `&'static str` a [`Fault`] carries: the worlds' own names, else
/// `"recorded world"`.
fn static_source(source: &str) -> &'static str {
    const KNOWN: [&str; 8] = [
        "sim", "sim-arm", "mg400", "camera", "folder", "replay", "sensor", "record",
    ];
    KNOWN
        .into_iter()
        .find(|k| *k == source)
        .unwrap_or("recorded world")
}
