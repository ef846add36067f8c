//! Renderer throughput: frames per second on one core, free palm, in still contact and with
//! the palm moving in contact.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use image::GrayImage;
use tacpalm_core::Pose;
use tacpalm_sim::objects::{Family, ObjectSpec, Pose2};
use tacpalm_sim::render::CameraModel;
use tacpalm_sim::skin::SkinModel;
use tacpalm_sim::{PlacedObject, World};

fn world_at(width: u32, height: u32) -> (World, Pose) {
    let spec = ObjectSpec::new(Family::Ellipsoid, 70.0).expect("valid object");
    let palm = Pose::new(300.0, 0.0, 0.0, 0.0);
    let feature = Pose2 {
        x: 3.0,
        y: -2.0,
        yaw_deg: 30.0,
    };
    let obj = PlacedObject::with_feature_at(spec, &palm, feature);
    let world = World::new(
        -100.0,
        Some(obj),
        SkinModel::default(),
        CameraModel::with_resolution(width, height),
        1,
    )
    .expect("valid camera");
    (world, palm)
}

fn bench_render(c: &mut Criterion) {
    let mut group = c.benchmark_group("render");
    group.throughput(Throughput::Elements(1));
    for (w, h) in [(128, 128), (320, 240), (640, 480)] {
        let (mut world, palm) = world_at(w, h);
        let touch = world
            .palm_z_for_depth(&palm, 0.0)
            .expect("object under palm");
        let mut frame = GrayImage::new(w, h);
        let free = Pose {
            z: touch + 5.0,
            ..palm
        };
        group.bench_function(format!("free {w}x{h}"), |b| {
            b.iter(|| world.render(&free, 0.0, &mut frame))
        });
        let pressed = Pose {
            z: touch - 3.0,
            ..palm
        };
        // a still palm: the world keeps the field and the renderer its pins
        group.bench_function(format!("contact 3mm {w}x{h}"), |b| {
            b.iter(|| world.render(&pressed, 0.0, &mut frame))
        });
        // a palm moving 0.1 mm a frame: field and pins anew every frame
        let deeper = Pose {
            z: pressed.z - 0.1,
            ..pressed
        };
        let mut at = [pressed, deeper].into_iter().cycle();
        group.bench_function(format!("contact 3mm moving {w}x{h}"), |b| {
            b.iter(|| world.render(&at.next().unwrap_or(pressed), 0.0, &mut frame))
        });
    }
    group.finish();
}

criterion_group!(benches, bench_render);
criterion_main!(benches);
