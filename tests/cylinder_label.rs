//! A lying cylinder's label is what its frame shows: the frame depends on where the axis lies
//! (Y, its distance from the palm centre, and the yaw), not on X along the axis; and a
//! mirrored frame is the frame of the label the mirror maps it to.

use candle_core::{Device, Tensor};
use image::GrayImage;
use tacpalm::experiments::load_sim_scene;
use tacpalm::trials::trial_world;
use tacpalm_core::{Pose, wrap_deg};
use tacpalm_perception::dataset::{PoseAxis, Sample};
use tacpalm_perception::mirror::{Mirror, mirrored_sample};
use tacpalm_sensor::preprocess::{Preprocessing, Preprocessor, Resize};
use tacpalm_sim::objects::{Family, ObjectSpec, Pose2};

const PX: usize = 32;

#[test]
fn a_cylinders_frame_shows_its_axis_and_mirrors_with_its_label() {
    let (scene, mut sim) = load_sim_scene(std::path::Path::new("scenes/default.ron")).unwrap();
    sim.camera.noise_sigma = 0.0;
    sim.camera.drift_amplitude = 0.0;
    let mut pre = Preprocessor::new(scene.sensor.preprocessing.clone()).unwrap();
    let mut to_input = Preprocessor::new(Preprocessing {
        resize: Some(Resize {
            width: PX as u32,
            height: PX as u32,
        }),
        ..Preprocessing::default()
    })
    .unwrap();
    let spec = ObjectSpec::new(Family::LateralCylinder, 40.0).unwrap();
    let mut frame_of = |x: f64, y: f64, yaw_deg: f64| -> Tensor {
        let palm = sim.arm_start;
        let feature = Pose2 { x, y, yaw_deg };
        let (mut world, _) = trial_world(&sim, spec, &palm, feature, 0).unwrap();
        let z = world.palm_z_for_depth(&palm, 3.0).unwrap();
        let (mut raw, mut processed, mut sized) = (
            GrayImage::new(1, 1),
            GrayImage::new(1, 1),
            GrayImage::new(1, 1),
        );
        let truth = world.render(&Pose { z, ..palm }, 0.0, &mut raw);
        let seen = truth.relative_pose.unwrap();
        assert!(
            (seen.y - y).abs() < 1e-6,
            "the world reports the Y it was given"
        );
        pre.process(&raw, &mut processed).unwrap();
        to_input.process(&processed, &mut sized).unwrap();
        let pixels: Vec<f32> = sized
            .as_raw()
            .iter()
            .map(|&v| f32::from(v) / 255.0)
            .collect();
        Tensor::from_vec(pixels, (1, 1, PX, PX), &Device::Cpu).unwrap()
    };
    let distance = |a: &Tensor, b: &Tensor| -> f32 {
        (a - b)
            .unwrap()
            .abs()
            .unwrap()
            .mean_all()
            .unwrap()
            .to_scalar::<f32>()
            .unwrap()
    };
    // Axis nearly along the palm's y, 4 mm off the centre: sliding it 8 mm along itself
    // changes (almost) nothing, moving it 2 mm across changes the frame.
    let here = frame_of(0.0, 4.0, 80.0);
    let along = distance(&here, &frame_of(8.0, 4.0, 80.0));
    let across = distance(&here, &frame_of(0.0, 6.0, 80.0));
    assert!(along < 0.2 * across, "along {along} vs across {across}");

    // Each mirror image is the frame of the mirrored label, read as the networks read it:
    // yaw modulo 180° (the world's convention wraps it into [−90°, 90°)).
    let sample = Sample {
        image: "image_0.png".into(),
        label: spec.name(),
        pose: [Some(0.0), Some(4.0), Some(3.0), None, None, Some(35.0)],
    };
    let frame = frame_of(0.0, 4.0, 35.0);
    for mirror in [Mirror::X, Mirror::Y, Mirror::Both] {
        let label = mirrored_sample(mirror, &sample, false);
        let (y, yaw) = (
            label.get(PoseAxis::Y).unwrap(),
            wrap_deg(label.get(PoseAxis::Rz).unwrap(), 180.0),
        );
        let mirrored = mirror.frames(&frame).unwrap();
        let same = distance(&mirrored, &frame_of(0.0, y, yaw));
        let unmirrored = distance(&frame, &frame_of(0.0, y, yaw));
        assert!(
            same < 0.2 * unmirrored,
            "{mirror:?}: {same} vs {unmirrored} (label Y {y}, yaw {yaw})"
        );
    }
}
