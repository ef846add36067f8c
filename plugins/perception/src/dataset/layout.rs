//! The folder layouts of published Bristol datasets: which tables a dataset folder holds, and
//! where each table's images are.

use std::path::{Path, PathBuf};

use super::{Dataset, DatasetError, IMAGES_DIR, TARGETS_FILE, Table, read_table};

/// A split's description, beside its `targets.csv`; its `image_dir` names the image folder.
pub const META_FILE: &str = "meta.json";
/// The folder of preprocessed (binary) frames some published sets keep beside their splits.
pub const FRAMES_DIR: &str = "frames_bw";

/// The split folders [`Dataset::open`] knows: a training folder and, in order of preference,
/// its held-out folders.
const SPLITS: [(&str, &[&str]); 2] = [("train", &["val", "test"]), ("csv_train", &["csv_val"])];

impl Dataset {
    /// Opens the dataset in `dir`, whichever layout it has, checking every row and that every
    /// image exists: `dir/targets.csv` is one table; else `train/` with `val/` or `test/`, or
    /// `csv_train/` with `csv_val/`, are the training and held-out tables (a training folder
    /// alone is one table). Each table's images are found by [`image_folder`].
    pub fn open(dir: &Path) -> Result<Dataset, DatasetError> {
        if dir.join(TARGETS_FILE).is_file() {
            return Ok(Dataset::Single(read_split(dir, dir)?));
        }
        for (train, held_out) in SPLITS {
            let train = dir.join(train);
            if !train.join(TARGETS_FILE).is_file() {
                continue;
            }
            let train = read_split(dir, &train)?;
            for held in held_out {
                let held = dir.join(held);
                if held.join(TARGETS_FILE).is_file() {
                    let held_out = read_split(dir, &held)?;
                    return Ok(Dataset::Split { train, held_out });
                }
            }
            return Ok(Dataset::Single(train));
        }
        Err(DatasetError::NoTargets(dir.display().to_string()))
    }
}

/// The table of the split folder `split` of the dataset folder `dataset`.
fn read_split(dataset: &Path, split: &Path) -> Result<Table, DatasetError> {
    read_table(&split.join(TARGETS_FILE), &image_folder(dataset, split)?)
}

/// The folder the image names of the split folder `split` (the dataset folder `dataset`
/// itself for a one-table dataset) resolve against, the first of:
/// 1. the split's own `images/`;
/// 2. the folder its `meta.json` names as `image_dir` — the path as written (absolute, or
///    relative to the split, then to the dataset), else a folder of the same last name in the
///    dataset folder, then in the split folder: a path written on the recording machine
///    resolves in the copy here. When none exists this is an error naming the places tried;
/// 3. `frames_bw/`, then `images/`, beside the splits (in `dataset`);
/// 4. else the split's own `images/`, so that each row's missing image is named.
///
/// A `meta.json` that cannot be read, is not a JSON object, or whose `image_dir` is not a
/// string is an error naming it.
pub fn image_folder(dataset: &Path, split: &Path) -> Result<PathBuf, DatasetError> {
    let own = split.join(IMAGES_DIR);
    if own.is_dir() {
        return Ok(own);
    }
    let meta = split.join(META_FILE);
    if let Some(named) = meta_image_dir(&meta)? {
        let tried = candidates(dataset, split, Path::new(&named));
        return match tried.iter().find(|p| p.is_dir()) {
            Some(found) => Ok(found.clone()),
            None => Err(DatasetError::NoImages {
                meta: meta.display().to_string(),
                image_dir: named,
                tried: tried
                    .iter()
                    .map(|p| p.display().to_string())
                    .collect::<Vec<_>>()
                    .join(", "),
            }),
        };
    }
    for beside in [FRAMES_DIR, IMAGES_DIR] {
        let folder = dataset.join(beside);
        if folder.is_dir() {
            return Ok(folder);
        }
    }
    Ok(own)
}

/// Where an `image_dir` of `named` may be, in order, without repeats.
fn candidates(dataset: &Path, split: &Path, named: &Path) -> Vec<PathBuf> {
    let mut out = vec![split.join(named)];
    if named.is_relative() {
        out.push(dataset.join(named));
    }
    if let Some(last) = named.file_name() {
        out.push(dataset.join(last));
        out.push(split.join(last));
    }
    let mut unique = Vec::new();
    for p in out {
        if !unique.contains(&p) {
            unique.push(p);
        }
    }
    unique
}

