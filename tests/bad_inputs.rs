//! Bad input to the data commands, end to end through the binary: datasets with non-finite or
//! shifted cells, model cards that overflow or name what is not there, images of two sizes,
//! an empty objects list and a resumed `collect` with other options. Each is a clear error
//! naming the file and what was expected, and a non-zero exit — never a panic, abort or hang.

use std::path::Path;
use std::process::{Command, Output};
use std::time::{Duration, Instant};

use image::GrayImage;

/// The longest any of these failures may take (a hang fails the test instead of the run).
const LIMIT: Duration = Duration::from_secs(120);

/// Runs the binary with `args`, killing it if it runs past [`LIMIT`].
fn tacpalm(args: &[&str]) -> Output {
    let mut child = Command::new(env!("CARGO_BIN_EXE_tacpalm"))
        .args(args)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("the binary runs");
    let start = Instant::now();
    while child.try_wait().expect("waitable").is_none() {
        if start.elapsed() > LIMIT {
            let _ = child.kill();
            panic!("tacpalm {args:?} ran past {LIMIT:?}");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    child.wait_with_output().expect("its output")
}

/// Asserts `o` failed cleanly (non-zero exit, no panic) with every one of `needles` in its
/// error output.
fn assert_clean_failure(o: &Output, needles: &[&str]) {
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "should fail: {err}");
    assert!(
        o.status.code().is_some(),
        "ended by a signal (an abort?): {err}"
    );
    assert!(!err.contains("panicked"), "no panic: {err}");
    for n in needles {
        assert!(err.contains(n), "stderr lacks {n:?}: {err}");
    }
}

/// A dataset folder of two frames in `train/` and in `test/`, both tables `csv`.
fn dataset(dir: &Path, csv: &str) -> String {
    for split in ["train", "test"] {
        let folder = dir.join(split);
        std::fs::create_dir_all(folder.join("images")).expect("created");
        for i in 0..2 {
            GrayImage::from_pixel(128, 128, image::Luma([255]))
                .save(folder.join("images").join(format!("image_{i}.png")))
                .expect("saved");
        }
        std::fs::write(folder.join("targets.csv"), csv).expect("written");
    }
    dir.display().to_string()
}

#[test]
fn eval_refuses_non_finite_and_shifted_targets_by_row_and_column() {
    let header = "sensor_image,object,pose_x,pose_y,pose_z,pose_Rz\n";
    let good = "image_0.png,ellipsoid-70,1.0,2.0,3.0,10.0\n";
    for (row, needles) in [
        (
            "image_1.png,ellipsoid-70,inf,2.0,3.0,10.0\n",
            vec!["targets.csv:3", "pose_x", "finite"],
        ),
        (
            "image_1.png,ellipsoid-70,1e400,2.0,3.0,10.0\n",
            vec!["targets.csv:3", "pose_x"],
        ),
        (
            "image_1.png,ellipsoid-70,1.0,NaN,3.0,10.0\n",
            vec!["targets.csv:3", "pose_y"],
        ),
        (
            "image_1.png,ellipsoid-70,1,5,2.0,3.0,10.0\n",
            vec!["targets.csv:3", "7 cells"],
        ),
        (
            "image_1.png,ellipsoid-70,1.0,2.0",
            vec!["targets.csv:3", "cut short"],
        ),
        (
            "image_1.png,ellipsoid-70,1.0,2.0,3.0,1",
            vec!["targets.csv:3", "no line end"],
        ),
    ] {
        let dir = tempfile::tempdir().expect("a temporary folder");
        let data = dataset(dir.path(), &format!("{header}{good}{row}"));
        let out = dir.path().join("eval").display().to_string();
        let o = tacpalm(&[
            "eval",
            "--models",
            "assets/models/m2",
            "--data",
            &data,
            "--out",
            &out,
        ]);
        assert_clean_failure(&o, &needles);
    }
}

#[test]
fn a_card_with_a_huge_head_offset_or_a_typo_is_refused() {
    let dir = tempfile::tempdir().expect("a temporary folder");
    let set = dir.path().join("m3");
    std::fs::create_dir_all(&set).expect("created");
    for entry in std::fs::read_dir("assets/models/m3").expect("the shipped M3 set") {
        let entry = entry.expect("a file");
        std::fs::copy(entry.path(), set.join(entry.file_name())).expect("copied");
    }
    let card = std::fs::read_to_string(set.join("model_card.ron")).expect("read");
    let data = dataset(
        dir.path(),
        "sensor_image,object,pose_x,pose_y,pose_z,pose_Rz\nimage_0.png,ellipsoid-70,1,2,3,10\n",
    );
    let models = set.display().to_string();
    for (from, to, needles) in [
        (
            "head_offset: Some(0)",
            "head_offset: Some(18446744073709551615)",
            vec!["model_card.ron", "sphere", "beyond"],
        ),
        (
            "    dataset:",
            "    datset: \"x\",\n    dataset:",
            vec!["model_card.ron", "datset"],
        ),
        // a mirror name and a target name that no training writes
        ("\"X\",", "\"Xx\",", vec!["model_card.ron", "\"Xx\""]),
        (
            "\"YawMagnitudeSinCos { period_deg: 180.0 }\"",
            "\"YawMagnitudeSinCos { period_deg: 18.0 }\"",
            vec!["model_card.ron", "period_deg: 18.0"],
        ),
    ] {
        std::fs::write(set.join("model_card.ron"), card.replacen(from, to, 1)).expect("written");
        let out = dir.path().join("eval").display().to_string();
        let o = tacpalm(&["eval", "--models", &models, "--data", &data, "--out", &out]);
        assert_clean_failure(&o, &needles);
    }
}

#[test]
fn ssim_of_images_of_two_sizes_is_an_error() {
    let dir = tempfile::tempdir().expect("a temporary folder");
    let (a, b) = (dir.path().join("a.png"), dir.path().join("b.png"));
    GrayImage::new(320, 240).save(&a).expect("saved");
    GrayImage::new(160, 120).save(&b).expect("saved");
    let (a, b) = (a.display().to_string(), b.display().to_string());
    let o = tacpalm(&["ssim", &a, &b, "--scene", "scenes/default.ron"]);
    assert_clean_failure(&o, &["320x240", "160x120", "same size"]);
}

#[test]
fn collect_refuses_no_objects_and_a_resume_with_other_options() {
    let dir = tempfile::tempdir().expect("a temporary folder");
    let empty = dir.path().join("none.ron");
    std::fs::write(&empty, "(objects: [])").expect("written");
    let out = dir.path().join("data").display().to_string();
    let empty = empty.display().to_string();
    let o = tacpalm(&["collect", "--objects", &empty, "--out", &out]);
    assert_clean_failure(&o, &["none.ron", "no objects"]);

    let one = dir.path().join("one.ron");
    std::fs::write(
        &one,
        "(objects: [(family: Ellipsoid, size_mm: 80.0, split: Train)])",
    )
    .expect("written");
    let one = one.display().to_string();
    let small = ["--train-per-object", "3", "--test-per-object", "1"];
    let collect = |extra: &[&str]| {
        let mut args = vec!["collect", "--objects", &one, "--out", &out];
        args.extend_from_slice(&small);
        args.extend_from_slice(extra);
        tacpalm(&args)
    };
    let o = collect(&["--seed", "4"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let o = collect(&["--seed", "5"]);
    assert_clean_failure(&o, &["--seed 4, not 5", "start afresh"]);
    let o = collect(&["--seed", "4", "--raw"]);
    assert_clean_failure(&o, &["--raw", "start afresh"]);
    let o = collect(&["--seed", "4", "--depth", "2.5"]);
    assert_clean_failure(&o, &["--depth", "start afresh"]);
    let o = collect(&["--seed", "4"]);
    assert!(o.status.success(), "the same options resume");
}
