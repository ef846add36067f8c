//! The grasp experiments end to end at reduced scale: one trial per object and group, their
//! files written, their rows and summaries consistent.

use tacpalm::experiments::grasp_stability::{GraspRow, GraspStabilityArgs, Group, grasp_stability};
use tacpalm::experiments::placement::{PlacementArgs, placement};
use tacpalm::experiments::trial_args::TrialArgs;

/// One grasp per object and group of the grasp-stability scene, seed 3, into `out`.
fn one_run_each(out: &std::path::Path, objects: &[&str], groups: &[&str]) -> GraspStabilityArgs {
    let names = |v: &[&str]| v.iter().map(|s| s.to_string()).collect();
    GraspStabilityArgs {
        trial: TrialArgs {
            sensor: Default::default(),
            mirror: None,
            scene: "scenes/grasp_stability.ron".into(),
            runs: 1,
            seed: 3,
            out: out.to_path_buf(),
        },
        objects: names(objects),
        groups: names(groups),
        gap: 4.0,
    }
}

#[test]
fn grasp_stability_writes_one_row_per_grasp_and_a_summary_per_group() {
    let dir = tempfile::tempdir().unwrap();
    let args = one_run_each(dir.path(), &["egg", "hemisphere-55"], &["random", "full"]);
    let (rows, summaries) = grasp_stability(&args).unwrap();
    assert_eq!(rows.len(), 4);
    assert!(
        rows.iter()
            .any(|r| r.group == Group::Random && r.blind_depth_mm.is_some())
    );
    let all_full = summaries
        .groups
        .iter()
        .find(|s| s.group == Group::Full && s.object == "all")
        .unwrap();
    assert_eq!(all_full.runs, 2);
    assert_eq!(
        all_full.successes,
        rows.iter()
            .filter(|r| r.group == Group::Full && r.success)
            .count()
    );
    for file in ["runs.csv", "summary.json", "grasp-stability.png"] {
        assert!(dir.path().join(file).is_file(), "{file}");
    }
    let csv = std::fs::read_to_string(dir.path().join("runs.csv")).unwrap();
    assert_eq!(csv.lines().count(), 5, "{csv}");
}

/// `scenes/grasp_stability.ron` with the palm's stiffness set to `n_per_mm`, written into
/// `dir` (its asset paths made absolute).
fn grasp_scene_with_palm(dir: &std::path::Path, n_per_mm: f64) -> std::path::PathBuf {
    let root = env!("CARGO_MANIFEST_DIR");
    let scene = std::fs::read_to_string(format!("{root}/scenes/grasp_stability.ron")).unwrap();
    let start = "arm_start: (x: 300.0, y: 0.0, z: -41.5, yaw: 0.0),";
    assert!(scene.contains(start), "the scene's arm start moved");
    let support = format!("{start} hand: (support: (palm_stiffness_n_per_mm: {n_per_mm})),");
    let scene = scene
        .replace("\"../assets/", &format!("\"{root}/assets/"))
        .replace(start, &support);
    let path = dir.join("grasp_stability.ron");
    std::fs::write(&path, scene).unwrap();
    path
}

#[test]
fn the_loop_stops_below_the_cap_only_where_the_squeeze_presses_the_object_back() {
    // A glass jar held by its vertical rim: friction alone carries it. On a palm as soft as
    // 0.5 N/mm each tightening pulls it back into the palm until the loss-of-contact signal
    // clears. On the default palm (1.1 N/mm, from the paper's palm material) the fingers
    // cannot press it deep enough, and the loop runs to the cap. The control closes at the cap and never tightens.
    let dir = tempfile::tempdir().unwrap();
    let run = |scene: Option<std::path::PathBuf>| {
        let mut args = one_run_each(dir.path(), &["glass-jar"], &["full", "max-pressure"]);
        if let Some(scene) = scene {
            args.trial.scene = scene;
        }
        grasp_stability(&args).unwrap().0
    };
    let row = |rows: &[GraspRow], g: Group| rows.iter().find(|r| r.group == g).unwrap().clone();
    let soft = run(Some(grasp_scene_with_palm(dir.path(), 0.5)));
    let (full, control) = (row(&soft, Group::Full), row(&soft, Group::MaxPressure));
    assert!(full.success && control.success, "{soft:?}");
    assert_eq!(control.tightens, 0);
    assert!(control.pressure_kpa > 55.0, "{control:?}");
    assert!(
        full.tightens > 0 && full.pressure_kpa < control.pressure_kpa - 5.0,
        "the loop ran to the cap: {full:?}"
    );
    let force = |r: &GraspRow| r.peak_force_n.unwrap();
    assert!(
        force(&full) > 0.0 && force(&full) < force(&control),
        "{soft:?}"
    );
    let paper = run(None);
    let full = row(&paper, Group::Full);
    assert!(full.success, "{paper:?}");
    assert!(full.pressure_kpa > 55.0, "the loop stopped early: {full:?}");
    let csv = std::fs::read_to_string(dir.path().join("runs.csv")).unwrap();
    assert!(csv.lines().any(|l| l.starts_with("max-pressure,")), "{csv}");
}

#[test]
fn placement_judges_the_set_down_pose_and_writes_its_files() {
    let dir = tempfile::tempdir().unwrap();
    let args = PlacementArgs {
        trial: TrialArgs {
            sensor: Default::default(),
            mirror: None,
            scene: "scenes/placement.ron".into(),
            runs: 1,
            seed: 3,
            out: dir.path().to_path_buf(),
        },
        objects: vec!["egg".into()],
        gap: 4.0,
    };
    let (rows, summaries) = placement(&args).unwrap();
    assert_eq!(rows.len(), 2);
    for r in &rows {
        // A placed object was held and set down within the slot's play.
        if r.placed {
            let (along, across) = r.error_mm.unwrap();
            assert!(
                r.grasped && along.abs() <= 0.5 && across.abs() <= 0.5,
                "{r:?}"
            );
        }
    }
    assert!(summaries.groups.iter().any(|s| s.object == "all"));
    for file in ["runs.csv", "summary.json", "placement.png"] {
        assert!(dir.path().join(file).is_file(), "{file}");
    }
}

#[test]
fn a_scene_that_does_not_grasp_is_refused_with_what_to_use() {
    let args = GraspStabilityArgs {
        trial: TrialArgs {
            sensor: Default::default(),
            mirror: None,
            scene: "scenes/adjust_egg.ron".into(),
            runs: 1,
            seed: 1,
            out: std::env::temp_dir(),
        },
        objects: vec![],
        groups: vec![],
        gap: 4.0,
    };
    let err = grasp_stability(&args).unwrap_err().to_string();
    assert!(err.contains("scenes/grasp_stability.ron"), "{err}");
}
