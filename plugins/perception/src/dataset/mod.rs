//! Tactile datasets in the Bristol layout, read as they are published: a `targets.csv` table
//! whose columns name the image (`sensor_image` or `image_name`), optionally the object
//! (`object` or `label`) and the pose (`pose_x`, `pose_y`, `pose_z` in mm, `pose_Rx`,
//! `pose_Ry`, `pose_Rz` in degrees; the older numbered names `pose_1` … `pose_6` are accepted
//! too), in any order, with any other columns (`obj_pose`, `move_*`, `pose_id`, …) ignored and
//! quoted cells read as CSV quotes them.
//!
//! The layouts [`Dataset::open`] accepts:
//! - one folder with `targets.csv` and `images/`;
//! - `train/` + `val/` or `test/` split folders, or `csv_train/` + `csv_val/`, each with its own
//!   `targets.csv`; a split's images are in its own `images/` folder, else in the folder its
//!   `meta.json` names (`image_dir`, found by its last component when the recording machine's
//!   path does not exist here), else in a `frames_bw/` or `images/` folder beside the splits
//!   (see [`image_folder`]).
//!
//! [`DatasetWriter`] writes such a folder so that killing it at any moment loses nothing: each
//! image is written to a temporary file and renamed into place before its row is appended, and a
//! rerun resumes after the last complete row.

use std::path::PathBuf;

use image::GrayImage;

mod error;
mod layout;
mod table;
mod writer;

pub use error::DatasetError;
pub use layout::{FRAMES_DIR, META_FILE, image_folder};
pub use table::{IMAGE_COLUMNS, LABEL_COLUMNS, MAX_POSE_ABS, read_table};
pub use writer::DatasetWriter;

/// File name of the targets table.
pub const TARGETS_FILE: &str = "targets.csv";
/// Folder of the images, beside the targets table.
pub const IMAGES_DIR: &str = "images";

/// A pose coordinate of the Bristol layout.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
pub enum PoseAxis {
    /// Position x, mm.
    X,
    /// Position y, mm.
    Y,
    /// Position z (depth), mm.
    Z,
    /// Rotation about x, degrees.
    Rx,
    /// Rotation about y, degrees.
    Ry,
    /// Rotation about z (yaw), degrees.
    Rz,
}

impl PoseAxis {
    /// All six, in column order.
    pub const ALL: [PoseAxis; 6] = [
        PoseAxis::X,
        PoseAxis::Y,
        PoseAxis::Z,
        PoseAxis::Rx,
        PoseAxis::Ry,
        PoseAxis::Rz,
    ];

    /// The current column name (`pose_x` … `pose_Rz`).
    pub fn column(self) -> &'static str {
        match self {
            PoseAxis::X => "pose_x",
            PoseAxis::Y => "pose_y",
            PoseAxis::Z => "pose_z",
            PoseAxis::Rx => "pose_Rx",
            PoseAxis::Ry => "pose_Ry",
            PoseAxis::Rz => "pose_Rz",
        }
    }

    /// The older numbered column name (`pose_1` … `pose_6`).
    pub fn numbered_column(self) -> &'static str {
        match self {
            PoseAxis::X => "pose_1",
            PoseAxis::Y => "pose_2",
            PoseAxis::Z => "pose_3",
            PoseAxis::Rx => "pose_4",
            PoseAxis::Ry => "pose_5",
            PoseAxis::Rz => "pose_6",
        }
    }

    /// Whether it is a rotation (degrees), not a position (mm).
    pub fn is_rotation(self) -> bool {
        matches!(self, PoseAxis::Rx | PoseAxis::Ry | PoseAxis::Rz)
    }

    /// Parses a target name as given on the command line: `x`, `pose_x`, `Rz`, `pose_6`, …
    pub fn parse(name: &str) -> Result<PoseAxis, DatasetError> {
        let bare = name.strip_prefix("pose_").unwrap_or(name);
        PoseAxis::ALL
            .into_iter()
            .find(|a| {
                a.column()[5..].eq_ignore_ascii_case(bare) || a.numbered_column()[5..] == *bare
            })
            .ok_or_else(|| DatasetError::UnknownTarget(name.to_string()))
    }
}

/// One labelled frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Sample {
    /// The image file.
    pub image: PathBuf,
    /// The object label (empty when the table has none).
    pub label: String,
    /// Pose coordinates present in the table, in [`PoseAxis::ALL`] order (mm, degrees).
    pub pose: [Option<f64>; 6],
}

impl Sample {
    /// The value of one pose coordinate, if the table has it.
    pub fn get(&self, axis: PoseAxis) -> Option<f64> {
        self.pose[axis as usize]
    }

    /// Reads the image as gray.
    pub fn load_image(&self) -> Result<GrayImage, DatasetError> {
        Ok(image::open(&self.image)
            .map_err(|e| DatasetError::BadImage {
                path: self.image.display().to_string(),
                reason: e.to_string(),
            })?
            .to_luma8())
    }
}

/// One table of samples.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Table {
    /// The targets file it was read from.
    pub source: PathBuf,
    /// The pose coordinates the table has.
    pub axes: Vec<PoseAxis>,
    /// Its samples, in file order.
    pub samples: Vec<Sample>,
}

/// A dataset: one table, or predefined splits.
#[derive(Debug, Clone, PartialEq)]
pub enum Dataset {
    /// A single table; the trainer splits it.
    Single(Table),
    /// Predefined training and validation (or test) tables.
    Split {
        /// Training samples.
        train: Table,
        /// Validation or test samples.
        held_out: Table,
    },
}

/// Whether a frame still needs the scene's preprocessing: a raw camera frame (any grey level
/// but 0 and 255) does; a frame already thresholded to 0/255, at any size, does not — it is
/// only resized to each network's input (area filter), and the scene's crop never applies to
/// it.
pub fn needs_preprocessing(frame: &GrayImage) -> bool {
    frame.pixels().any(|p| p[0] != 0 && p[0] != 255)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame(v: u8) -> GrayImage {
        GrayImage::from_pixel(128, 128, image::Luma([v]))
    }

    #[test]
    fn target_names_parse_in_every_spelling() {
        assert_eq!(PoseAxis::parse("x").unwrap(), PoseAxis::X);
        assert_eq!(PoseAxis::parse("pose_Rz").unwrap(), PoseAxis::Rz);
        assert_eq!(PoseAxis::parse("rz").unwrap(), PoseAxis::Rz);
        assert_eq!(PoseAxis::parse("pose_6").unwrap(), PoseAxis::Rz);
        assert!(PoseAxis::parse("yaw").is_err());
    }

    #[test]
    fn binary_frames_of_any_size_skip_preprocessing() {
        assert!(!needs_preprocessing(&frame(255)));
        assert!(needs_preprocessing(&frame(7)));
        assert!(!needs_preprocessing(&GrayImage::new(64, 64)));
        let mut published = GrayImage::new(256, 256);
        published.put_pixel(10, 10, image::Luma([255]));
        assert!(!needs_preprocessing(&published));
        published.put_pixel(11, 10, image::Luma([128]));
        assert!(needs_preprocessing(&published));
    }
}
