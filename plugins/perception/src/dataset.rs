//! Tactile datasets in the Bristol layout: a folder with `images/image_{n}.png` and a
//! `targets.csv` whose columns name the image (`sensor_image`), the object (`object` or
//! `label`) and the pose (`pose_x`, `pose_y`, `pose_z` in mm, `pose_Rx`, `pose_Ry`, `pose_Rz` in
//! degrees; the older numbered names `pose_1` … `pose_6` are accepted too). A dataset may be split
//! into `train/` + `val/` or `test/` folders, or `csv_train/` + `csv_val/` folders beside a shared
//! `images/` folder.
//!
//! [`DatasetWriter`] writes such a folder so that killing it at any moment loses nothing: each
//! image is written to a temporary file and renamed into place before its row is appended, and a
//! rerun resumes after the last complete row.

use std::fs::{File, OpenOptions};
use std::io::{Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

use image::GrayImage;

/// File name of the targets table.
pub const TARGETS_FILE: &str = "targets.csv";
/// Folder of the images, beside the targets table.
pub const IMAGES_DIR: &str = "images";

/// A pose coordinate of the Bristol layout.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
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

impl Dataset {
    /// Opens the dataset in `dir`, whichever layout it has, checking every row and that every
    /// image exists.
    pub fn open(dir: &Path) -> Result<Dataset, DatasetError> {
        let table_in =
            |sub: &str, images: &Path| read_table(&dir.join(sub).join(TARGETS_FILE), images);
        if dir.join(TARGETS_FILE).is_file() {
            return Ok(Dataset::Single(read_table(
                &dir.join(TARGETS_FILE),
                &dir.join(IMAGES_DIR),
            )?));
        }
        if dir.join("train").join(TARGETS_FILE).is_file() {
            let train = table_in("train", &dir.join("train").join(IMAGES_DIR))?;
            for held in ["val", "test"] {
                if dir.join(held).join(TARGETS_FILE).is_file() {
                    let held_out = table_in(held, &dir.join(held).join(IMAGES_DIR))?;
                    return Ok(Dataset::Split { train, held_out });
                }
            }
            return Ok(Dataset::Single(train));
        }
        if dir.join("csv_train").join(TARGETS_FILE).is_file() {
            let images = dir.join(IMAGES_DIR);
            let train = table_in("csv_train", &images)?;
            if dir.join("csv_val").join(TARGETS_FILE).is_file() {
                let held_out = table_in("csv_val", &images)?;
                return Ok(Dataset::Split { train, held_out });
            }
            return Ok(Dataset::Single(train));
        }
        Err(DatasetError::NoTargets(dir.display().to_string()))
    }
}

/// Whether a frame still needs preprocessing: everything but a 128×128 binary (0/255) frame.
pub fn needs_preprocessing(frame: &GrayImage) -> bool {
    frame.dimensions() != (128, 128) || frame.pixels().any(|p| p[0] != 0 && p[0] != 255)
}

/// Reads one targets table; image names resolve against `images` (or, when absolute or already
/// holding a folder, against the table's own folder).
pub fn read_table(path: &Path, images: &Path) -> Result<Table, DatasetError> {
    let text = std::fs::read_to_string(path).map_err(|e| DatasetError::Read {
        path: path.display().to_string(),
        reason: e.to_string(),
    })?;
    let file = path.display().to_string();
    let mut lines = text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty());
    let Some((_, header)) = lines.next() else {
        return Err(DatasetError::Malformed {
            path: file,
            line: 1,
            reason: "the file is empty; it needs a header row".into(),
        });
    };
    let names: Vec<&str> = header.split(',').map(str::trim).collect();
    let find = |name: &str| names.iter().position(|n| n.eq_ignore_ascii_case(name));
    let image_col = find("sensor_image").ok_or_else(|| DatasetError::Malformed {
        path: file.clone(),
        line: 1,
        reason: "no `sensor_image` column".into(),
    })?;
    let label_col = find("object").or_else(|| find("label"));
    let pose_cols: Vec<(PoseAxis, usize)> = PoseAxis::ALL
        .into_iter()
        .filter_map(|a| {
            find(a.column())
                .or_else(|| find(a.numbered_column()))
                .map(|c| (a, c))
        })
        .collect();
    let table_dir = path.parent().unwrap_or(Path::new("."));
    let unterminated = unterminated_last_line(&text);
    let mut samples = Vec::new();
    for (index, line) in lines {
        let row = index + 1;
        let cells: Vec<&str> = line.split(',').map(str::trim).collect();
        let unterminated = unterminated == Some(index);
        if let Some(reason) = row_shape_error(cells.len(), names.len(), unterminated) {
            return Err(DatasetError::Malformed {
                path: file,
                line: row,
                reason,
            });
        }
        let mut pose = [None; 6];
        for &(axis, col) in &pose_cols {
            let v = parse_pose_cell(names[col], cells[col]).map_err(|reason| {
                DatasetError::Malformed {
                    path: file.clone(),
                    line: row,
                    reason,
                }
            })?;
            pose[axis as usize] = Some(v);
        }
        let name = Path::new(cells[image_col]);
        let image = if name.is_absolute() || name.components().count() > 1 {
            table_dir.join(name)
        } else {
            images.join(name)
        };
        if !image.is_file() {
            return Err(DatasetError::MissingImage {
                path: image.display().to_string(),
                table: file,
                line: row,
            });
        }
        samples.push(Sample {
            image,
            label: label_col.map_or_else(String::new, |c| cells[c].to_string()),
            pose,
        });
    }
    Ok(Table {
        source: path.to_path_buf(),
        axes: pose_cols.iter().map(|&(a, _)| a).collect(),
        samples,
    })
}

