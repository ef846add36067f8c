//! The renderer's tests.

use super::*;

fn free_field() -> IndentationField {
    let mut f = IndentationField::default();
    f.compute(&SkinModel::default(), f64::NEG_INFINITY, |_, _| None);
    f
}

#[test]
fn same_seed_same_frame_other_seed_other_noise() {
    let field = free_field();
    let cam = CameraModel::with_resolution(128, 128);
    let mut a = Renderer::new(cam, SkinModel::default(), 3).unwrap();
    let mut b = Renderer::new(cam, SkinModel::default(), 3).unwrap();
    let mut c = Renderer::new(cam, SkinModel::default(), 4).unwrap();
    let (mut fa, mut fb, mut fc) = (
        GrayImage::new(1, 1),
        GrayImage::new(1, 1),
        GrayImage::new(1, 1),
    );
    a.render(&field, 0.5, &mut fa);
    b.render(&field, 0.5, &mut fb);
    c.render(&field, 0.5, &mut fc);
    assert_eq!(fa, fb);
    assert_ne!(fa, fc);
}

#[test]
fn redrawn_pins_leave_the_canvas_a_fresh_renderer_draws() {
    let skin = SkinModel::default();
    let dome = |cx: f64| {
        let mut f = IndentationField::default();
        f.compute(&skin, 2.0, |x, y| {
            Some(2.0 - ((x - cx).powi(2) + y * y) / 40.0)
        });
        f
    };
    let (pressed, moved) = (dome(0.0), dome(6.0));
    let cam = CameraModel::default();
    let mut frame = GrayImage::new(1, 1);
    let mut reused = Renderer::new(cam, skin, 1).unwrap();
    reused.render(&pressed, 0.0, &mut frame);
    let first = reused.canvas.clone();
    reused.render(&moved, 0.0, &mut frame);
    let mut fresh = Renderer::new(cam, skin, 1).unwrap();
    fresh.render(&moved, 0.0, &mut frame);
    assert_ne!(first, fresh.canvas, "the two contacts draw different pins");
    assert!(
        reused.canvas == fresh.canvas,
        "no trace of the earlier pins"
    );
}

#[test]
fn levels_look_like_a_tactip() {
    let field = free_field();
    let mut r = Renderer::new(CameraModel::default(), SkinModel::default(), 1).unwrap();
    let mut frame = GrayImage::new(1, 1);
    r.render(&field, 0.0, &mut frame);
    let centre = frame.get_pixel(160, 120)[0];
    assert!(centre > 110, "centre pin is bright: {centre}");
    let corner = frame.get_pixel(2, 2)[0];
    assert!(corner > 120, "surround is bright: {corner}");
    // Between the centre pin and its neighbours (1.5 mm away) the skin is dark.
    let gap = frame.get_pixel(160, 120 + 10)[0];
    assert!(gap < 45, "background between pins is dark: {gap}");
}

#[test]
fn renderers_of_one_camera_share_its_background_and_others_get_their_own() {
    let (skin, cam) = (SkinModel::default(), CameraModel::with_resolution(96, 64));
    let a = Renderer::new(cam, skin, 1).unwrap();
    let b = Renderer::new(cam, skin, 2).unwrap();
    assert!(Arc::ptr_eq(&a.base, &b.base));
    assert_eq!(
        *a.base,
        *a.background(),
        "the shared one is the one it would compute"
    );
    let brighter = CameraModel {
        surround: cam.surround + 10.0,
        ..cam
    };
    let c = Renderer::new(brighter, skin, 1).unwrap();
    assert!(!Arc::ptr_eq(&a.base, &c.base));
    assert_eq!(*c.base, *c.background());
    // a wider skin: the same camera, a larger disc in the image
    let wider = SkinModel {
        diameter_mm: skin.diameter_mm + 4.0,
        ..skin
    };
    let d = Renderer::new(cam, wider, 1).unwrap();
    assert_ne!(a.disc_radius_px(), d.disc_radius_px());
    assert!(
        !Arc::ptr_eq(&a.base, &d.base),
        "the disc's size is part of the key"
    );
    assert_eq!(*d.base, *d.background());
}

