//! Times the Bristol preprocessing of the grasp scenes (crop 222×222 of a 320×240 frame, area
//! resize to 128×128, adaptive threshold), the resize alone, and the SSIM of two such
//! thresholded frames (the binary kernel), on generated frames.
//!
//! ```text
//! cargo run --release -p tacpalm_sensor --example preprocess_timing [reps]
//! ```
//! Prints per step the median and 10th percentile of `reps` calls (default 20 000) and a
//! checksum of the output (the SSIM's bits), to compare builds: the same checksum means the
//! same result.

use std::time::Instant;

use image::GrayImage;
use tacpalm_sensor::preprocess::{Crop, Preprocessing, Preprocessor, Resize};
use tacpalm_sensor::ssim::SsimScratch;

/// The median and 10th percentile of `reps` timed calls of `step`, µs.
fn time(reps: usize, mut step: impl FnMut()) -> (f64, f64) {
    let mut us = Vec::with_capacity(reps);
    for _ in 0..reps {
        let start = Instant::now();
        step();
        us.push(start.elapsed().as_secs_f64() * 1e6);
    }
    us.sort_by(f64::total_cmp);
    (us[reps / 2], us[reps / 10])
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let reps: usize = match std::env::args().nth(1) {
        Some(r) => r.parse()?,
        None => 20_000,
    };
    let frame = |mut state: u32| {
        GrayImage::from_fn(320, 240, |x, y| {
            state ^= state << 13;
            state ^= state >> 17;
            state ^= state << 5;
            image::Luma([((x * 7 + y * 3) % 200) as u8 + (state >> 29) as u8])
        })
    };
    let (raw, other) = (frame(12_345), frame(777));
    let crop = Some(Crop {
        x: 49,
        y: 9,
        width: 222,
        height: 222,
    });
    let resize = Preprocessing {
        crop,
        resize: Some(Resize {
            width: 128,
            height: 128,
        }),
        threshold: None,
    };
    for (name, steps) in [
        ("bristol", Preprocessing::bristol(crop)),
        ("resize", resize),
    ] {
        let mut pre = Preprocessor::new(steps)?;
        let mut out = GrayImage::new(1, 1);
        pre.process(&raw, &mut out)?;
        let (median, p10) = time(reps, || {
            pre.process(&raw, &mut out).expect("processed once already");
        });
        let checksum: u64 = out.as_raw().iter().map(|&v| u64::from(v)).sum();
        println!("{name}: median {median:.1} µs, p10 {p10:.1} µs (checksum {checksum})");
    }
    let mut pre = Preprocessor::new(Preprocessing::bristol(crop))?;
    let (mut a, mut b) = (GrayImage::new(1, 1), GrayImage::new(1, 1));
    pre.process(&raw, &mut a)?;
    pre.process(&other, &mut b)?;
    let mut scratch = SsimScratch::new();
    let value = scratch.ssim(&a, &b)?;
    let (median, p10) = time(reps, || {
        scratch.ssim(&a, &b).expect("compared once already");
    });
    println!(
        "binary ssim: median {median:.1} µs, p10 {p10:.1} µs (checksum {:016x})",
        value.to_bits()
    );
    Ok(())
}