/// Largest magnitude a pose cell may hold, mm or degrees: 10 m, or nearly 28 turns — far
/// beyond any pose of a palm's perceptual field, and small enough that no loss or plot built
/// from it overflows.
pub const MAX_POSE_ABS: f64 = 1e4;

/// Why a row of `cells` cells cannot be read against a header of `header` cells: too few
/// (a cut-off row), too many (an unquoted comma in a cell shifts every later column), or, for
/// the file's last row, no line end after it (`unterminated`: a write cut off mid-row, which
/// may have lost the end of its last cell).
fn row_shape_error(cells: usize, header: usize, unterminated: bool) -> Option<String> {
    if cells < header {
        return Some(format!(
            "{cells} cells where the header has {header}: the row is cut short"
        ));
    }
    if cells > header {
        return Some(format!(
            "{cells} cells where the header has {header}: a cell holds a comma (this reader \
             takes no quoting), or the row has cells the header does not name"
        ));
    }
    unterminated.then(|| {
        "the file's last row has no line end: it looks cut off mid-write (its last cell may \
         be incomplete); end the row with a line break, or remove it"
            .into()
    })
}

/// Index (0-based line) of the file's last row if no line end follows it.
fn unterminated_last_line(text: &str) -> Option<usize> {
    if text.trim_end_matches([' ', '\t', '\r']).ends_with('\n') {
        return None;
    }
    text.lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty())
        .last()
        .map(|(i, _)| i)
}

/// The value of the pose cell `cell` of column `column`: a finite number within
/// ±[`MAX_POSE_ABS`]; else why not.
fn parse_pose_cell(column: &str, cell: &str) -> Result<f64, String> {
    let v: f64 = cell
        .parse()
        .map_err(|_| format!("{column} = {cell:?} is not a number"))?;
    if !v.is_finite() || v.abs() > MAX_POSE_ABS {
        return Err(format!(
            "{column} = {cell:?} must be a finite number within ±{MAX_POSE_ABS} (mm or degrees)"
        ));
    }
    Ok(v)
}

/// Writes a Bristol-layout dataset folder atomically and resumably.
#[derive(Debug)]
pub struct DatasetWriter {
    dir: PathBuf,
    targets: File,
    next: usize,
    axes: Vec<PoseAxis>,
}

