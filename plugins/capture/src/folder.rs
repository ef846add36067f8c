//! A folder of frames, played in name order as the palm camera's.

use std::path::{Path, PathBuf};

use bevy_app::{App, Plugin, Startup, Update};
use bevy_ecs::prelude::*;
use serde::{Deserialize, Serialize};
use tacpalm_core::{Arm, ArmPose, Fault, FrameCaptured, Palm, Pose, SensorFrame, TacPalmSet};

/// A folder of frames, as written in a scene file (`world: Folder((folder: "…"))`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FolderConfig {
    /// The folder of frames (relative paths: relative to the scene file).
    pub folder: PathBuf,
    /// The pose the arm is reported at throughout (robot base frame): x, y, z finite and
    /// within ±2000 mm, yaw within ±3600 degrees.
    #[serde(default)]
    pub arm_pose: Pose,
}

impl FolderConfig {
    /// Checks the arm pose; the error names the coordinate and its range.
    pub fn validate(&self) -> Result<(), String> {
        let p = &self.arm_pose;
        for (field, value, limit, unit) in [
            ("x", p.x, 2000.0, "mm"),
            ("y", p.y, 2000.0, "mm"),
            ("z", p.z, 2000.0, "mm"),
            ("yaw", p.yaw, 3600.0, "degrees"),
        ] {
            if !(value.is_finite() && value.abs() <= limit) {
                return Err(format!(
                    "arm_pose.{field} must be finite and in [-{limit}, {limit}] {unit} (got {value:?})"
                ));
            }
        }
        Ok(())
    }
}

/// Why a folder of frames cannot start or go on.
#[derive(Debug, thiserror::Error)]
pub enum FolderError {
    /// The folder cannot be listed.
    #[error("cannot read the frames folder {path}: {source}")]
    Folder {
        /// The folder.
        path: String,
        /// Why.
        source: std::io::Error,
    },
    /// No PNG in it.
    #[error("the frames folder {0} holds no .png frames")]
    Empty(String),
    /// A frame cannot be read.
    #[error("frame {path}: {source}")]
    Frame {
        /// The file.
        path: String,
        /// Why.
        source: image::ImageError,
    },
}

/// The PNG frames of `folder` in playing order: by the number in `image_{n}.png` where every
/// file has one, else by name.
pub fn frame_paths(folder: &Path) -> Result<Vec<PathBuf>, FolderError> {
    let entries = std::fs::read_dir(folder).map_err(|source| FolderError::Folder {
        path: folder.display().to_string(),
        source,
    })?;
    let mut paths: Vec<PathBuf> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x.eq_ignore_ascii_case("png")))
        .collect();
    if paths.is_empty() {
        return Err(FolderError::Empty(folder.display().to_string()));
    }
    let number = |p: &PathBuf| -> Option<u64> {
        p.file_stem()?
            .to_str()?
            .strip_prefix("image_")?
            .parse()
            .ok()
    };
    if paths.iter().all(|p| number(p).is_some()) {
        paths.sort_by_key(|p| number(p));
    } else {
        paths.sort();
    }
    Ok(paths)
}

/// Plays recorded frames into the palm, one per app frame; the last stays on once played.
#[derive(Debug, Clone)]
pub struct FolderPlugin {
    frames: Vec<PathBuf>,
    arm_pose: Pose,
}

impl FolderPlugin {
    /// Plays `config`'s folder; fails if it holds no frames.
    pub fn new(config: &FolderConfig) -> Result<Self, FolderError> {
        Ok(Self {
            frames: frame_paths(&config.folder)?,
            arm_pose: config.arm_pose,
        })
    }
}

#[derive(Resource, Debug)]
struct Folder {
    frames: Vec<PathBuf>,
    next: usize,
    arm_pose: Pose,
}

impl Plugin for FolderPlugin {
    fn build(&self, app: &mut App) {
        app.insert_resource(Folder {
            frames: self.frames.clone(),
            next: 0,
            arm_pose: self.arm_pose,
        })
        .add_systems(Startup, spawn_palm_and_arm)
        .add_systems(Update, play_next_frame.in_set(TacPalmSet::Capture));
    }
}

fn spawn_palm_and_arm(mut commands: Commands, folder: Res<Folder>) {
    commands.spawn(Palm);
    commands.spawn((Arm, ArmPose(folder.arm_pose)));
}

/// Loads the next recorded frame into the palm's sensor frame.
fn play_next_frame(
    mut folder: ResMut<Folder>,
    clock: Res<tacpalm_core::Clock>,
    mut frame: Single<&mut SensorFrame, With<Palm>>,
    mut captured: MessageWriter<FrameCaptured>,
    mut faults: MessageWriter<Fault>,
) {
    let Some(path) = folder.frames.get(folder.next).cloned() else {
        return;
    };
    match image::open(&path) {
        Ok(img) => frame.image = img.into_luma8(),
        Err(source) => {
            faults.write(Fault {
                source: "folder",
                reason: FolderError::Frame {
                    path: path.display().to_string(),
                    source,
                }
                .to_string(),
            });
            folder.next = folder.frames.len();
            return;
        }
    }
    folder.next += 1;
    let sequence = folder.next as u64;
    frame.sequence = sequence;
    frame.timestamp_s = clock.now_s;
    captured.write(FrameCaptured { sequence });
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frames_play_in_number_order_and_an_empty_folder_is_refused() {
        let dir = std::env::temp_dir().join(format!("tacpalm-folder-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        for n in [10, 2, 1] {
            image::GrayImage::new(2, 2)
                .save(dir.join(format!("image_{n}.png")))
                .unwrap();
        }
        let names: Vec<String> = frame_paths(&dir)
            .unwrap()
            .iter()
            .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
            .collect();
        assert_eq!(names, ["image_1.png", "image_2.png", "image_10.png"]);
        let empty = dir.join("empty");
        std::fs::create_dir_all(&empty).unwrap();
        assert!(matches!(frame_paths(&empty), Err(FolderError::Empty(_))));
        assert!(frame_paths(&dir.join("missing")).is_err());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
