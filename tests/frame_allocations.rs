//! The steady-state per-frame path — a 1920×1080 camera frame → preprocess → SSIM → contact
//! decision → servo command — allocates nothing once its buffers are sized (a counting
//! allocator watches this thread). The CNN is not part of it: it runs once per touch, on the
//! frame after the palm settles, and candle allocates its tensors.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::path::Path;

use tacpalm::commands::bench_frame::scaled_preprocessing;
use tacpalm::frame_path::FramePath;
use tacpalm::scene::Scene;
use tacpalm_core::Pose;
use tacpalm_sim::World;
use tacpalm_sim::objects::{Family, ObjectSpec, Pose2};
use tacpalm_sim::render::CameraModel;
use tacpalm_strategy::CurvedEstimate;

struct Counting;

thread_local! {
    static COUNTING: Cell<bool> = const { Cell::new(false) };
    static ALLOCATIONS: Cell<u64> = const { Cell::new(0) };
}

fn note() {
    // `try_with`: the thread-locals may be gone while a thread shuts down.
    let _ = COUNTING.try_with(|on| {
        if on.get() {
            let _ = ALLOCATIONS.try_with(|n| n.set(n.get() + 1));
        }
    });
}

// SAFETY: every call is passed straight to the system allocator; the counting touches only
// const-initialised thread-locals, which never allocate.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        note();
        // SAFETY: the caller's contract is forwarded unchanged.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: as above.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        note();
        // SAFETY: as above.
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        note();
        // SAFETY: as above.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static ALLOCATOR: Counting = Counting;

/// Allocations made on this thread while `f` runs.
fn allocations_in(f: impl FnOnce()) -> u64 {
    ALLOCATIONS.with(|n| n.set(0));
    COUNTING.with(|on| on.set(true));
    f();
    COUNTING.with(|on| on.set(false));
    ALLOCATIONS.with(|n| n.get())
}

#[test]
fn the_warm_per_frame_path_allocates_nothing() {
    let scene = Scene::load(Path::new("scenes/grasp_egg.ron")).expect("the scene loads");
    let camera = CameraModel::with_resolution(1920, 1080);
    let base = scene.world.sim().expect("a synthetic world").camera;
    let preprocessing = scaled_preprocessing(&scene.sensor.preprocessing, &base, &camera);
    let spec = ObjectSpec {
        family: Family::Ellipsoid,
        size_mm: 70.0,
    };
    let palm = Pose::new(300.0, 0.0, 0.0, 0.0);
    let feature = Pose2 {
        x: 1.0,
        y: 2.0,
        yaw_deg: 30.0,
    };
    let placed = tacpalm_sim::PlacedObject::with_feature_at(spec, &palm, feature);
    let mut world = World::new(-100.0, Some(placed), Default::default(), camera, 3).unwrap();
    let touch = world.palm_z_for_depth(&palm, 3.0).expect("under the palm");
    let render = |world: &mut World, dz: f64, t: f64| {
        let mut img = image::GrayImage::new(0, 0);
        world.render(
            &Pose {
                z: touch + dz,
                ..palm
            },
            t,
            &mut img,
        );
        img
    };
    let reference = render(&mut world, 6.0, 0.0);
    let frames: Vec<_> = (0..6)
        .map(|i| render(&mut world, 3.0 - i as f64, 0.1 * i as f64))
        .collect();
    let mut contact = scene.contact_config("grasp_egg").unwrap();
    contact.threshold = tacpalm_contact::Threshold::new(0.9).unwrap();
    let strategy = scene.strategy.expect("a strategy");
    let mut path = FramePath::new(
        preprocessing,
        &reference,
        contact,
        strategy,
        tacpalm_core::DEFAULT_CLOSING_AXIS_DEG,
    )
    .unwrap();
    let estimate = CurvedEstimate {
        x_mm: Some(1.2),
        y_mm: Some(-0.4),
        yaw_deg: Some(12.0),
    };
    let mut step = |raw: &image::GrayImage| {
        path.preprocess(raw).unwrap();
        let ssim = path.measure().unwrap();
        let decision = path.decide_contact(ssim, &palm, Some(touch));
        let command = path.command(&palm, &estimate);
        std::hint::black_box((decision, command));
        decision
    };
    // Warm-up: the buffers take their sizes.
    for raw in &frames {
        step(raw);
    }
    let mut decisions = Vec::with_capacity(60);
    let allocations = allocations_in(|| {
        for i in 0..60 {
            decisions.push(step(&frames[i % frames.len()]));
        }
    });
    assert_eq!(allocations, 0, "allocations in 60 warm frames");
    // The counter does see allocations.
    assert_eq!(
        allocations_in(|| drop(std::hint::black_box(vec![1u8; 10]))),
        1
    );
    // It did the work: the free frames are not contacts, the pressed ones are.
    assert!(
        !decisions[0].contact && decisions[5].contact,
        "{decisions:?}"
    );
}
