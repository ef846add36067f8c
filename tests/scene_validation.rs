//! Bad scene settings fail at load with an error naming the file, the field and its range —
//! never a panic, an abort or a run of minutes (issue 34, "Bad input": the scene side). Each
//! bad scene is `scenes/default.ron` with one setting changed.

use std::path::{Path, PathBuf};
use std::process::Command;

use tacpalm::scene::Scene;

/// `scenes/default.ron`, its calibration paths made absolute so that a copy loads anywhere.
fn default_text() -> String {
    let root = env!("CARGO_MANIFEST_DIR");
    std::fs::read_to_string(Path::new(root).join("scenes/default.ron"))
        .expect("the default scene")
        .replace("\"../assets/", &format!("\"{root}/assets/"))
}

/// The default scene with `from` replaced by `to` (which must occur in it).
fn changed(from: &str, to: &str) -> String {
    let text = default_text();
    assert!(text.contains(from), "the default scene has no `{from}`");
    text.replacen(from, to, 1)
}

/// Writes `text` as a scene file in `dir`.
fn write_scene(dir: &Path, text: &str) -> PathBuf {
    let path = dir.join("bad.ron");
    std::fs::write(&path, text).expect("write the scene");
    path
}

/// Each bad setting: the scene text and what the error must name.
fn bad_scenes() -> Vec<(String, &'static str)> {
    let in_sim = |setting: &str| changed("seed: 1,", &format!("seed: 1,\n        {setting},"));
    vec![
        // panics before
        (
            in_sim("camera: (focal_px_per_rad: inf)"),
            "world.Sim.camera.focal_px_per_rad",
        ),
        (
            in_sim("arm_limits: (max_speed_mm_s: -10.0)"),
            "world.Sim.arm_limits.max_speed_mm_s",
        ),
        (
            in_sim("arm_limits: (max_speed_mm_s: NaN)"),
            "world.Sim.arm_limits.max_speed_mm_s",
        ),
        // aborts and hangs before
        (
            changed(
                "resize: (width: 128, height: 128)",
                "resize: (width: 4294967295, height: 128)",
            ),
            "sensor.preprocessing: resize.width",
        ),
        (
            changed(
                "resize: (width: 128, height: 128)",
                "resize: (width: 65535, height: 65535)",
            ),
            "sensor.preprocessing: resize.width",
        ),
        (
            in_sim("skin: (pin_rings: 100000)"),
            "world.Sim.skin.pin_rings",
        ),
        (in_sim("skin: (grid_mm: 1e-9)"), "world.Sim.skin.grid_mm"),
        // accepted silently before
        (
            in_sim("skin: (diameter_mm: NaN)"),
            "world.Sim.skin.diameter_mm",
        ),
        (
            in_sim("skin: (thickness_mm: -1.0)"),
            "world.Sim.skin.thickness_mm",
        ),
        (
            in_sim("camera: (noise_sigma: NaN)"),
            "world.Sim.camera.noise_sigma",
        ),
        (in_sim("camera: (width: 65535)"), "world.Sim.camera.width"),
        (
            in_sim("camera: (camera_height_mm: -28.0)"),
            "world.Sim.camera.camera_height_mm",
        ),
        (
            in_sim("hand: (flow_spread: NaN)"),
            "world.Sim.hand.flow_spread",
        ),
        (
            in_sim("hand: (fingers: (friction: -1.0))"),
            "world.Sim.hand.fingers.friction",
        ),
        (
            in_sim("hand: (pneumatics: (stall_kpa: inf))"),
            "world.Sim.hand.pneumatics.stall_kpa",
        ),
        (
            changed("table_z_mm: -100.0", "table_z_mm: NaN"),
            "world.Sim.table_z_mm",
        ),
        (
            changed("size_mm: 70.0", "size_mm: 1e308"),
            "world.Sim.object.size_mm",
        ),
        (
            changed("yaw_deg: 25.0)", "yaw_deg: 25.0, mass_g: NaN)"),
            "world.Sim.object.mass_g",
        ),
        (changed("z: -41.5", "z: inf"), "world.Sim.arm_start.z"),
        (
            changed(
                "preprocessing: (",
                "health: (stall_ms: NaN),\n        preprocessing: (",
            ),
            "sensor.health.stall_ms",
        ),
        (
            changed("offset: 5.0", "offset: NaN"),
            "sensor.preprocessing: adaptive threshold offset",
        ),
        // unknown fields are parse errors naming them
        (changed("threshold: (block", "treshold: (block"), "treshold"),
        (changed("height: 222)", "height: 222, z: 1)"), "`z`"),
        (changed("height: 128)", "height: 128, depth: 1)"), "depth"),
        (changed("offset: 5.0)", "offset: 5.0, ofset: 1.0)"), "ofset"),
        (changed("yaw: 0.0)", "yaw: 0.0, yaww: 5.0)"), "yaww"),
        (
            changed(
                "preprocessing: (",
                "health: (stall_ms: 500.0, stal_ms: 1.0),\n        preprocessing: (",
            ),
            "stal_ms",
        ),
    ]
}

