//! Drawn sensors against the real TacTip's asymmetry (issue 38): a real frame's SSIM to its
//! own mirror image is 0.51–0.65 (127-pin TacTip, public frames, binary), where the nominal
//! synthetic skin's is 0.98. A drawn sensor's free skin must lie in 0.5–0.7 about both of
//! the processed frame's axes; the nominal sensor, the control, stays symmetric. All frames
//! at fixed times from fixed seeds: deterministic.

use std::path::Path;

use tacpalm::experiments::load_sim_scene;
use tacpalm::skin_response::{free_drift_ssim, free_mirror_ssim};
use tacpalm_sensor::preprocess::Preprocessing;
use tacpalm_sim::SimConfig;
use tacpalm_sim::instance::SensorInstance;

/// The grasp scenes' sim and preprocessing (128×128, adaptive threshold), on `instance`.
fn sensor(instance: Option<SensorInstance>) -> (SimConfig, Preprocessing) {
    let (scene, mut sim) =
        load_sim_scene(Path::new("scenes/grasp_stability.ron")).expect("the scene loads");
    sim.instance = instance;
    (sim, scene.sensor.preprocessing)
}

#[test]
fn drawn_sensors_are_as_asymmetric_as_a_real_tactip_and_the_nominal_one_is_not() {
    let (nominal, pre) = sensor(None);
    let m = free_mirror_ssim(&nominal, &pre).expect("renders");
    assert!(m.iter().all(|&s| s > 0.95), "nominal: {m:?}");
    for seed in 1..=6 {
        let (sim, pre) = sensor(Some(SensorInstance::drawn(seed)));
        let [columns, rows, turned] = free_mirror_ssim(&sim, &pre).expect("renders");
        println!(
            "drawn sensor {seed}: mirror SSIM {columns:.3} / {rows:.3}, half turn {turned:.3}"
        );
        for s in [columns, rows] {
            assert!((0.5..=0.7).contains(&s), "sensor {seed}: {s:.3}");
        }
    }
}

#[test]
fn a_drawn_sensor_creeps_over_a_session_and_the_nominal_one_does_not() {
    let (sim, pre) = sensor(Some(SensorInstance::drawn(2)));
    let at_start = free_drift_ssim(&sim, &pre, 0.0).expect("renders");
    let half_hour = free_drift_ssim(&sim, &pre, 1800.0).expect("renders");
    println!("drawn sensor 2: free skin vs the session's start {at_start:.3} → {half_hour:.3}");
    assert!(
        at_start > 0.97,
        "the same moment differs only by noise: {at_start:.3}"
    );
    assert!(half_hour < at_start - 0.1, "{half_hour:.3}");
    let (nominal, pre) = sensor(None);
    let still = free_drift_ssim(&nominal, &pre, 1800.0).expect("renders");
    assert!(still > 0.95, "the nominal skin does not creep: {still:.3}");
}

#[test]
fn a_world_started_later_in_the_session_sees_the_creep_only_on_a_drawn_sensor() {
    use image::GrayImage;
    use tacpalm_sim::World;
    let frame = |instance: Option<SensorInstance>, session_s: f64| {
        let (sim, _) = sensor(instance);
        let mut world =
            World::for_sensor(sim.table_z_mm, None, sim.sensor(), sim.seed).expect("a world");
        world.start_session_at(session_s);
        let mut out = GrayImage::new(1, 1);
        world.render(&sim.arm_start, 0.0, &mut out);
        out
    };
    let drawn = Some(SensorInstance::drawn(2));
    assert_ne!(frame(drawn, 0.0), frame(drawn, 1800.0));
    assert_eq!(frame(None, 0.0), frame(None, 1800.0));
}
