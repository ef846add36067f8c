//! A folder of frames feeds recorded frames through the same pipeline: frames of a descent onto
//! an egg, rendered by the synthetic world and saved as PNGs, are played through the sensor
//! and contact plugins; contact is declared on the first frame whose SSIM to the reference,
//! computed offline with the same preprocessing and SSIM, falls below the threshold.

use std::path::Path;

use tacpalm::assemble::build_app;
use tacpalm::runner::{Outcome, run_headless};
use tacpalm::scene::{Scene, WorldConfig};
use tacpalm_capture::FolderConfig;
use tacpalm_core::Pose;
use tacpalm_sensor::preprocess::Preprocessor;
use tacpalm_sensor::ssim::SsimScratch;
use tacpalm_sim::World;

#[test]
fn a_folder_of_frames_plays_through_the_contact_pipeline() {
    let scene = Scene::load(Path::new("scenes/paper_threshold.ron")).expect("the scene");
    let sim = scene.world.sim().expect("a synthetic world").clone();
    let mut world =
        World::new(sim.table_z_mm, sim.object, sim.skin, sim.camera, sim.seed).expect("the world");
    let dir = tempfile::tempdir().expect("a temp dir");
    // 6 still frames (the reference is taken after 5), then down at 5 mm/s, 30 frames/s.
    let step_mm = 5.0 / scene.frame_rate_hz;
    let mut frame = image::GrayImage::new(1, 1);
    let mut truth = Vec::new();
    for n in 0..150 {
        let z = sim.arm_start.z - step_mm * (n as f64 - 5.0).max(0.0);
        let palm = Pose { z, ..sim.arm_start };
        let c = world.render(&palm, n as f64 / scene.frame_rate_hz, &mut frame);
        truth.push(c.indentation_mm);
        frame
            .save(dir.path().join(format!("image_{n}.png")))
            .expect("a frame is written");
    }
    // What the pipeline should find: preprocess, SSIM to the 6th frame, first one below.
    let threshold = scene
        .contact_config("test")
        .expect("the contact settings")
        .threshold
        .get();
    let mut pre = Preprocessor::new(scene.sensor.preprocessing.clone()).expect("preprocessing");
    let mut ssim = SsimScratch::new();
    let load = |n: usize| {
        image::open(dir.path().join(format!("image_{n}.png")))
            .unwrap()
            .into_luma8()
    };
    let (mut reference, mut processed) = (image::GrayImage::new(1, 1), image::GrayImage::new(1, 1));
    pre.process(&load(5), &mut reference).unwrap();
    let (expected_frame, expected_ssim) = (6..150)
        .find_map(|n| {
            pre.process(&load(n), &mut processed).unwrap();
            let s = ssim.ssim(&processed, &reference).unwrap();
            (s < threshold).then_some((n, s))
        })
        .expect("the descent reaches contact within the recording");
    assert!(
        truth[expected_frame] > 0.0,
        "no contact before the skin touches"
    );

    let mut played = scene.clone();
    played.world = WorldConfig::Folder(FolderConfig {
        folder: dir.path().to_path_buf(),
        arm_pose: sim.arm_start,
    });
    let report = run_headless(build_app(&played, "folder").expect("the app builds"));
    assert_eq!(report.outcome, Outcome::Contact, "{report:?}");
    let contact = report.contact.expect("a contact");
    assert_eq!(contact.ssim, expected_ssim, "frame {expected_frame}");
    // No world truth in a folder of frames.
    assert_eq!(contact.true_indentation_mm, None);
}

#[test]
fn a_world_written_with_the_older_name_replay_still_loads() {
    let world = |name: &str| {
        format!("{name}((folder: \"frames\", arm_pose: (x: 300.0, y: 0.0, z: -40.0, yaw: 0.0)))")
    };
    for name in ["Folder", "Replay"] {
        let parsed: WorldConfig =
            tacpalm::scene::parse_ron(&world(name), Path::new("world.ron")).expect("it parses");
        assert!(
            matches!(&parsed, WorldConfig::Folder(f) if f.folder == Path::new("frames")),
            "{name}: {parsed:?}"
        );
    }
}