#[test]
fn every_bad_setting_fails_at_load_naming_the_file_and_the_field() {
    let dir = tempfile::tempdir().expect("a temporary folder");
    for (text, field) in bad_scenes() {
        let path = write_scene(dir.path(), &text);
        let e = match Scene::load(&path) {
            Ok(_) => panic!("a scene with a bad `{field}` loaded"),
            Err(e) => e.to_string(),
        };
        assert!(e.contains(field), "{field}: {e}");
        assert!(
            e.contains(&path.display().to_string()),
            "names the file: {e}"
        );
    }
}

#[test]
fn range_errors_say_the_allowed_range() {
    let dir = tempfile::tempdir().expect("a temporary folder");
    let text = changed("seed: 1,", "seed: 1,\n        skin: (pin_rings: 100000),");
    let e = Scene::load(&write_scene(dir.path(), &text))
        .unwrap_err()
        .to_string();
    assert!(e.contains("[0, 30]") && e.contains("100000"), "{e}");
    let text = changed(
        "resize: (width: 128, height: 128)",
        "resize: (width: 4294967295, height: 128)",
    );
    let e = Scene::load(&write_scene(dir.path(), &text))
        .unwrap_err()
        .to_string();
    assert!(e.contains("1024") && e.contains("4294967295"), "{e}");
}

#[test]
fn every_shipped_scene_still_loads() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut scenes = 0;
    for entry in std::fs::read_dir(root.join("scenes")).expect("the scenes folder") {
        let path = entry.expect("an entry").path();
        if path.extension().is_some_and(|x| x == "ron") {
            Scene::load(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            scenes += 1;
        }
    }
    assert!(scenes >= 9, "{scenes} scenes");
}

/// `tacpalm run` on a bad scene: a non-zero exit and the field on stderr, no panic.
fn run_refuses(text: &str, field: &str) {
    let dir = tempfile::tempdir().expect("a temporary folder");
    let path = write_scene(dir.path(), text);
    let out = Command::new(env!("CARGO_BIN_EXE_tacpalm"))
        .arg("run")
        .arg(&path)
        .output()
        .expect("run tacpalm");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{field}: exit 0\n{stderr}");
    assert!(stderr.contains(field), "{field}: {stderr}");
    assert!(!stderr.contains("panicked"), "{field}: {stderr}");
}

#[test]
fn run_exits_non_zero_on_an_infinite_focal_length() {
    run_refuses(
        &changed(
            "seed: 1,",
            "seed: 1,\n        camera: (focal_px_per_rad: inf),",
        ),
        "world.Sim.camera.focal_px_per_rad",
    );
}

#[test]
fn run_exits_non_zero_on_a_resize_too_large_for_memory() {
    run_refuses(
        &changed(
            "resize: (width: 128, height: 128)",
            "resize: (width: 4294967295, height: 128)",
        ),
        "resize.width",
    );
}

#[test]
fn run_exits_non_zero_on_a_threshold_typo() {
    run_refuses(
        &changed("threshold: (block", "treshold: (block"),
        "treshold",
    );
}

#[test]
fn the_objects_file_refuses_unknown_fields_and_absurd_sizes() {
    use tacpalm_sim::objects::ObjectSet;
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/objects/paper.ron");
    let text = std::fs::read_to_string(&path).expect("the paper's objects");
    let set: ObjectSet = tacpalm::scene::parse_ron(&text, &path).expect("it parses");
    set.validate().expect("its sizes are valid");
    let typo = text.replacen("size_mm: 40.0", "sise_mm: 40.0", 1);
    let e = tacpalm::scene::parse_ron::<ObjectSet>(&typo, &path).unwrap_err();
    assert!(e.to_string().contains("sise_mm"), "{e}");
    let huge = text.replacen("size_mm: 40.0", "size_mm: 1e308", 1);
    let set: ObjectSet = tacpalm::scene::parse_ron(&huge, &path).expect("it parses");
    let e = set.validate().unwrap_err().to_string();
    assert!(e.contains("at most 500 mm"), "{e}");
}