#[test]
fn gaussian_recurrence_matches_exp() {
    let mut out = [0.0f32; 9];
    gaussian_taps(-4.3, 0.2, 2.0, &mut out);
    for (k, v) in out.iter().enumerate() {
        let d = -4.3 + k as f64;
        assert!((*v as f64 - 2.0 * (-0.2 * d * d).exp()).abs() < 1e-5);
    }
}

#[test]
fn rejects_bad_cameras() {
    let cam = CameraModel {
        width: 4,
        ..CameraModel::default()
    };
    assert!(Renderer::new(cam, SkinModel::default(), 0).is_err());
    let skin = SkinModel::default();
    for (cam, field) in [
        (
            CameraModel {
                focal_px_per_rad: f64::INFINITY,
                ..CameraModel::default()
            },
            "camera.focal_px_per_rad",
        ),
        (
            CameraModel {
                width: 65_535,
                ..CameraModel::default()
            },
            "camera.width",
        ),
        (
            CameraModel {
                noise_sigma: -1.0,
                ..CameraModel::default()
            },
            "camera.noise_sigma",
        ),
        (
            CameraModel {
                camera_height_mm: 4.0,
                ..CameraModel::default()
            },
            "camera.camera_height_mm",
        ),
        (
            CameraModel {
                drift_period_s: f64::NAN,
                ..CameraModel::default()
            },
            "camera.drift_period_s",
        ),
    ] {
        let e = Renderer::new(cam, skin, 0).unwrap_err().to_string();
        assert!(e.starts_with(field), "{field}: {e}");
    }
    let bad_skin = SkinModel {
        pin_rings: 100_000,
        ..skin
    };
    let e = Renderer::new(CameraModel::default(), bad_skin, 0).unwrap_err();
    assert!(e.to_string().starts_with("skin.pin_rings"), "{e}");
}

#[test]
fn pins_the_camera_cannot_place_draw_nothing() {
    let mut r = Renderer::new(CameraModel::default(), SkinModel::default(), 1).unwrap();
    // as if the settings had skipped validation: no panic, no pixel drawn
    r.camera.focal_px_per_rad = f64::INFINITY;
    r.canvas_for = None;
    r.clear_pins();
    r.splat_pin(0.0, 0.0, 1.0, 0.0, 0.0, 0.0);
    r.splat_pin(1.0, 2.0, 1.0, 0.5, 0.1, -0.1);
    assert!(r.drawn.is_empty());
    r.camera.focal_px_per_rad = 1e12;
    r.splat_pin(1.0, 2.0, 1.0, 0.5, 0.1, -0.1);
    assert!(r.drawn.is_empty());
    // a pin at the frame's top-left corner draws only its part on the frame
    let mut r = Renderer::new(CameraModel::default(), SkinModel::default(), 1).unwrap();
    r.canvas_for = None;
    r.clear_pins();
    let (dx, dy) = (-160.0 / 140.0 * 25.0, -120.0 / 140.0 * 25.0);
    r.splat_pin(dx, dy, 1.0, 0.0, 0.0, 0.0);
    assert!(r.drawn.iter().all(|s| s.end <= r.canvas.len()));
}

#[test]
fn a_sensor_drawn_with_no_departure_renders_the_nominal_frame_and_a_drawn_one_does_not() {
    use crate::instance::SensorInstance;
    let (cam, skin) = (CameraModel::default(), SkinModel::default());
    let render = |instance: Option<&SensorInstance>| {
        let mut r = Renderer::for_sensor(cam, skin, instance, 5).unwrap();
        let mut out = GrayImage::new(1, 1);
        r.render(&free_field(), 1.0, &mut out);
        out
    };
    let still = SensorInstance {
        pin_jitter_mm: 0.0,
        pin_size_spread: 0.0,
        lens_offset_px: 0.0,
        lighting_gradient: 0.0,
        creep_mm: 0.0,
        ..SensorInstance::drawn(4)
    };
    assert_eq!(render(Some(&still)), render(None));
    assert_ne!(render(Some(&SensorInstance::drawn(4))), render(None));
}
