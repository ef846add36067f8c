//! The command line on bad and good input: clear errors, non-zero exits, never a panic.

use std::path::Path;
use std::process::{Command, Output};

fn tacpalm(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_tacpalm"))
        .args(args)
        .output()
        .expect("the binary runs")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn assert_clean_failure(o: &Output, needles: &[&str]) {
    let err = stderr(o);
    assert!(!o.status.success(), "should fail: {err}");
    assert!(!err.contains("panicked"), "no panic: {err}");
    for n in needles {
        assert!(err.contains(n), "stderr lacks {n:?}: {err}");
    }
}

fn write(dir: &Path, name: &str, text: &str) -> String {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p.display().to_string()
}

#[test]
fn help_explains_the_commands() {
    let o = tacpalm(&["--help"]);
    assert!(o.status.success());
    let out = String::from_utf8_lossy(&o.stdout);
    for cmd in [
        "run",
        "calibrate",
        "experiment",
        "ssim",
        "render",
        "collect",
        "replay",
    ] {
        assert!(out.contains(cmd), "{out}");
    }
}

#[test]
fn missing_scene_is_named() {
    let o = tacpalm(&["run", "no/such/scene.ron"]);
    assert_clean_failure(&o, &["no/such/scene.ron", "cannot read scene file"]);
}

#[test]
fn malformed_scene_names_file_line_column_and_field() {
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string("scenes/default.ron")
        .unwrap()
        .replace("descent_speed_mm_s", "descent_sped_mm_s");
    let path = write(dir.path(), "typo.ron", &text);
    let o = tacpalm(&["run", &path]);
    let line = text
        .lines()
        .position(|l| l.contains("descent_sped_mm_s"))
        .unwrap()
        + 1;
    assert_clean_failure(&o, &[&format!("typo.ron:{line}:"), "descent_sped_mm_s"]);
}

#[test]
fn threshold_outside_zero_one_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string("scenes/paper_threshold.ron")
        .unwrap()
        .replace(
            r#"Calibrated("../assets/calibration/contact.ron")"#,
            "Value(1.5)",
        );
    let path = write(dir.path(), "bad_threshold.ron", &text);
    let o = tacpalm(&["run", &path]);
    assert_clean_failure(&o, &["1.5", "outside (0, 1)"]);
}

#[test]
fn unknown_object_lists_the_valid_ones() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("x.png").display().to_string();
    let o = tacpalm(&["render", "--object", "teapot", "--size", "40", "-o", &out]);
    assert_clean_failure(
        &o,
        &[
            "teapot",
            "hemisphere",
            "lateral-cylinder",
            "curved-edge",
            "cuboid",
        ],
    );
}

