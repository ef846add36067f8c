//! Reading one targets table with the `csv` crate: quoted cells, any column order, columns the
//! reader does not use ignored, and every refusal naming the file, the line and the column.

use std::path::{Path, PathBuf};

use csv::StringRecord;

use super::{DatasetError, PoseAxis, Sample, Table};

/// Names of the image column, in order of preference (case-insensitive).
pub const IMAGE_COLUMNS: [&str; 2] = ["sensor_image", "image_name"];
/// Names of the optional object (shape) column, in order of preference (case-insensitive).
pub const LABEL_COLUMNS: [&str; 2] = ["object", "label"];

/// Largest magnitude a pose cell may hold, mm or degrees: 10 m, or nearly 28 turns — far
/// beyond any pose of a palm's perceptual field, and small enough that no loss or plot built
/// from it overflows.
pub const MAX_POSE_ABS: f64 = 1e4;

/// Reads one targets table; image names resolve against `images` (or, when absolute or already
/// holding a folder, against the table's own folder).
pub fn read_table(path: &Path, images: &Path) -> Result<Table, DatasetError> {
    let file = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|e| DatasetError::Read {
        path: file.clone(),
        reason: e.to_string(),
    })?;
    let malformed = |line: usize, reason: String| DatasetError::Malformed {
        path: file.clone(),
        line,
        reason,
    };
    let text = text.strip_prefix('\u{feff}').unwrap_or(&text);
    let mut rows = records(text)
        .map_err(|(line, reason)| malformed(line, reason))?
        .into_iter();
    let Some((header_line, header)) = rows.next() else {
        return Err(malformed(
            1,
            "the file is empty; it needs a header row".into(),
        ));
    };
    let columns = Columns::find(&header).map_err(|reason| malformed(header_line, reason))?;
    let table_dir = path.parent().unwrap_or(Path::new("."));
    let unterminated = !text.trim_end_matches([' ', '\t', '\r']).ends_with('\n');
    let count = rows.len();
    let mut samples = Vec::with_capacity(count);
    for (i, (line, cells)) in rows.enumerate() {
        let cut_off = unterminated && i + 1 == count;
        if let Some(reason) = row_shape_error(cells.len(), header.len(), cut_off) {
            return Err(malformed(line, reason));
        }
        let sample = columns
            .sample(&cells, table_dir, images)
            .map_err(|reason| malformed(line, reason))?;
        if !sample.image.is_file() {
            return Err(DatasetError::MissingImage {
                path: sample.image.display().to_string(),
                table: file,
                line,
            });
        }
        samples.push(sample);
    }
    Ok(Table {
        source: path.to_path_buf(),
        axes: columns.pose.iter().map(|&(a, _)| a).collect(),
        samples,
    })
}

/// The non-blank records of `text`, each with the 1-based line it starts on; cells are
/// trimmed, and rows may have any number of cells (the caller checks them against the
/// header). On failure, the line and why.
fn records(text: &str) -> Result<Vec<(usize, StringRecord)>, (usize, String)> {
    let mut reader = csv::ReaderBuilder::new()
        .has_headers(false)
        .flexible(true)
        .trim(csv::Trim::All)
        .from_reader(text.as_bytes());
    let mut out = Vec::new();
    let mut record = StringRecord::new();
    loop {
        match reader.read_record(&mut record) {
            Ok(false) => return Ok(out),
            Ok(true) => {
                let line = record.position().map_or(0, |p| p.line() as usize);
                // A line of only spaces or tabs is blank, as an empty one is.
                if record.len() == 1 && record[0].is_empty() {
                    continue;
                }
                out.push((line, record.clone()));
            }
            Err(e) => {
                let line = e.position().map_or(0, |p| p.line() as usize);
                return Err((line, format!("not readable as CSV: {e}")));
            }
        }
    }
}

/// Where a table keeps the cells the reader uses.
struct Columns {
    /// The header's names.
    names: Vec<String>,
    /// The image column.
    image: usize,
    /// The object column, if any.
    label: Option<usize>,
    /// The pose columns, in [`PoseAxis::ALL`] order.
    pose: Vec<(PoseAxis, usize)>,
}

impl Columns {
    /// Finds the columns in `header`; else why not.
    fn find(header: &StringRecord) -> Result<Columns, String> {
        let names: Vec<String> = header.iter().map(str::to_string).collect();
        let find = |name: &str| names.iter().position(|n| n.eq_ignore_ascii_case(name));
        let first = |options: &[&str]| options.iter().find_map(|n| find(n));
        let image = first(&IMAGE_COLUMNS).ok_or_else(|| {
            format!(
                "no `sensor_image` or `image_name` column (the image file of each row); the \
                 header has {}",
                names.join(", ")
            )
        })?;
        let label = first(&LABEL_COLUMNS);
        let pose = PoseAxis::ALL
            .into_iter()
            .filter_map(|a| first(&[a.column(), a.numbered_column()]).map(|c| (a, c)))
            .collect();
        Ok(Columns {
            names,
            image,
            label,
            pose,
        })
    }

    /// The sample of one row (`cells`, as many as the header has); image names resolve as
    /// [`read_table`] says. Else why not.
    fn sample(
        &self,
        cells: &StringRecord,
        table_dir: &Path,
        images: &Path,
    ) -> Result<Sample, String> {
        let mut pose = [None; 6];
        for &(axis, col) in &self.pose {
            pose[axis as usize] = Some(parse_pose_cell(&self.names[col], &cells[col])?);
        }
        let name = &cells[self.image];
        if name.is_empty() {
            return Err(format!(
                "{} is empty; it must name the row's image file",
                self.names[self.image]
            ));
        }
        Ok(Sample {
            image: image_path(Path::new(name), table_dir, images),
            label: self
                .label
                .map_or_else(String::new, |c| cells[c].to_string()),
            pose,
        })
    }
}

