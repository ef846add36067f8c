//! Criterion benchmarks: SSIM at camera-relevant sizes and the Bristol preprocessing preset.
//!
//! Run with `cargo bench -p tacpalm_sensor --bench ssim`.

use std::hint::black_box;

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use image::GrayImage;
use tacpalm_sensor::preprocess::{Crop, Preprocessing, Preprocessor};
use tacpalm_sensor::ssim::SsimScratch;

/// Deterministic xorshift noise.
fn noise(w: u32, h: u32, seed: u32) -> GrayImage {
    let mut s = seed.wrapping_mul(2_654_435_761) | 1;
    GrayImage::from_fn(w, h, |_, _| {
        s ^= s << 13;
        s ^= s >> 17;
        s ^= s << 5;
        image::Luma([(s >> 24) as u8])
    })
}

/// Deterministic TacTip-like frame: bright Gaussian dots on a dark background, shifted by `dx`.
fn blobs(w: u32, h: u32, dx: f32) -> GrayImage {
    let pitch = (w.min(h) as f32 / 12.0).max(6.0);
    let sigma = pitch / 6.0;
    GrayImage::from_fn(w, h, |x, y| {
        let fx = (x as f32 - dx) / pitch;
        let fy = y as f32 / pitch;
        let ox = (fx - fx.round()) * pitch;
        let oy = (fy - fy.round()) * pitch;
        let v = 25.0 + 200.0 * (-(ox * ox + oy * oy) / (2.0 * sigma * sigma)).exp();
        image::Luma([v as u8])
    })
}

fn bench_ssim(c: &mut Criterion) {
    let mut group = c.benchmark_group("ssim");
    for (w, h) in [(128u32, 128u32), (640, 480), (1920, 1080)] {
        group.throughput(Throughput::Elements(u64::from(w) * u64::from(h)));
        let mut scratch = SsimScratch::new();
        let (a, b) = (noise(w, h, 1), noise(w, h, 2));
        group.bench_with_input(
            BenchmarkId::new("noise", format!("{w}x{h}")),
            &(a, b),
            |bch, (a, b)| bch.iter(|| scratch.ssim(black_box(a), black_box(b))),
        );
        let (a, b) = (blobs(w, h, 0.0), blobs(w, h, 1.5));
        group.bench_with_input(
            BenchmarkId::new("blobs", format!("{w}x{h}")),
            &(a, b),
            |bch, (a, b)| bch.iter(|| scratch.ssim(black_box(a), black_box(b))),
        );
    }
    // thresholded frames (0/255, what the contact detector compares): the look-up kernel
    let mut scratch = SsimScratch::new();
    let (a, b) = (binary(&blobs(128, 128, 0.0)), binary(&blobs(128, 128, 1.5)));
    group.throughput(Throughput::Elements(128 * 128));
    group.bench_with_input(
        BenchmarkId::new("thresholded", "128x128"),
        &(a, b),
        |bch, (a, b)| bch.iter(|| scratch.ssim(black_box(a), black_box(b))),
    );
    group.finish();
}

/// `img` thresholded at mid-grey to 0/255.
fn binary(img: &GrayImage) -> GrayImage {
    let mut out = img.clone();
    for v in out.iter_mut() {
        *v = if *v > 127 { 255 } else { 0 };
    }
    out
}

/// The Bristol preset (crop, 128² area resize, 61/5 threshold) with this crop.
fn bristol(x: u32, y: u32, side: u32) -> Preprocessor {
    let crop = Crop {
        x,
        y,
        width: side,
        height: side,
    };
    match Preprocessor::new(Preprocessing::bristol(Some(crop))) {
        Ok(p) => p,
        Err(e) => panic!("Bristol preset is valid: {e}"),
    }
}

fn bench_preprocess(c: &mut Criterion) {
    let mut out = GrayImage::new(128, 128);
    // a 640×480 camera frame, and the synthetic world's 320×240 one with the grasp scenes' crop
    for (w, h, mut pre) in [
        (640, 480, bristol(80, 0, 480)),
        (320, 240, bristol(49, 9, 222)),
    ] {
        let raw = blobs(w, h, 0.0);
        c.bench_function(&format!("preprocess/bristol_{w}x{h}"), |bch| {
            bch.iter(|| pre.process(black_box(&raw), &mut out))
        });
    }
}

criterion_group!(benches, bench_ssim, bench_preprocess);
criterion_main!(benches);
