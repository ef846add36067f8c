//! `tacpalm camera` on a synthetic raw 1920×1080 frame set up as a real TacTip's is (the lens
//! axis off centre, the disc inside a bright rim on a dark surround): it finds every pin and
//! the disc, and the threshold it proposes shows the pipeline as many pins as the sensor check
//! expects of a healthy skin.

use std::path::Path;

use image::GrayImage;
use tacpalm::commands::camera::{CameraArgs, camera};
use tacpalm::scene::{Scene, WorldConfig, parse_ron};
use tacpalm_sensor::health::{HealthLimits, count_pins};
use tacpalm_sensor::preprocess::Preprocessor;
use tacpalm_sim::render::Renderer;

#[test]
fn a_raw_1080p_frame_gets_a_crop_round_its_disc_and_a_threshold_that_shows_every_pin() {
    let dir = tempfile::tempdir().unwrap();
    let scene_path = Path::new("scenes/camera_1080p.ron");
    let summary = camera(&CameraArgs {
        scene: scene_path.to_path_buf(),
        frames: 2,
        side: 128,
        out: dir.path().to_path_buf(),
        write_scene: Some(dir.path().join("scene.ron")),
    })
    .unwrap();
    let p = &summary.proposal;
    assert_eq!(summary.frame, (1920, 1080));

    // The disc where the camera model puts it: the lens axis 73 px right, 41 px up.
    let scene = Scene::load(scene_path).unwrap();
    let WorldConfig::Sim(sim) = &scene.world else {
        panic!("a synthetic scene")
    };
    let truth = Renderer::new(sim.camera, sim.skin, 1).unwrap();
    let (cx, cy) = (960.0 + 73.0, 540.0 - 41.0);
    assert!((p.disc.centre_px.0 - cx).abs() <= 2.0, "{:?}", p.disc);
    assert!((p.disc.centre_px.1 - cy).abs() <= 2.0, "{:?}", p.disc);
    assert!(
        (p.disc.radius_px - truth.disc_radius_px()).abs() <= 3.0,
        "{:?} vs {}",
        p.disc,
        truth.disc_radius_px()
    );
    let crop = p.preprocessing.crop.unwrap();
    let side = 2.0 * truth.disc_radius_px();
    assert!((f64::from(crop.width) - side).abs() <= 6.0, "{crop:?}");
    assert!(
        (f64::from(crop.x) - (cx - side / 2.0)).abs() <= 4.0,
        "{crop:?}"
    );
    assert!(
        (f64::from(crop.y) - (cy - side / 2.0)).abs() <= 4.0,
        "{crop:?}"
    );

    // Every pin of the skin, raw and after the proposed preprocessing.
    let pins = sim.skin.pin_layout().len();
    assert_eq!(pins, 127);
    assert_eq!(p.pins_in_frame, pins);
    let raw: GrayImage = image::open(dir.path().join("raw.png")).unwrap().to_luma8();
    let mut processed = GrayImage::new(1, 1);
    Preprocessor::new(p.preprocessing.clone())
        .unwrap()
        .process(&raw, &mut processed)
        .unwrap();
    let seen = count_pins(&processed);
    assert_eq!(seen, p.pins_processed);
    let expected = HealthLimits::default().min_pins.unwrap();
    assert!(seen >= expected && seen as usize <= pins, "{seen} pins");
    assert!(
        p.noise_sigma.is_some_and(|n| (0.5..2.0).contains(&n)),
        "{p:?}"
    );

    // The scene copy holds the proposal and parses as a scene.
    let text = std::fs::read_to_string(dir.path().join("scene.ron")).unwrap();
    let copy: Scene = parse_ron(&text, &dir.path().join("scene.ron")).unwrap();
    assert_eq!(copy.sensor.preprocessing, p.preprocessing);
    assert_eq!(copy.name, scene.name);
}

#[test]
fn the_default_camera_is_found_too_and_a_bad_request_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let args = CameraArgs {
        scene: "scenes/default.ron".into(),
        frames: 1,
        side: 128,
        out: dir.path().to_path_buf(),
        write_scene: Some(dir.path().join("scene.ron")),
    };
    let summary = camera(&args).unwrap();
    assert_eq!(summary.proposal.pins_in_frame, 127);
    assert!(
        summary.proposal.noise_sigma.is_none(),
        "one frame: no noise"
    );
    let e = camera(&CameraArgs {
        frames: 0,
        ..args.clone()
    })
    .unwrap_err();
    assert!(e.to_string().contains("--frames"), "{e}");
    let e = camera(&CameraArgs { side: 4, ..args }).unwrap_err();
    assert!(e.to_string().contains("--side"), "{e}");
}
