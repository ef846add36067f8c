//! Tests of the general SSIM kernel (the binary one tests itself in `binary`).

use super::*;
use image::Luma;

/// Deterministic xorshift noise image.
fn noise(w: u32, h: u32, seed: u64) -> GrayImage {
    let mut s = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
    GrayImage::from_fn(w, h, |_, _| {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        Luma([(s >> 56) as u8])
    })
}

fn c1() -> f64 {
    (K1 * DATA_RANGE).powi(2)
}

#[test]
fn kernel_is_normalised_and_matches_scipy() {
    let h = gaussian_half_kernel();
    assert!((h[0] + 2.0 * h[1..].iter().sum::<f64>() - 1.0).abs() < 1e-15);
    // scipy.ndimage._filters._gaussian_kernel1d(1.5, 0, 5)[5]
    assert!((h[0] - 0.266_011_724_861_794_36).abs() < 1e-15, "{}", h[0]);
}

#[test]
fn portable_and_dispatched_kernels_agree() {
    let (a, b) = (noise(150, 40, 1), noise(150, 40, 2));
    let mut s = SsimScratch::new();
    let dispatched = s.ssim(&a, &b).expect("valid sizes");
    let job = s.job(&a, &b);
    let portable = kernel_portable(&job, &mut s.buf) / (140.0 * 30.0);
    assert!((dispatched - portable).abs() < 1e-13);
}

#[test]
fn identity_is_one_and_order_does_not_matter() {
    for (w, h) in [(11, 11), (64, 64), (97, 33)] {
        let (a, b) = (noise(w, h, 5), noise(w, h, 6));
        assert!((ssim(&a, &a).expect("valid") - 1.0).abs() < 1e-12);
        let (ab, ba) = (ssim(&a, &b).expect("valid"), ssim(&b, &a).expect("valid"));
        assert!((ab - ba).abs() < 1e-15, "{ab} vs {ba}");
    }
}

#[test]
fn within_range_and_negative_for_inverted_images() {
    let a = noise(40, 40, 3);
    let neg = GrayImage::from_fn(40, 40, |x, y| Luma([255 - a.get_pixel(x, y)[0]]));
    let s = ssim(&a, &noise(40, 40, 4)).expect("valid sizes");
    assert!((-1.0..=1.0).contains(&s), "{s}");
    let s = ssim(&a, &neg).expect("valid sizes");
    assert!((-1.0..-0.5).contains(&s), "{s}");
}

#[test]
fn errors_name_the_sizes() {
    let err = ssim(&noise(20, 30, 1), &noise(30, 20, 1)).expect_err("sizes differ");
    let (a_width, a_height, b_width, b_height) = (20, 30, 30, 20);
    assert_eq!(
        err,
        SsimError::SizeMismatch {
            a_width,
            a_height,
            b_width,
            b_height
        }
    );
    assert!(err.to_string().contains("20x30") && err.to_string().contains("30x20"));
    for (w, h) in [(10, 50), (50, 10), (0, 0)] {
        let err = ssim(&noise(w, h, 1), &noise(w, h, 2)).expect_err("too small");
        assert_eq!(
            err,
            SsimError::TooSmall {
                width: w,
                height: h
            }
        );
        assert!(err.to_string().contains(&format!("{w}x{h}")));
    }
}

#[test]
fn constant_images_follow_the_luminance_term() {
    let a = GrayImage::from_pixel(16, 16, Luma([50]));
    let b = GrayImage::from_pixel(16, 16, Luma([200]));
    let expected = (2.0 * 50.0 * 200.0 + c1()) / (50.0f64.powi(2) + 200.0f64.powi(2) + c1());
    let s = ssim(&a, &b).expect("valid sizes");
    assert!((s - expected).abs() < 1e-12, "{s} vs {expected}");
    assert!((ssim(&a, &a).expect("valid sizes") - 1.0).abs() < 1e-12);
}

#[test]
fn binary_images() {
    let black = GrayImage::new(30, 30);
    let white = GrayImage::from_pixel(30, 30, Luma([255]));
    let s = ssim(&black, &white).expect("valid sizes");
    assert!((s - c1() / (255.0f64.powi(2) + c1())).abs() < 1e-12, "{s}");
    let stripes = |p: u32| {
        GrayImage::from_fn(60, 50, |x, _| {
            Luma([if (x / p).is_multiple_of(2) { 255 } else { 0 }])
        })
    };
    // a shifted copy of a 0/255 pattern is less similar than the pattern itself
    let s = ssim(&stripes(3), &stripes(4)).expect("valid sizes");
    assert!((-1.0..0.99).contains(&s), "{s}");
    assert!((ssim(&stripes(3), &stripes(3)).expect("valid") - 1.0).abs() < 1e-12);
}

#[test]
fn scratch_is_reused_without_growth() {
    let mut s = SsimScratch::default();
    s.ssim(&noise(300, 20, 1), &noise(300, 20, 2))
        .expect("valid sizes");
    let (ptr, cap) = (s.buf.ring.as_ptr(), s.cap);
    s.ssim(&noise(300, 20, 3), &noise(300, 20, 4))
        .expect("valid sizes");
    s.ssim(&noise(20, 300, 3), &noise(20, 300, 4))
        .expect("valid sizes");
    assert_eq!((ptr, cap), (s.buf.ring.as_ptr(), s.cap));
}