impl DatasetWriter {
    /// Opens `dir` for writing rows with the pose columns `axes`, creating it if needed. If
    /// the folder already holds rows, writing resumes after the last complete one (a partial
    /// last line from an interrupted run is cut off); the header must match.
    pub fn create_or_resume(dir: &Path, axes: &[PoseAxis]) -> Result<Self, DatasetError> {
        let io = |e: std::io::Error| DatasetError::Write {
            path: dir.display().to_string(),
            reason: e.to_string(),
        };
        std::fs::create_dir_all(dir.join(IMAGES_DIR)).map_err(io)?;
        let header = std::iter::once("sensor_image")
            .chain(std::iter::once("object"))
            .chain(axes.iter().map(|a| a.column()))
            .collect::<Vec<_>>()
            .join(",");
        let path = dir.join(TARGETS_FILE);
        let mut targets = OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .open(&path)
            .map_err(io)?;
        let mut text = String::new();
        targets.read_to_string(&mut text).map_err(io)?;
        // Keep only complete lines.
        let complete = text.rfind('\n').map_or(0, |i| i + 1);
        let kept = &text[..complete];
        let mut lines = kept.lines();
        let next = match lines.next() {
            None => {
                targets.set_len(0).map_err(io)?;
                targets.seek(SeekFrom::Start(0)).map_err(io)?;
                targets
                    .write_all(format!("{header}\n").as_bytes())
                    .map_err(io)?;
                0
            }
            Some(existing) if existing.trim() == header => {
                targets.set_len(complete as u64).map_err(io)?;
                lines.filter(|l| !l.trim().is_empty()).count()
            }
            Some(existing) => {
                return Err(DatasetError::HeaderMismatch {
                    path: path.display().to_string(),
                    found: existing.to_string(),
                    expected: header,
                });
            }
        };
        targets.seek(SeekFrom::End(0)).map_err(io)?;
        Ok(Self {
            dir: dir.to_path_buf(),
            targets,
            next,
            axes: axes.to_vec(),
        })
    }

    /// Index of the next sample to be written (the number of complete rows so far).
    pub fn next_index(&self) -> usize {
        self.next
    }

    /// Writes `image` as `images/image_{n}.png` and appends its row. `pose` holds one value per
    /// axis given at creation (mm, degrees).
    pub fn append(
        &mut self,
        image: &GrayImage,
        label: &str,
        pose: &[f64],
    ) -> Result<(), DatasetError> {
        if pose.len() != self.axes.len() || label.contains(',') {
            return Err(DatasetError::Write {
                path: self.dir.display().to_string(),
                reason: format!(
                    "a row needs {} pose values and a label without commas",
                    self.axes.len()
                ),
            });
        }
        let name = format!("image_{}.png", self.next);
        let final_path = self.dir.join(IMAGES_DIR).join(&name);
        let tmp = self.dir.join(IMAGES_DIR).join(format!(".{name}.tmp"));
        let io = |e: String| DatasetError::Write {
            path: final_path.display().to_string(),
            reason: e,
        };
        image
            .save_with_format(&tmp, image::ImageFormat::Png)
            .map_err(|e| io(e.to_string()))?;
        std::fs::rename(&tmp, &final_path).map_err(|e| io(e.to_string()))?;
        let mut row = format!("{name},{label}");
        for v in pose {
            row.push_str(&format!(",{v:.6}"));
        }
        row.push('\n');
        // One write per row: an interrupted run leaves at most one partial line, which the
        // next run cuts off.
        self.targets
            .write_all(row.as_bytes())
            .map_err(|e| io(e.to_string()))?;
        self.next += 1;
        Ok(())
    }
}