/// The file an image cell `name` names: against the table's folder when it is absolute or
/// holds a folder, else in `images`.
fn image_path(name: &Path, table_dir: &Path, images: &Path) -> PathBuf {
    if name.is_absolute() || name.components().count() > 1 {
        table_dir.join(name)
    } else {
        images.join(name)
    }
}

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
            "{cells} cells where the header has {header}: a cell holds a comma without quotes \
             around the cell, or the row has cells the header does not name"
        ));
    }
    unterminated.then(|| {
        "the file's last row has no line end: it looks cut off mid-write (its last cell may \
         be incomplete); end the row with a line break, or remove it"
            .into()
    })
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

#[cfg(test)]
mod tests {
    use super::super::{Dataset, IMAGES_DIR, TARGETS_FILE};
    use super::*;
    use image::GrayImage;

    fn frame(v: u8) -> GrayImage {
        GrayImage::from_pixel(16, 16, image::Luma([v]))
    }

    /// A folder with `images/image_0.png`, `image_1.png` and a table whose text is `csv`.
    fn folder(csv: &str) -> tempfile::TempDir {
        let dir = tempfile::tempdir().unwrap();
        std::fs::create_dir_all(dir.path().join(IMAGES_DIR)).unwrap();
        for i in 0..2 {
            frame(0)
                .save(dir.path().join(IMAGES_DIR).join(format!("image_{i}.png")))
                .unwrap();
        }
        std::fs::write(dir.path().join(TARGETS_FILE), csv).unwrap();
        dir
    }

    /// The error reading a table whose text is `csv`.
    fn table_error(csv: &str) -> String {
        let dir = folder(csv);
        Dataset::open(dir.path()).unwrap_err().to_string()
    }

    /// The table read from `csv`.
    fn table(csv: &str) -> Table {
        let dir = folder(csv);
        let Dataset::Single(t) = Dataset::open(dir.path()).unwrap() else {
            panic!("single")
        };
        t
    }

    #[test]
    fn quoted_cells_any_order_and_extra_columns() {
        let t = table(
            "obj_pose,pose_6,move_1,sensor_image,pose_2,pose_id\n\
             \"[0, 0, 0, 0, 0, -48]\",-48.5,\"[1, 2]\",image_1.png,1.25,7\n",
        );
        assert_eq!(t.axes, [PoseAxis::Y, PoseAxis::Rz]);
        let s = &t.samples[0];
        assert!(s.image.ends_with("images/image_1.png"), "{:?}", s.image);
        assert_eq!(
            (s.get(PoseAxis::Y), s.get(PoseAxis::Rz)),
            (Some(1.25), Some(-48.5))
        );
        assert_eq!(s.label, "");
    }

    #[test]
    fn image_name_and_named_pose_columns_in_any_case() {
        let t = table(
            "IMAGE_NAME,pose_id,pose_x,pose_y,pose_z,pose_Rx,pose_Ry,pose_Rz,Label\n\
             image_0.png,3,1,2,3,4,5,6,flat\r\n",
        );
        assert_eq!(t.axes, PoseAxis::ALL);
        assert_eq!(
            t.samples[0].pose.map(Option::unwrap),
            [1., 2., 3., 4., 5., 6.]
        );
        assert_eq!(t.samples[0].label, "flat");
    }

    #[test]
    fn a_header_without_an_image_column_is_refused_by_name() {
        let e = table_error("file,pose_x\nimage_0.png,1\n");
        assert!(
            e.contains("targets.csv:1") && e.contains("image_name") && e.contains("file, pose_x"),
            "{e}"
        );
        let e = table_error("");
        assert!(e.contains("targets.csv:1") && e.contains("empty"), "{e}");
        let e = table_error("sensor_image,pose_x\n\"\",1\n");
        assert!(
            e.contains("targets.csv:2") && e.contains("sensor_image is empty"),
            "{e}"
        );
    }

    #[test]
    fn bad_rows_name_the_file_line_and_column() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(
            dir.path().join(TARGETS_FILE),
            "sensor_image,object,pose_x\nimage_0.png,a,1.0\n",
        )
        .unwrap();
        let e = Dataset::open(dir.path()).unwrap_err().to_string();
        assert!(
            e.contains("targets.csv:2") && e.contains("image_0.png") && e.contains("missing"),
            "{e}"
        );
        let e = table_error("sensor_image,object,pose_x\nimage_0.png,a,one\n");
        assert!(
            e.contains("targets.csv:2") && e.contains("pose_x") && e.contains("not a number"),
            "{e}"
        );
        let e = table_error("sensor_image,object,pose_x\nimage_0.png,a\n");
        assert!(e.contains("targets.csv:2") && e.contains("2 cells"), "{e}");
        // a quoted cell spanning lines: the next row's line is counted right
        let e = table_error("sensor_image,note,pose_x\nimage_0.png,\"a\nb\",1\nimage_1.png,c,x\n");
        assert!(e.contains("targets.csv:4") && e.contains("pose_x"), "{e}");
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
        // trailing blank lines, blank lines between rows, a byte-order mark and CRLF line
        // ends are fine
        for text in [
            format!("{header}image_0.png,a,1.0,2.0\n\n  "),
            format!("{header}\n \nimage_0.png,a,1.0,2.0\n"),
            "\u{feff}sensor_image,object,pose_x\r\nimage_0.png,a,1.0\r\n".to_string(),
        ] {
            assert_eq!(table(&text).samples.len(), 1, "{text:?}");
        }
    }
}
