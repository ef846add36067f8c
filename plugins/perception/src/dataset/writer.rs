//! Writing a Bristol-layout dataset folder atomically and resumably, its rows through the
//! `csv` crate (quoted where a cell needs it).

use std::fs::{File, OpenOptions};
use std::io::{Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

use image::GrayImage;

use super::{DatasetError, IMAGES_DIR, PoseAxis, TARGETS_FILE};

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
        let header = csv_row(
            ["sensor_image", "object"]
                .into_iter()
                .chain(axes.iter().map(|a| a.column())),
        )
        .map_err(|reason| DatasetError::Write {
            path: dir.display().to_string(),
            reason,
        })?;
        let header = header.trim_end().to_string();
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
        if pose.len() != self.axes.len() || label.contains(['\n', '\r']) {
            return Err(DatasetError::Write {
                path: self.dir.display().to_string(),
                reason: format!(
                    "a row needs {} pose values and a label without line breaks",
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
        let row = csv_row(
            [name, label.to_string()]
                .into_iter()
                .chain(pose.iter().map(|v| format!("{v:.6}"))),
        )
        .map_err(io)?;
        // One write per row: an interrupted run leaves at most one partial line, which the
        // next run cuts off.
        self.targets
            .write_all(row.as_bytes())
            .map_err(|e| io(e.to_string()))?;
        self.next += 1;
        Ok(())
    }
}

/// One CSV row of `cells`, quoted where a cell needs it, ending in `\n`.
fn csv_row<I>(cells: I) -> Result<String, String>
where
    I: IntoIterator,
    I::Item: AsRef<[u8]>,
{
    let mut writer = csv::WriterBuilder::new()
        .terminator(csv::Terminator::Any(b'\n'))
        .from_writer(Vec::new());
    writer.write_record(cells).map_err(|e| e.to_string())?;
    let bytes = writer.into_inner().map_err(|e| e.to_string())?;
    String::from_utf8(bytes).map_err(|e| e.to_string())
}

#[cfg(test)]
mod tests {
    use super::super::Dataset;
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
    fn rows_are_written_as_before_and_labels_with_commas_quoted() {
        let dir = tempfile::tempdir().unwrap();
        let axes = [PoseAxis::X, PoseAxis::Rz];
        let mut w = DatasetWriter::create_or_resume(dir.path(), &axes).unwrap();
        w.append(&frame(0), "cuboid-60", &[1.0, -2.5]).unwrap();
        w.append(&frame(0), "odd, \"one\"", &[0.1234567, 3.0])
            .unwrap();
        assert!(w.append(&frame(0), "two\nlines", &[0.0, 0.0]).is_err());
        assert!(w.append(&frame(0), "a", &[0.0]).is_err());
        let text = std::fs::read_to_string(dir.path().join(TARGETS_FILE)).unwrap();
        assert_eq!(
            text,
            "sensor_image,object,pose_x,pose_Rz\n\
             image_0.png,cuboid-60,1.000000,-2.500000\n\
             image_1.png,\"odd, \"\"one\"\"\",0.123457,3.000000\n"
        );
        drop(w);
        let w = DatasetWriter::create_or_resume(dir.path(), &axes).unwrap();
        assert_eq!(w.next_index(), 2);
        let Dataset::Single(t) = Dataset::open(dir.path()).unwrap() else {
            panic!("single")
        };
        assert_eq!(t.samples[1].label, "odd, \"one\"");
    }
}
