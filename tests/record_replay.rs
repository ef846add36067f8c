//! Recording and deterministic replay: a recorded run fed back through its scene's pipeline
//! decides exactly as it did; a changed pipeline is caught at the first frame it decides
//! differently; a recording cut off mid-write replays up to the cut and says so.

use std::path::{Path, PathBuf};

use tacpalm::commands::replay::{ReplayArgs, replay_recording};
use tacpalm::commands::run::{RunArgs, run_scene};
use tacpalm::runner::Outcome;
use tacpalm::scene::Scene;
use tacpalm_record::RecordingReader;

fn record(scene: &str, dir: &Path) -> (PathBuf, tacpalm::runner::RunReport) {
    let file = dir.join("run.tprec");
    let report = run_scene(&RunArgs {
        scene: scene.into(),
        seed: None,
        dry_run: false,
        record: Some(file.clone()),
    })
    .expect("the recorded run succeeds");
    (file, report)
}

fn frames_in(file: &Path) -> u64 {
    let (mut reader, _) = RecordingReader::open(file).expect("the recording opens");
    while reader.next_frame().expect("intact").is_some() {}
    reader.frames()
}

#[test]
fn a_recorded_grasp_replays_with_identical_decisions() {
    let dir = tempfile::tempdir().unwrap();
    let (file, recorded) = record("scenes/grasp_egg.ron", dir.path());
    assert_eq!(recorded.outcome, Outcome::Grasped, "{recorded:?}");
    let frames = frames_in(&file);
    assert_eq!(frames, recorded.frames, "one record per app frame");

    let (replayed, check) = replay_recording(&ReplayArgs {
        file: file.clone(),
        scene: None,
    })
    .expect("the replay runs");
    assert!(check.identical(), "{check:?}");
    assert_eq!(check.frames_compared, frames);
    assert_eq!(replayed.outcome, recorded.outcome);
    assert_eq!(replayed.frames, recorded.frames);
    assert_eq!(replayed.touches.len(), recorded.touches.len());
    let tightens = |r: &tacpalm::runner::RunReport| r.hold.as_ref().map(|h| h.tightens);
    assert_eq!(tightens(&replayed), tightens(&recorded));
}

#[test]
fn a_changed_pipeline_is_caught_where_it_first_decides_differently() {
    let dir = tempfile::tempdir().unwrap();
    let (file, _) = record("scenes/grasp_egg.ron", dir.path());
    // The same scene with a slower descent: the first arm command already differs.
    let mut scene = Scene::load(&std::path::absolute("scenes/grasp_egg.ron").unwrap()).unwrap();
    let text = std::fs::read_to_string("scenes/grasp_egg.ron").unwrap();
    assert!(
        text.contains("descent_speed_mm_s: 5.0"),
        "the scene's descent speed"
    );
    scene.contact.descent_speed_mm_s = 4.0;
    let changed = dir.path().join("changed.ron");
    std::fs::write(&changed, ron::to_string(&scene).unwrap()).unwrap();

    let (_, check) = replay_recording(&ReplayArgs {
        file,
        scene: Some(changed),
    })
    .expect("the replay runs");
    let d = check.divergence.clone().expect("a divergence");
    assert_eq!(d.field, "arm", "{d}");
    assert!(d.recorded.contains("speed_mm_s:5.0"), "{d}");
    assert!(d.replayed.contains("speed_mm_s:4.0"), "{d}");
    assert!(!check.identical());
}

#[test]
fn a_cut_off_recording_replays_to_the_cut_and_says_so() {
    let dir = tempfile::tempdir().unwrap();
    let (file, _) = record("scenes/default.ron", dir.path());
    let frames = frames_in(&file);
    let bytes = std::fs::read(&file).unwrap();
    std::fs::write(&file, &bytes[..bytes.len() - 10]).unwrap();
    let (_, check) = replay_recording(&ReplayArgs { file, scene: None }).expect("it runs");
    assert_eq!(check.divergence, None);
    let error = check.error.as_deref().expect("the cut is reported");
    assert!(error.contains("stopped mid-write"), "{error}");
    assert_eq!(
        check.frames_compared,
        frames - 1,
        "every intact frame compared"
    );
}

#[test]
fn a_run_with_injected_faults_replays_identically() {
    let dir = tempfile::tempdir().unwrap();
    let mut scene = Scene::load(&std::path::absolute("scenes/grasp_egg.ron").unwrap()).unwrap();
    scene.world.sim_mut().unwrap().faults = vec![
        tacpalm_sim::faults::InjectedFault::FrameDrops {
            from_s: 0.0,
            until_s: 30.0,
            rate: 0.3,
        },
        // During the re-touch at the grasp pose (the touches' times depend on the drops,
        // which the descent waits out). In the first descent (1.0–1.3 s) the burst declares
        // a false contact 3 mm above the egg, whose touch height then reads a dome 111 mm
        // wide: the strategy refuses it before the arm error (grip reach).
        tacpalm_sim::faults::InjectedFault::NoiseBurst {
            from_s: 5.0,
            until_s: 5.3,
            sigma: 25.0,
        },
        // Before any run of this scene can be over: it touches after 1 s at the earliest,
        // then lifts and holds for 5 s (`hold_s`).
        tacpalm_sim::faults::InjectedFault::ArmError { at_s: 7.0 },
    ];
    let faulty = dir.path().join("faulty.ron");
    std::fs::write(&faulty, ron::to_string(&scene).unwrap()).unwrap();
    let file = dir.path().join("faulty.tprec");
    let err = run_scene(&RunArgs {
        scene: faulty,
        seed: None,
        dry_run: false,
        record: Some(file.clone()),
    })
    .expect_err("the faults fail the run");
    let (replayed, check) = replay_recording(&ReplayArgs { file, scene: None }).expect("runs");
    assert!(check.identical(), "{check:?}");
    assert_eq!(replayed.outcome, Outcome::Failed);
    // The same faults, in the same words, as the recorded run ended with — here the arm's
    // error mode, raised while the world acts on the frame's commands: the recording keeps
    // it as a late fault of that frame, so the replay ends on the same frame.
    let said = format!("{err:#}");
    assert!(said.contains("sim-arm"), "{said}");
    assert!(
        said.ends_with(&replayed.faults.join("; ")),
        "{said} vs {:?}",
        replayed.faults
    );
}
