//! The recorder: writes every app frame's world input and decisions to a recording.

use std::path::PathBuf;

use bevy_app::{App, Plugin, Update};
use bevy_ecs::prelude::*;
use tacpalm_core::{Clock, Palm, SensorFrame};

use crate::format::{RecordingError, RecordingHeader, RecordingWriter};
use crate::sets::RecordSet;
use crate::snapshot::{DecisionSide, Decisions, FaultIds, FrameRecord, WorldInput, WorldSide};

/// Records the run into a file (`tacpalm run --record FILE`). Add it beside any world.
#[derive(Debug)]
pub struct RecorderPlugin {
    writer: std::sync::Mutex<Option<RecordingWriter>>,
    path: PathBuf,
}

impl RecorderPlugin {
    /// Creates `path` (replacing any file there) and writes `header` to it.
    pub fn create(path: PathBuf, header: &RecordingHeader) -> Result<Self, RecordingError> {
        let writer = RecordingWriter::create(&path, header)?;
        Ok(Self {
            writer: std::sync::Mutex::new(Some(writer)),
            path,
        })
    }
}

/// How the recording went: frames written, and the error that stopped it, if any.
#[derive(Resource, Debug, Clone, Default, PartialEq)]
pub struct RecordingStatus {
    /// The file.
    pub path: PathBuf,
    /// App frames written.
    pub frames: u64,
    /// Why recording stopped before the run ended (the frames before it are intact).
    pub error: Option<String>,
}

#[derive(Resource, Debug)]
struct Recorder {
    writer: Option<RecordingWriter>,
    input: WorldInput,
    decisions: Decisions,
    last_image: Option<u64>,
    faults: FaultIds,
}

impl Plugin for RecorderPlugin {
    fn build(&self, app: &mut App) {
        let writer = self.writer.lock().ok().and_then(|mut w| w.take());
        app.insert_resource(Recorder {
            writer,
            input: WorldInput::default(),
            decisions: Decisions::default(),
            last_image: None,
            faults: FaultIds::default(),
        })
        .insert_resource(RecordingStatus {
            path: self.path.clone(),
            ..RecordingStatus::default()
        })
        .add_systems(
            Update,
            (
                note_world_input.in_set(RecordSet::WorldInput),
                note_decisions.in_set(RecordSet::Decisions),
                write_frame_record.in_set(RecordSet::Write),
            ),
        );
        crate::sets::configure(app);
    }
}

/// Keeps what the world handed the pipeline this frame, for the frame's record.
fn note_world_input(mut recorder: ResMut<Recorder>, mut world: WorldSide) {
    let recorder = &mut *recorder;
    recorder.input = world.read(&mut recorder.faults);
}

/// Keeps what the pipeline decided this frame (what leaves for the arm and pump).
fn note_decisions(mut recorder: ResMut<Recorder>, mut decisions: DecisionSide) {
    let recorder = &mut *recorder;
    recorder.decisions = decisions.read(&mut recorder.faults);
}

/// Writes the frame's record (with the palm frame when a new one arrived); a write error
/// stops the recording, not the run, and is kept in [`RecordingStatus`].
fn write_frame_record(
    mut recorder: ResMut<Recorder>,
    mut status: ResMut<RecordingStatus>,
    palm: Query<&SensorFrame, With<Palm>>,
    clock: Res<Clock>,
) {
    let recorder = &mut *recorder;
    let decisions = std::mem::take(&mut recorder.decisions);
    let Some(writer) = recorder.writer.as_mut() else {
        return;
    };
    let input = std::mem::take(&mut recorder.input);
    let new_image = recorder.last_image != Some(input.frame_sequence);
    let image = if new_image {
        palm.single().ok().map(|f| &f.image)
    } else {
        None
    };
    let record = FrameRecord {
        frame: clock.frame,
        time_s: clock.now_s,
        input,
        decisions,
    };
    match writer.write_frame(&record, image) {
        Ok(()) => {
            if image.is_some() {
                recorder.last_image = Some(record.input.frame_sequence);
            }
            status.frames = writer.frames();
        }
        Err(e) => {
            tracing::error!("recording stopped: {e}; the run goes on unrecorded");
            status.error = Some(e.to_string());
            recorder.writer = None;
        }
    }
}