#[test]
fn render_then_ssim_round_trip() {
    let dir = tempfile::tempdir().unwrap();
    let a = dir.path().join("a.png").display().to_string();
    let b = dir.path().join("b.png").display().to_string();
    let small = dir.path().join("small.png").display().to_string();
    for (out, depth) in [(&a, "-2"), (&b, "3")] {
        let o = tacpalm(&[
            "render",
            "--object",
            "hemisphere",
            "--size",
            "45",
            "--x",
            "-3",
            "--depth",
            depth,
            "-o",
            out,
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
    }
    let same = tacpalm(&["ssim", &a, &a]);
    assert!(same.status.success(), "{}", stderr(&same));
    assert_eq!(String::from_utf8_lossy(&same.stdout).trim(), "1.000000");
    let pressed = tacpalm(&["ssim", &a, &b, "--scene", "scenes/default.ron"]);
    assert!(pressed.status.success(), "{}", stderr(&pressed));
    let v: f64 = String::from_utf8_lossy(&pressed.stdout)
        .trim()
        .parse()
        .unwrap();
    assert!(v > 0.0 && v < 0.95, "a 3 mm press is visible: {v}");

    image::GrayImage::new(64, 48).save(&small).unwrap();
    let o = tacpalm(&["ssim", &a, &small]);
    assert_clean_failure(&o, &["320x240", "64x48"]);
}

#[test]
fn malformed_objects_file_is_named_with_its_position() {
    let dir = tempfile::tempdir().unwrap();
    let path = write(
        dir.path(),
        "objects.ron",
        "(objects: [\n  (family: Banana, size_mm: 40.0, split: Train),\n])\n",
    );
    let o = tacpalm(&[
        "calibrate",
        "contact",
        "--objects",
        &path,
        "-o",
        &dir.path().join("c.ron").display().to_string(),
    ]);
    assert_clean_failure(&o, &["objects.ron:2:", "Banana", "Hemisphere"]);
}

#[test]
fn a_dry_run_of_the_robot_scene_prints_every_command_and_connects_to_nothing() {
    let o = tacpalm(&["run", "--dry-run", "scenes/robot_fake.ron"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = String::from_utf8_lossy(&o.stdout);
    let lines: Vec<&str> = out.lines().collect();
    assert_eq!(
        lines.first().map(|l| l.trim()),
        Some("29999  ClearError()"),
        "{out}"
    );
    assert!(lines.iter().any(|l| l.contains("30003  MovL(")), "{out}");
    assert!(lines.iter().any(|l| l.trim() == "29999  DO(1,1)"), "{out}");
    assert_eq!(
        lines.last().map(|l| l.trim()),
        Some("29999  DisableRobot()"),
        "{out}"
    );
}

#[test]
fn doctor_without_a_controller_says_what_is_wrong_and_fails() {
    // A free loopback port: nothing listens there.
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
        .to_string();
    let dir = tempfile::tempdir().unwrap();
    let scene = std::fs::read_to_string("scenes/robot_fake.ron")
        .unwrap()
        .replace("dashboard_port: 29999", &format!("dashboard_port: {port}"))
        .replace("motion_port: 30003", &format!("motion_port: {port}"))
        .replace("feedback_port: 30004", &format!("feedback_port: {port}"))
        .replace(
            "\"../assets",
            &format!("\"{}/assets", env!("CARGO_MANIFEST_DIR")),
        );
    let path = write(dir.path(), "robot.ron", &scene);
    let o = tacpalm(&["doctor", "--scene", &path]);
    assert!(!o.status.success());
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(out.contains("check the cable"), "{out}");
    assert!(out.contains("camera"), "{out}");
}

#[cfg(not(feature = "camera"))]
#[test]
fn the_camera_robot_scene_says_how_to_get_the_camera_in_a_build_without_it() {
    let o = tacpalm(&["run", "scenes/robot_mg400.ron"]);
    assert_clean_failure(&o, &["--features camera"]);
}

#[test]
fn a_recorded_run_replays_from_the_command_line_and_a_non_recording_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("default.tprec").display().to_string();
    let o = tacpalm(&["run", "scenes/default.ron", "--record", &file]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("recorded"), "{}", stderr(&o));
    let o = tacpalm(&["replay", &file]);
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(out.contains("every decision identical"), "{out}");

    let o = tacpalm(&["replay", "scenes/default.ron"]);
    assert_clean_failure(&o, &["scenes/default.ron is not a TacPalm recording"]);
    let o = tacpalm(&[
        "run",
        "scenes/default.ron",
        "--record",
        "/no/such/dir/x.tprec",
    ]);
    assert_clean_failure(&o, &["--record /no/such/dir/x.tprec", "No such file"]);
}

#[test]
fn logs_to_a_pipe_carry_no_colour_codes() {
    // stderr is a pipe here, as in `tacpalm run … 2>&1 | cat`: no ANSI escapes.
    let o = tacpalm(&["run", "scenes/default.ron"]);
    let err = stderr(&o);
    assert!(o.status.success(), "{err}");
    assert!(
        err.contains("INFO") && err.contains("contact declared"),
        "{err}"
    );
    assert!(!err.contains('\u{1b}'), "{err:?}");
}
