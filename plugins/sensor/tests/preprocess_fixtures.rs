//! Preprocessing against OpenCV on the fixtures of `tools/make_sensor_fixtures.py`.

use std::path::{Path, PathBuf};

use serde::Deserialize;
use tacpalm_sensor::preprocess::{
    AdaptiveThreshold, Crop, PreprocessError, Preprocessing, Preprocessor, Resize, rgb_to_gray,
};

#[derive(Deserialize)]
struct Expected {
    threshold: Vec<ThresholdCase>,
    resize: Vec<ResizeCase>,
    pipeline: Vec<PipelineCase>,
    rgb_to_gray: Vec<GrayCase>,
}

#[derive(Deserialize)]
struct ThresholdCase {
    name: String,
    input: String,
    block: u32,
    offset: f32,
    output: String,
}

#[derive(Deserialize)]
struct ResizeCase {
    name: String,
    input: String,
    width: u32,
    height: u32,
    output: String,
}

#[derive(Deserialize)]
struct PipelineCase {
    name: String,
    input: String,
    crop: Crop,
    output: String,
}

#[derive(Deserialize)]
struct GrayCase {
    name: String,
    input: String,
    output: String,
}

fn fixtures() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures")
}

fn load(name: &str) -> image::DynamicImage {
    let path = fixtures().join(name);
    image::open(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

fn load_gray(name: &str) -> image::GrayImage {
    let img = load(name);
    assert_eq!(
        img.color(),
        image::ColorType::L8,
        "{name} must be 8-bit grey"
    );
    img.into_luma8()
}

fn expected() -> Expected {
    let path = fixtures().join("expected.json");
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).expect("expected.json parses")
}

/// (pixels that differ, largest difference).
fn diff(a: &image::GrayImage, b: &image::GrayImage) -> (usize, u8) {
    assert_eq!(a.dimensions(), b.dimensions());
    let mut count = 0;
    let mut worst = 0;
    for (x, y) in a.as_raw().iter().zip(b.as_raw()) {
        let d = x.abs_diff(*y);
        if d > 0 {
            count += 1;
            worst = worst.max(d);
        }
    }
    (count, worst)
}

fn run(cfg: Preprocessing, input: &image::GrayImage) -> image::GrayImage {
    let mut p = Preprocessor::new(cfg).expect("valid config");
    let mut out = image::GrayImage::new(1, 1);
    p.process(input, &mut out).expect("frame fits");
    out
}

#[test]
fn threshold_equals_opencv_exactly() {
    for case in expected().threshold {
        let cfg = Preprocessing {
            threshold: Some(AdaptiveThreshold {
                block: case.block,
                offset: case.offset,
            }),
            ..Preprocessing::default()
        };
        let got = run(cfg, &load_gray(&case.input));
        let (count, worst) = diff(&got, &load_gray(&case.output));
        assert_eq!(
            count, 0,
            "{}: {count} pixels differ (by up to {worst})",
            case.name
        );
    }
}

#[test]
fn resize_area_within_one_grey_level_of_opencv() {
    for case in expected().resize {
        let cfg = Preprocessing {
            resize: Some(Resize {
                width: case.width,
                height: case.height,
            }),
            ..Preprocessing::default()
        };
        let got = run(cfg, &load_gray(&case.input));
        let (count, worst) = diff(&got, &load_gray(&case.output));
        assert!(
            worst <= 1,
            "{}: {count} pixels differ, by up to {worst}",
            case.name
        );
        eprintln!("{}: {count} pixels off by 1", case.name);
    }
}

#[test]
fn bristol_pipeline_matches_opencv() {
    for case in expected().pipeline {
        let got = run(
            Preprocessing::bristol(Some(case.crop)),
            &load_gray(&case.input),
        );
        let (count, _) = diff(&got, &load_gray(&case.output));
        // a ±1 resize difference could flip a pixel sitting on the threshold
        let share = count as f64 / f64::from(got.width() * got.height());
        assert!(share < 0.002, "{}: {count} pixels differ", case.name);
        eprintln!("{}: {count} pixels differ", case.name);
    }
}

#[test]
fn rgb_to_gray_equals_opencv_exactly() {
    for case in expected().rgb_to_gray {
        let rgb = load(&case.input);
        assert_eq!(
            rgb.color(),
            image::ColorType::Rgb8,
            "{} must be RGB",
            case.name
        );
        let got = rgb_to_gray(&rgb.into_rgb8());
        let (count, worst) = diff(&got, &load_gray(&case.output));
        assert_eq!(
            count, 0,
            "{}: {count} pixels differ (by up to {worst})",
            case.name
        );
    }
}

// ---- behaviour through the public API (no fixtures needed) --------------------

/// Deterministic xorshift noise image.
fn noise(w: u32, h: u32, seed: u64) -> image::GrayImage {
    let mut s = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
    image::GrayImage::from_fn(w, h, |_, _| {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        image::Luma([(s >> 56) as u8])
    })
}

/// OpenCV's definition, computed directly: replicated-border box mean rounded to
/// an integer, then `src − mean > −ceil(offset)`.
fn threshold_reference(img: &image::GrayImage, block: u32, offset: f32) -> image::GrayImage {
    let (w, h) = (img.width() as i64, img.height() as i64);
    let r = i64::from(block / 2);
    let idelta = f64::from(offset).ceil() as i64;
    image::GrayImage::from_fn(img.width(), img.height(), |x, y| {
        let mut sum = 0i64;
        for dy in -r..=r {
            for dx in -r..=r {
                let sx = (i64::from(x) + dx).clamp(0, w - 1) as u32;
                let sy = (i64::from(y) + dy).clamp(0, h - 1) as u32;
                sum += i64::from(img.get_pixel(sx, sy)[0]);
            }
        }
        let mean = (sum as f64 / f64::from(block * block)).round() as i64;
        let src = i64::from(img.get_pixel(x, y)[0]);
        image::Luma([if src - mean > -idelta { 255 } else { 0 }])
    })
}

fn threshold_only(block: u32, offset: f32) -> Preprocessing {
    Preprocessing {
        threshold: Some(AdaptiveThreshold { block, offset }),
        ..Preprocessing::default()
    }
}

#[test]
fn threshold_matches_its_definition() {
    // blocks larger than the image exercise the replicated border everywhere
    for (w, h, block, offset) in [
        (40, 30, 3, 0.0),
        (37, 23, 11, 2.5),
        (20, 50, 61, -3.0),
        (9, 7, 15, 5.0),
    ] {
        let img = noise(w, h, u64::from(w + block));
        let got = run(threshold_only(block, offset), &img);
        assert_eq!(
            got,
            threshold_reference(&img, block, offset),
            "{w}x{h} block {block}"
        );
    }
}

#[test]
fn default_config_copies_the_frame() {
    assert_eq!(
        Preprocessing::default(),
        Preprocessing {
            crop: None,
            resize: None,
            threshold: None
        }
    );
    let img = noise(33, 21, 1);
    assert_eq!(run(Preprocessing::default(), &img), img);
}

#[test]
fn bristol_preset() {
    let crop = Crop {
        x: 1,
        y: 2,
        width: 3,
        height: 4,
    };
    let cfg = Preprocessing::bristol(Some(crop));
    assert_eq!(cfg.crop, Some(crop));
    assert_eq!(
        cfg.resize,
        Some(Resize {
            width: 128,
            height: 128
        })
    );
    assert_eq!(
        cfg.threshold,
        Some(AdaptiveThreshold {
            block: 61,
            offset: 5.0
        })
    );
    assert_eq!(Preprocessing::bristol(None).crop, None);
    let p = Preprocessor::new(cfg.clone()).expect("valid");
    assert_eq!(p.config(), &cfg);
}

#[test]
fn invalid_configs_are_rejected() {
    for block in [0, 1, 2, 4, 60, 65_537] {
        let err = Preprocessor::new(threshold_only(block, 0.0)).expect_err("bad block");
        assert_eq!(err, PreprocessError::BadBlock { block });
    }
    assert!(Preprocessor::new(threshold_only(3, f32::NAN)).is_err());
    let empty_crop = Preprocessing {
        crop: Some(Crop {
            x: 0,
            y: 0,
            width: 0,
            height: 5,
        }),
        ..Default::default()
    };
    assert_eq!(
        Preprocessor::new(empty_crop).expect_err("empty"),
        PreprocessError::EmptyCrop {
            width: 0,
            height: 5
        }
    );
    let empty_resize = Preprocessing {
        resize: Some(Resize {
            width: 5,
            height: 0,
        }),
        ..Default::default()
    };
    assert_eq!(
        Preprocessor::new(empty_resize).expect_err("empty"),
        PreprocessError::EmptyResize {
            width: 5,
            height: 0
        }
    );
}

#[test]
fn crop_outside_the_frame_names_both_sizes() {
    let cfg = Preprocessing {
        crop: Some(Crop {
            x: 600,
            y: 0,
            width: 100,
            height: 480,
        }),
        ..Default::default()
    };
    let mut p = Preprocessor::new(cfg).expect("valid");
    let mut out = image::GrayImage::new(1, 1);
    let err = p
        .process(&noise(640, 480, 1), &mut out)
        .expect_err("outside");
    let msg = err.to_string();
    assert!(msg.contains("100x480") && msg.contains("640x480"), "{msg}");
    assert!(matches!(
        err,
        PreprocessError::CropOutsideFrame {
            frame_width: 640,
            frame_height: 480,
            ..
        }
    ));
    let err = p
        .process(&image::GrayImage::new(0, 0), &mut out)
        .expect_err("empty");
    assert_eq!(
        err,
        PreprocessError::EmptyFrame {
            width: 0,
            height: 0
        }
    );
}

#[test]
fn steps_run_in_order_crop_resize_threshold() {
    let raw = noise(200, 150, 9);
    let crop = Crop {
        x: 13,
        y: 7,
        width: 150,
        height: 120,
    };
    let cropped = image::imageops::crop_imm(&raw, 13, 7, 150, 120).to_image();
    assert_eq!(
        run(
            Preprocessing {
                crop: Some(crop),
                ..Default::default()
            },
            &raw
        ),
        cropped
    );
    let resize = Some(Resize {
        width: 64,
        height: 48,
    });
    let resized = run(
        Preprocessing {
            resize,
            ..Default::default()
        },
        &cropped,
    );
    assert_eq!(
        run(
            Preprocessing {
                crop: Some(crop),
                resize,
                ..Default::default()
            },
            &raw
        ),
        resized
    );
    let thresholded = run(threshold_only(15, 2.0), &resized);
    let all = Preprocessing {
        crop: Some(crop),
        resize,
        threshold: Some(AdaptiveThreshold {
            block: 15,
            offset: 2.0,
        }),
    };
    assert_eq!(run(all, &raw), thresholded);
    // a crop read in place by the threshold alone, no resize between
    let crop_then_threshold = Preprocessing {
        crop: Some(crop),
        ..threshold_only(15, 2.0)
    };
    assert_eq!(
        run(crop_then_threshold, &raw),
        run(threshold_only(15, 2.0), &cropped)
    );
}

#[test]
fn resize_area_is_a_coverage_average() {
    // constant images stay constant at any factor, up or down
    for (sw, sh, dw, dh) in [
        (100, 90, 37, 29),
        (64, 64, 16, 8),
        (10, 10, 25, 13),
        (7, 5, 7, 2),
        (1, 1, 5, 3),
    ] {
        let img = image::GrayImage::from_pixel(sw, sh, image::Luma([173]));
        let got = run(
            Preprocessing {
                resize: Some(Resize {
                    width: dw,
                    height: dh,
                }),
                ..Default::default()
            },
            &img,
        );
        assert_eq!(got.dimensions(), (dw, dh));
        assert!(got.pixels().all(|p| p[0] == 173), "{sw}x{sh} -> {dw}x{dh}");
    }
    // 2:1 in x, 3:1 in y on a ramp: each output is its 2×3 block's mean
    let img = image::GrayImage::from_fn(8, 6, |x, y| image::Luma([(10 * x + 3 * y) as u8]));
    let got = run(
        Preprocessing {
            resize: Some(Resize {
                width: 4,
                height: 2,
            }),
            ..Default::default()
        },
        &img,
    );
    for (x, y, p) in got.enumerate_pixels() {
        let mean = (10.0 * (2.0 * x as f64 + 0.5)) + 3.0 * (3.0 * y as f64 + 1.0);
        assert!(
            (f64::from(p[0]) - mean).abs() <= 0.5,
            "({x}, {y}): {} vs {mean}",
            p[0]
        );
    }
}

#[test]
fn steady_state_reuses_the_output_buffer() {
    let mut p = Preprocessor::new(Preprocessing::bristol(Some(Crop {
        x: 80,
        y: 0,
        width: 480,
        height: 480,
    })))
    .expect("valid");
    let mut out = image::GrayImage::new(1, 1);
    p.process(&noise(640, 480, 1), &mut out).expect("fits");
    assert_eq!(out.dimensions(), (128, 128));
    let ptr = out.as_raw().as_ptr();
    for seed in 2..5 {
        p.process(&noise(640, 480, seed), &mut out).expect("fits");
        assert_eq!(out.as_raw().as_ptr(), ptr, "output was reallocated");
        assert!(out.pixels().all(|v| v[0] == 0 || v[0] == 255));
    }
}

#[test]
fn config_serde_defaults_and_round_trip() {
    let cfg: Preprocessing = serde_json::from_str("{}").expect("empty object is the default");
    assert_eq!(cfg, Preprocessing::default());
    let cfg: Preprocessing =
        serde_json::from_str(r#"{"threshold": {"block": 61}}"#).expect("partial");
    assert_eq!(
        cfg.threshold,
        Some(AdaptiveThreshold {
            block: 61,
            offset: 0.0
        })
    );
    let bristol = Preprocessing::bristol(Some(Crop {
        x: 80,
        y: 0,
        width: 480,
        height: 480,
    }));
    let text = serde_json::to_string(&bristol).expect("serialises");
    assert_eq!(
        serde_json::from_str::<Preprocessing>(&text).expect("parses"),
        bristol
    );
}

#[test]
fn rgb_to_gray_weights() {
    let px = |r, g, b| {
        let img = image::RgbImage::from_pixel(2, 1, image::Rgb([r, g, b]));
        rgb_to_gray(&img).get_pixel(1, 0)[0]
    };
    assert_eq!((px(0, 0, 0), px(255, 255, 255)), (0, 255));
    // 0.299·255 = 76.2, 0.587·255 = 149.7, 0.114·255 = 29.1
    assert_eq!((px(255, 0, 0), px(0, 255, 0), px(0, 0, 255)), (76, 150, 29));
}
