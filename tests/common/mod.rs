//! Set-up shared by the system tests.

pub mod training;

use std::path::{Path, PathBuf};

use tacpalm::commands::collect::{CollectArgs, collect};

/// Collects a small preprocessed dataset (the default scene's world, 3 ± 1 mm) into
/// `dir/data` and returns that folder. `objects` is an objects file's RON text (written to
/// `dir/objects.ron`); `None` uses the paper's set.
pub fn collect_dataset(
    dir: &Path,
    objects: Option<&str>,
    train_per_object: usize,
    test_per_object: usize,
    seed: u64,
) -> PathBuf {
    let objects = objects.map(|ron| {
        let path = dir.join("objects.ron");
        std::fs::write(&path, ron).unwrap();
        path
    });
    let data = dir.join("data");
    collect(
        &CollectArgs {
            sensor: Default::default(),
            sensors: Vec::new(),
            scene: "scenes/default.ron".into(),
            objects,
            train_per_object,
            test_per_object,
            scale: 1.0,
            depth: 3.0,
            depth_spread: 1.0,
            seed,
            raw: false,
            out: data.clone(),
            object: None,
        },
        "test".into(),
    )
    .unwrap();
    data
}