/// The `image_dir` of the `meta.json` at `path`: `None` when there is no such file or it has
/// no `image_dir`.
fn meta_image_dir(path: &Path) -> Result<Option<String>, DatasetError> {
    if !path.is_file() {
        return Ok(None);
    }
    let bad = |reason: String| DatasetError::Read {
        path: path.display().to_string(),
        reason,
    };
    let text = std::fs::read_to_string(path).map_err(|e| bad(e.to_string()))?;
    let value: serde_json::Value =
        serde_json::from_str(&text).map_err(|e| bad(format!("not valid JSON: {e}")))?;
    let object = value
        .as_object()
        .ok_or_else(|| bad("expected a JSON object ({\"image_dir\": …, …})".into()))?;
    match object.get("image_dir") {
        None | Some(serde_json::Value::Null) => Ok(None),
        Some(serde_json::Value::String(s)) if !s.trim().is_empty() => Ok(Some(s.clone())),
        Some(other) => Err(bad(format!(
            "image_dir is {other}; expected the image folder's path as a string"
        ))),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dataset::PoseAxis;
    use image::GrayImage;

    /// Writes `n` frames `image_{i}.png` into `folder`.
    fn frames(folder: &Path, n: usize) {
        std::fs::create_dir_all(folder).unwrap();
        for i in 0..n {
            GrayImage::from_pixel(16, 16, image::Luma([255]))
                .save(folder.join(format!("image_{i}.png")))
                .unwrap();
        }
    }

    /// Writes a table of `n` rows, image column `image`, into `split/targets.csv`.
    fn table(split: &Path, image: &str, n: usize) {
        std::fs::create_dir_all(split).unwrap();
        let mut csv = format!("{image},pose_2,pose_6\n");
        for i in 0..n {
            csv.push_str(&format!("image_{i}.png,{i},-{i}\n"));
        }
        std::fs::write(split.join(TARGETS_FILE), csv).unwrap();
    }

    fn split(dir: &Path) -> (Table, Table) {
        match Dataset::open(dir).unwrap() {
            Dataset::Split { train, held_out } => (train, held_out),
            Dataset::Single(_) => panic!("a split dataset"),
        }
    }

    #[test]
    fn csv_splits_with_their_own_images_or_a_shared_folder() {
        let dir = tempfile::tempdir().unwrap();
        for (sub, n) in [("csv_train", 3), ("csv_val", 2)] {
            table(&dir.path().join(sub), "sensor_image", n);
            frames(&dir.path().join(sub).join(IMAGES_DIR), n);
        }
        let (train, held_out) = split(dir.path());
        assert_eq!((train.samples.len(), held_out.samples.len()), (3, 2));
        assert!(
            held_out.samples[1]
                .image
                .starts_with(dir.path().join("csv_val"))
        );
        assert_eq!(held_out.samples[1].get(PoseAxis::Rz), Some(-1.0));

        let shared = tempfile::tempdir().unwrap();
        for sub in ["csv_train", "csv_val"] {
            table(&shared.path().join(sub), "sensor_image", 2);
        }
        frames(&shared.path().join(IMAGES_DIR), 2);
        let (train, _) = split(shared.path());
        assert!(
            train.samples[0]
                .image
                .starts_with(shared.path().join(IMAGES_DIR))
        );
    }

    #[test]
    fn train_and_test_with_frames_beside_them() {
        let dir = tempfile::tempdir().unwrap();
        table(&dir.path().join("train"), "image_name", 3);
        table(&dir.path().join("test"), "image_name", 1);
        frames(&dir.path().join(FRAMES_DIR), 3);
        let (train, held_out) = split(dir.path());
        assert_eq!((train.samples.len(), held_out.samples.len()), (3, 1));
        assert!(
            train.samples[2]
                .image
                .starts_with(dir.path().join(FRAMES_DIR))
        );
        // val/ is preferred to test/ as the held-out split
        table(&dir.path().join("val"), "image_name", 2);
        assert_eq!(split(dir.path()).1.samples.len(), 2);
    }

    #[test]
    fn meta_json_names_the_image_folder_as_written_elsewhere() {
        let dir = tempfile::tempdir().unwrap();
        for sub in ["train", "test"] {
            table(&dir.path().join(sub), "image_name", 2);
            std::fs::write(
                dir.path().join(sub).join(META_FILE),
                r#"{"image_dir": "/home/lab/data/edge_2d/shots", "other": [1, 2]}"#,
            )
            .unwrap();
        }
        // frames_bw/ is there too, but meta.json names another folder
        frames(&dir.path().join(FRAMES_DIR), 1);
        let e = Dataset::open(dir.path()).unwrap_err().to_string();
        assert!(
            e.contains("meta.json")
                && e.contains("/home/lab/data/edge_2d/shots")
                && e.contains(&dir.path().join("shots").display().to_string()),
            "{e}"
        );
        frames(&dir.path().join("shots"), 2);
        let (train, _) = split(dir.path());
        assert!(train.samples[0].image.starts_with(dir.path().join("shots")));
        // the path as given wins where it exists; relative to the split folder
        std::fs::write(
            dir.path().join("train").join(META_FILE),
            r#"{"image_dir": "../frames_bw"}"#,
        )
        .unwrap();
        frames(&dir.path().join(FRAMES_DIR), 2);
        let (train, held_out) = split(dir.path());
        assert!(
            train.samples[0]
                .image
                .starts_with(dir.path().join("train/../frames_bw"))
        );
        assert!(
            held_out.samples[0]
                .image
                .starts_with(dir.path().join("shots"))
        );
    }

    #[test]
    fn an_unreadable_meta_json_is_named() {
        let dir = tempfile::tempdir().unwrap();
        table(&dir.path().join("train"), "image_name", 1);
        frames(&dir.path().join(FRAMES_DIR), 1);
        for (text, needle) in [
            ("{\"image_dir\": ", "not valid JSON"),
            ("[1]", "JSON object"),
            ("{\"image_dir\": 3}", "image_dir is 3"),
        ] {
            std::fs::write(dir.path().join("train").join(META_FILE), text).unwrap();
            let e = Dataset::open(dir.path()).unwrap_err().to_string();
            assert!(e.contains("train/meta.json") && e.contains(needle), "{e}");
        }
        // no image_dir: the folder beside the splits
        std::fs::write(dir.path().join("train").join(META_FILE), "{\"rate\": 1}").unwrap();
        let Dataset::Single(t) = Dataset::open(dir.path()).unwrap() else {
            panic!("a training folder alone is one table")
        };
        assert!(t.samples[0].image.starts_with(dir.path().join(FRAMES_DIR)));
    }
}