/// What can go wrong reading or writing datasets. Every message names the file.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DatasetError {
    /// No targets table in any known layout.
    #[error("no targets.csv in {0} (nor in train/, csv_train/); is this a Bristol-layout dataset?")]
    NoTargets(String),
    /// A file could not be read.
    #[error("cannot read {path}: {reason}")]
    Read {
        /// The file.
        path: String,
        /// Why.
        reason: String,
    },
    /// A row or header is malformed.
    #[error("{path}:{line}: {reason}")]
    Malformed {
        /// The targets file.
        path: String,
        /// 1-based line.
        line: usize,
        /// What is wrong.
        reason: String,
    },
    /// A row names an image that is not there.
    #[error("{table}:{line}: image {path} is missing")]
    MissingImage {
        /// The image file.
        path: String,
        /// The targets file.
        table: String,
        /// 1-based line.
        line: usize,
    },
    /// An image could not be decoded.
    #[error("cannot decode image {path}: {reason}")]
    BadImage {
        /// The image file.
        path: String,
        /// Why.
        reason: String,
    },
    /// A target name that is not a pose coordinate.
    #[error("unknown target '{0}'; use x, y, z, Rx, Ry, Rz (or pose_x …, pose_1 …)")]
    UnknownTarget(String),
    /// Resuming into a folder whose table has other columns.
    #[error("{path} has header '{found}', expected '{expected}'; write to another folder")]
    HeaderMismatch {
        /// The targets file.
        path: String,
        /// Its header.
        found: String,
        /// The header this writer needs.
        expected: String,
    },
    /// Writing failed.
    #[error("cannot write {path}: {reason}")]
    Write {
        /// The file or folder.
        path: String,
        /// Why.
        reason: String,
    },
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame(v: u8) -> GrayImage {
        GrayImage::from_pixel(128, 128, image::Luma([v]))
    }

    #[test]
    fn written_rows_read_back() {
        let dir = tempfile::tempdir().unwrap();
        let axes = [PoseAxis::X, PoseAxis::Y, PoseAxis::Z, PoseAxis::Rz];
        let mut w = DatasetWriter::create_or_resume(dir.path(), &axes).unwrap();
        w.append(&frame(0), "hemisphere-40", &[1.0, -2.0, 3.0, 45.0])
            .unwrap();
        w.append(&frame(255), "cuboid-60", &[0.5, 0.0, 2.5, -170.0])
            .unwrap();
        let Dataset::Single(t) = Dataset::open(dir.path()).unwrap() else {
            panic!("single")
        };
        assert_eq!(t.axes, axes);
        assert_eq!(t.samples.len(), 2);
        assert_eq!(t.samples[1].label, "cuboid-60");
        assert_eq!(t.samples[1].get(PoseAxis::Rz), Some(-170.0));
        assert_eq!(t.samples[0].get(PoseAxis::Rx), None);
        assert_eq!(t.samples[1].load_image().unwrap(), frame(255));
    }

    #[test]
    fn resume_cuts_a_partial_row_and_goes_on() {
        let dir = tempfile::tempdir().unwrap();
        let axes = [PoseAxis::X];
        let mut w = DatasetWriter::create_or_resume(dir.path(), &axes).unwrap();
        w.append(&frame(0), "a", &[1.0]).unwrap();
        w.append(&frame(0), "a", &[2.0]).unwrap();
        drop(w);
        // An interrupted run: half a row, and an image without a row.
        let mut f = OpenOptions::new()
            .append(true)
            .open(dir.path().join(TARGETS_FILE))
            .unwrap();
        f.write_all(b"image_2.png,a,3.0").unwrap();
        frame(9)
            .save(dir.path().join(IMAGES_DIR).join("image_2.png"))
            .unwrap();
        let mut w = DatasetWriter::create_or_resume(dir.path(), &axes).unwrap();
        assert_eq!(w.next_index(), 2);
        w.append(&frame(255), "a", &[3.5]).unwrap();
        let Dataset::Single(t) = Dataset::open(dir.path()).unwrap() else {
            panic!("single")
        };
        assert_eq!(t.samples.len(), 3);
        assert_eq!(t.samples[2].get(PoseAxis::X), Some(3.5));
        assert_eq!(t.samples[2].load_image().unwrap(), frame(255));
        assert!(DatasetWriter::create_or_resume(dir.path(), &[PoseAxis::Y]).is_err());
    }

    #[test]
    fn older_numbered_columns_and_csv_split_folders() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::create_dir_all(dir.path().join(IMAGES_DIR)).unwrap();
        for sub in ["csv_train", "csv_val"] {
            std::fs::create_dir_all(dir.path().join(sub)).unwrap();
            std::fs::write(
                dir.path().join(sub).join(TARGETS_FILE),
                "sensor_image,pose_1,pose_2,pose_6\nimage_0.png,1,2,30\n",
            )
            .unwrap();
        }
        frame(0)
            .save(dir.path().join(IMAGES_DIR).join("image_0.png"))
            .unwrap();
        let Dataset::Split { train, held_out } = Dataset::open(dir.path()).unwrap() else {
            panic!("split")
        };
        assert_eq!(train.axes, [PoseAxis::X, PoseAxis::Y, PoseAxis::Rz]);
        assert_eq!(held_out.samples[0].get(PoseAxis::Rz), Some(30.0));
        assert_eq!(held_out.samples[0].label, "");
    }

    #[test]
    fn bad_tables_name_the_file_and_line() {
        let dir = tempfile::tempdir().unwrap();
        let t = dir.path().join(TARGETS_FILE);
        std::fs::create_dir_all(dir.path().join(IMAGES_DIR)).unwrap();
        std::fs::write(&t, "sensor_image,object,pose_x\nimage_0.png,a,1.0\n").unwrap();
        let e = Dataset::open(dir.path()).unwrap_err().to_string();
        assert!(
            e.contains("targets.csv:2") && e.contains("image_0.png") && e.contains("missing"),
            "{e}"
        );
        frame(0)
            .save(dir.path().join(IMAGES_DIR).join("image_0.png"))
            .unwrap();
        std::fs::write(&t, "sensor_image,object,pose_x\nimage_0.png,a,one\n").unwrap();
        let e = Dataset::open(dir.path()).unwrap_err().to_string();
        assert!(e.contains("targets.csv:2") && e.contains("pose_x"), "{e}");
        std::fs::write(&t, "sensor_image,object,pose_x\nimage_0.png,a\n").unwrap();
        assert!(
            Dataset::open(dir.path())
                .unwrap_err()
                .to_string()
                .contains("2 cells")
        );
        let e = Dataset::open(&dir.path().join("nothing"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("no targets.csv"), "{e}");
    }

    /// The error reading a one-image table whose text is `csv`.
    fn table_error(csv: &str) -> String {
        let dir = tempfile::tempdir().unwrap();
        std::fs::create_dir_all(dir.path().join(IMAGES_DIR)).unwrap();
        for i in 0..2 {
            frame(0)
                .save(dir.path().join(IMAGES_DIR).join(format!("image_{i}.png")))
                .unwrap();
        }
        std::fs::write(dir.path().join(TARGETS_FILE), csv).unwrap();
        Dataset::open(dir.path()).unwrap_err().to_string()
    }

    #[test]
    fn non_finite_and_absurd_targets_name_the_row_and_column() {
        for bad in ["NaN", "inf", "-inf", "1e400", "1e308", "-20000"] {
            let e = table_error(&format!(
                "sensor_image,object,pose_x,pose_Rz\nimage_0.png,a,1.0,2.0\nimage_1.png,a,0.5,{bad}\n"
            ));
            assert!(
                e.contains("targets.csv:3") && e.contains("pose_Rz") && e.contains("finite"),
                "{bad}: {e}"
            );
        }
    }

    #[test]
    fn extra_cells_and_a_cut_off_last_row_are_refused_with_the_row() {
        let header = "sensor_image,object,pose_x,pose_y\n";
        let e = table_error(&format!("{header}image_0.png,a,1,5,2.0\n"));
        assert!(
            e.contains("targets.csv:2") && e.contains("5 cells") && e.contains("comma"),
            "{e}"
        );
        let e = table_error(&format!("{header}image_0.png,a,1.0,2.0\nimage_1.png,a,1.0"));
        assert!(
            e.contains("targets.csv:3") && e.contains("cut short"),
            "{e}"
        );
        let e = table_error(&format!(
            "{header}image_0.png,a,1.0,2.0\nimage_1.png,a,1.0,2.12"
        ));
        assert!(
            e.contains("targets.csv:3") && e.contains("no line end"),
            "{e}"
        );
        // trailing blank lines and CRLF line ends are fine
        let dir = tempfile::tempdir().unwrap();
        std::fs::create_dir_all(dir.path().join(IMAGES_DIR)).unwrap();
        frame(0)
            .save(dir.path().join(IMAGES_DIR).join("image_0.png"))
            .unwrap();
        for text in [
            format!("{header}image_0.png,a,1.0,2.0\n\n  "),
            "sensor_image,object,pose_x\r\nimage_0.png,a,1.0\r\n".to_string(),
        ] {
            std::fs::write(dir.path().join(TARGETS_FILE), text).unwrap();
            Dataset::open(dir.path()).expect("read");
        }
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
    fn only_128_binary_frames_skip_preprocessing() {
        assert!(!needs_preprocessing(&frame(255)));
        assert!(needs_preprocessing(&frame(7)));
        assert!(needs_preprocessing(&GrayImage::new(64, 64)));
    }
}
