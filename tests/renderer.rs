//! The synthetic palm seen through the sensor pipeline: SSIM falls as the skin is pressed.

use tacpalm::experiments::load_sim_scene;
use tacpalm::trials::{SsimProbe, trial_world};
use tacpalm_core::Pose;
use tacpalm_sim::objects::{Family, ObjectSpec, Pose2};

#[test]
fn ssim_falls_monotonically_with_depth_for_every_family() {
    let (scene, mut sim) = load_sim_scene(std::path::Path::new("scenes/default.ron")).unwrap();
    // Noise and drift off: the test is about the deformation, not the sensor noise.
    sim.camera.noise_sigma = 0.0;
    sim.camera.drift_amplitude = 0.0;
    let mut probe = SsimProbe::new(scene.sensor.preprocessing.clone()).unwrap();
    for family in Family::ALL {
        let spec = ObjectSpec::new(family, 50.0).unwrap();
        let palm = sim.arm_start;
        let feature = Pose2 {
            x: if family.is_edged() { 6.0 } else { 2.0 },
            y: 0.0,
            yaw_deg: 20.0,
        };
        let (mut world, _) = trial_world(&sim, spec, &palm, feature, 0).unwrap();
        let touch = world.palm_z_for_depth(&palm, 0.0).unwrap();
        let free = Pose {
            z: touch + 5.0,
            ..palm
        };
        probe.take_reference(&mut world, &free, 0.0).unwrap();
        let mut last = 1.0 + 1e-12;
        for step in 0..=8 {
            let depth = step as f64 * 0.5;
            let pressed = Pose {
                z: touch - depth,
                ..palm
            };
            let s = probe.measure(&mut world, &pressed, 0.0).unwrap();
            assert!(
                s < last,
                "{}: SSIM {s} at {depth} mm is not below {last}",
                spec.name()
            );
            if step == 0 {
                assert!(
                    s > 0.999,
                    "{}: untouched skin looks like the reference ({s})",
                    spec.name()
                );
            }
            last = s;
        }
        assert!(
            last < 0.8,
            "{}: 4 mm is clearly visible (SSIM {last})",
            spec.name()
        );
    }
}
