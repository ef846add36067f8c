//! Camera set-up from raw frames of the free skin (`tacpalm camera`): find the skin's disc and
//! its pins, propose the crop (the square around the disc) and the adaptive threshold that
//! gives the pipeline the pins the raw frame shows, and measure brightness and noise. Plain
//! functions on frames of any size, grey levels 0–255 (frame axes: column right, row down).

use image::GrayImage;

use crate::blobs::blobs;
use crate::health::count_pins;
use crate::preprocess::{AdaptiveThreshold, Crop, Preprocessing, Preprocessor, Resize};

/// The skin's disc in a raw frame, pixels.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Disc {
    /// Its centre (column, row), pixels.
    pub centre_px: (f64, f64),
    /// Its radius, pixels.
    pub radius_px: f64,
}

/// What the set-up proposes for a camera, and what it measured.
#[derive(Debug, Clone, PartialEq)]
pub struct Proposal {
    /// The disc found in the first frame.
    pub disc: Disc,
    /// The grey level separating pins from the dark skin between them (Otsu's).
    pub pin_level: u8,
    /// Pins seen in the raw frame (bright blobs inside the disc).
    pub pins_in_frame: usize,
    /// The preprocessing proposed: the square around the disc, the resize asked for, the
    /// threshold chosen.
    pub preprocessing: Preprocessing,
    /// Pins the pipeline sees with it ([`count_pins`] on the processed frame).
    pub pins_processed: u32,
    /// Thresholds around the chosen one that give the same count: its offsets from
    /// `offset_range.0` to `.1`, grey levels (a wide plateau is a robust choice).
    pub offset_range: (f32, f32),
    /// Mean grey level inside the disc.
    pub brightness: f64,
    /// Temporal noise inside the disc, grey levels (the standard deviation of the difference
    /// of two frames over √2); `None` from one frame.
    pub noise_sigma: Option<f64>,
}

/// Why no proposal could be made.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SetupError {
    /// No frame was given.
    #[error("no frame to look at")]
    NoFrame,
    /// The frames differ in size.
    #[error("frame {index} is {got:?} pixels, the first {want:?}")]
    SizeChanged {
        /// Which frame.
        index: usize,
        /// Its size.
        got: (u32, u32),
        /// The first frame's.
        want: (u32, u32),
    },
    /// No dark region enclosed by brighter pixels: no disc.
    #[error(
        "no skin disc found: no dark region enclosed by a brighter rim or surround (is the \
         camera on, looking at the skin, the frame not saturated?)"
    )]
    NoDisc,
    /// The square around the disc leaves the frame.
    #[error(
        "the skin's disc (centre {centre:?} px, radius {radius:.0} px) reaches past the frame's \
         edge; centre the camera on the skin"
    )]
    DiscCut {
        /// Centre, pixels.
        centre: (f64, f64),
        /// Radius, pixels.
        radius: f64,
    },
    /// The preprocessing could not run.
    #[error("preprocessing: {0}")]
    Preprocess(String),
}

/// Grey level by Otsu's method: the split maximising the between-class variance.
pub fn otsu_level(frame: &GrayImage) -> u8 {
    let mut hist = [0u64; 256];
    for &v in frame.as_raw() {
        hist[usize::from(v)] += 1;
    }
    let total: u64 = hist.iter().sum();
    let sum_all: f64 = hist
        .iter()
        .enumerate()
        .map(|(i, &n)| i as f64 * n as f64)
        .sum();
    let (mut below, mut sum_below, mut best) = (0u64, 0.0f64, (0u8, -1.0f64));
    for (level, &n) in hist.iter().enumerate() {
        below += n;
        sum_below += level as f64 * n as f64;
        let above = total - below;
        if below == 0 || above == 0 {
            continue;
        }
        let (w0, w1) = (below as f64, above as f64);
        let (m0, m1) = (sum_below / w0, (sum_all - sum_below) / w1);
        let between = w0 * w1 * (m0 - m1).powi(2);
        if between > best.1 {
            best = (level as u8, between);
        }
    }
    best.0
}

/// The skin's disc: the largest dark region (below `level`) that does not reach the frame's
/// edge — the skin between the pins, enclosed by the bright rim or surround. Its centre and
/// radius are its bounding box's.
pub fn find_disc(frame: &GrayImage, level: u8) -> Result<Disc, SetupError> {
    let disc = blobs(frame, |v| v <= level)
        .into_iter()
        .filter(|b| !b.touches_edge)
        .max_by_key(|b| b.pixels)
        .ok_or(SetupError::NoDisc)?;
    let side = ((disc.max.0 - disc.min.0 + 1) + (disc.max.1 - disc.min.1 + 1)) as f64 / 2.0;
    Ok(Disc {
        centre_px: disc.centre(),
        radius_px: side / 2.0,
    })
}

/// The pins in a raw frame: bright blobs (above `level`) whose centre lies inside the disc and
/// which are smaller than 1 % of it (the rim and surround are not pins).
pub fn raw_pins(frame: &GrayImage, level: u8, disc: &Disc) -> usize {
    let area = std::f64::consts::PI * disc.radius_px * disc.radius_px;
    blobs(frame, |v| v > level)
        .iter()
        .filter(|b| b.pixels >= 2 && (b.pixels as f64) < area / 100.0)
        .filter(|b| {
            let (x, y) = b.centre();
            (x - disc.centre_px.0).hypot(y - disc.centre_px.1) < disc.radius_px
        })
        .count()
}

/// The square around `disc`, pixels; an error if it leaves a `width` × `height` frame.
pub fn crop_around(disc: &Disc, width: u32, height: u32) -> Result<Crop, SetupError> {
    let cut = SetupError::DiscCut {
        centre: disc.centre_px,
        radius: disc.radius_px,
    };
    let side = (2.0 * disc.radius_px).round();
    let x = (disc.centre_px.0 - side / 2.0).round();
    let y = (disc.centre_px.1 - side / 2.0).round();
    if x < 0.0 || y < 0.0 || x + side > f64::from(width) || y + side > f64::from(height) {
        return Err(cut);
    }
    Ok(Crop {
        x: x as u32,
        y: y as u32,
        width: side as u32,
        height: side as u32,
    })
}

/// Blocks tried, as fractions of the processed frame's side (odd pixel counts near these).
const BLOCK_FRACTIONS: [f64; 6] = [0.1, 0.2, 0.3, 0.4, 0.5, 0.6];
/// Offsets tried, grey levels.
const OFFSETS: std::ops::RangeInclusive<i32> = -20..=40;

/// Proposes the preprocessing for frames of the free skin: the square around the disc,
/// resized to `resize`, and the adaptive threshold (block, offset) whose processed frame shows
/// as many pins as the raw frame — of the blocks and offsets that do (or come nearest), the
/// middle of the widest run of offsets.
pub fn propose(frames: &[GrayImage], resize: Resize) -> Result<Proposal, SetupError> {
    let first = frames.first().ok_or(SetupError::NoFrame)?;
    if let Some((index, f)) = frames
        .iter()
        .enumerate()
        .find(|(_, f)| f.dimensions() != first.dimensions())
    {
        return Err(SetupError::SizeChanged {
            index,
            got: f.dimensions(),
            want: first.dimensions(),
        });
    }
    let level = otsu_level(first);
    let disc = find_disc(first, level)?;
    let pins_in_frame = raw_pins(first, level, &disc);
    let crop = crop_around(&disc, first.width(), first.height())?;
    let bad = |e: crate::preprocess::PreprocessError| SetupError::Preprocess(e.to_string());
    let mut resized = GrayImage::new(1, 1);
    Preprocessor::new(Preprocessing {
        crop: Some(crop),
        resize: Some(resize),
        threshold: None,
    })
    .map_err(bad)?
    .process(first, &mut resized)
    .map_err(bad)?;
    let (threshold, pins_processed, offset_range) =
        best_threshold(&resized, pins_in_frame).map_err(bad)?;
    Ok(Proposal {
        disc,
        pin_level: level,
        pins_in_frame,
        preprocessing: Preprocessing {
            crop: Some(crop),
            resize: Some(resize),
            threshold: Some(threshold),
        },
        pins_processed,
        offset_range,
        brightness: disc_mean(first, &disc),
        noise_sigma: frames.get(1).map(|second| disc_noise(first, second, &disc)),
    })
}

/// The threshold that gives `resized` the pin count nearest `want` (see [`propose`]), its
/// count and its run of offsets.
fn best_threshold(
    resized: &GrayImage,
    want: usize,
) -> Result<(AdaptiveThreshold, u32, (f32, f32)), crate::preprocess::PreprocessError> {
    let side = resized.width().min(resized.height());
    let mut out = GrayImage::new(1, 1);
    // (miss, -run length, block, first offset of the run, last offset, count)
    let mut best: Option<(u32, i32, u32, i32, i32, u32)> = None;
    for fraction in BLOCK_FRACTIONS {
        let block = ((f64::from(side) * fraction) as u32 / 2 * 2 + 1).max(3);
        let mut run: Option<(i32, i32, u32)> = None;
        for offset in OFFSETS.chain(std::iter::once(i32::MAX)) {
            let count = match offset {
                i32::MAX => None,
                _ => {
                    let threshold = AdaptiveThreshold {
                        block,
                        offset: offset as f32,
                    };
                    Preprocessor::new(Preprocessing {
                        threshold: Some(threshold),
                        ..Preprocessing::default()
                    })?
                    .process(resized, &mut out)?;
                    Some(count_pins(&out))
                }
            };
            match (run, count) {
                (Some((from, _, c)), Some(n)) if n == c => run = Some((from, offset, c)),
                (previous, next) => {
                    if let Some((from, to, c)) = previous {
                        let miss = c.abs_diff(want as u32);
                        let candidate = (miss, -(to - from + 1), block, from, to, c);
                        if best.is_none_or(|b| (candidate.0, candidate.1) < (b.0, b.1)) {
                            best = Some(candidate);
                        }
                    }
                    run = next.map(|n| (offset, offset, n));
                }
            }
        }
    }
    let (_, _, block, from, to, count) = best.unwrap_or((0, 0, 61, 5, 5, 0));
    let threshold = AdaptiveThreshold {
        block,
        offset: ((from + to) / 2) as f32,
    };
    Ok((threshold, count, (from as f32, to as f32)))
}

/// The pixels of `frame` inside `disc`.
fn disc_pixels<'a>(frame: &'a GrayImage, disc: &'a Disc) -> impl Iterator<Item = usize> + 'a {
    let w = frame.width() as usize;
    (0..frame.as_raw().len()).filter(move |&i| {
        let (x, y) = ((i % w) as f64 + 0.5, (i / w) as f64 + 0.5);
        (x - disc.centre_px.0).hypot(y - disc.centre_px.1) < disc.radius_px
    })
}

fn disc_mean(frame: &GrayImage, disc: &Disc) -> f64 {
    let (sum, n) = disc_pixels(frame, disc).fold((0.0, 0usize), |(s, n), i| {
        (s + f64::from(frame.as_raw()[i]), n + 1)
    });
    sum / n.max(1) as f64
}

fn disc_noise(a: &GrayImage, b: &GrayImage, disc: &Disc) -> f64 {
    let d: Vec<f64> = disc_pixels(a, disc)
        .map(|i| f64::from(a.as_raw()[i]) - f64::from(b.as_raw()[i]))
        .collect();
    let n = d.len().max(1) as f64;
    let mean = d.iter().sum::<f64>() / n;
    let var = d.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n;
    (var / 2.0).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A dark disc of radius 40 at (70, 50) in a 160 × 100 frame, a bright 4-pixel rim round
    /// it, dark outside, and 3 × 3 bright pins on a 10-pixel grid inside.
    fn frame() -> GrayImage {
        GrayImage::from_fn(160, 100, |x, y| {
            let (dx, dy) = (x as f64 + 0.5 - 70.0, y as f64 + 0.5 - 50.0);
            let r = dx.hypot(dy);
            let pin = (x % 10 < 3) && (y % 10 < 3) && r < 37.0;
            image::Luma([match (r < 40.0, r < 44.0) {
                (true, _) if pin => 180,
                (true, _) => 20,
                (false, true) => 210,
                _ => 12,
            }])
        })
    }

    #[test]
    fn the_disc_and_its_pins_are_found_inside_a_bright_rim_on_dark() {
        let f = frame();
        let level = otsu_level(&f);
        assert!((20..180).contains(&level), "{level}");
        let disc = find_disc(&f, level).unwrap();
        assert!((disc.centre_px.0 - 70.0).abs() < 1.0, "{disc:?}");
        assert!((disc.centre_px.1 - 50.0).abs() < 1.0, "{disc:?}");
        assert!((disc.radius_px - 40.0).abs() < 1.5, "{disc:?}");
        let want = (0..160)
            .step_by(10)
            .flat_map(|x| (0..100).step_by(10).map(move |y| (x, y)))
            .filter(|&(x, y)| (x as f64 + 2.0 - 70.0).hypot(y as f64 + 2.0 - 50.0) < 36.0)
            .count();
        let got = raw_pins(&f, level, &disc);
        assert!(got.abs_diff(want) <= 4, "{got} vs {want}");
        let crop = crop_around(&disc, 160, 100).unwrap();
        assert_eq!((crop.x, crop.y, crop.width), (30, 10, 80));
        assert!(
            crop_around(&disc, 100, 100).is_err(),
            "cut by the frame's edge"
        );
    }

    #[test]
    fn a_frame_with_no_enclosed_dark_region_has_no_disc() {
        let flat = GrayImage::from_pixel(50, 40, image::Luma([90]));
        assert_eq!(find_disc(&flat, otsu_level(&flat)), Err(SetupError::NoDisc));
        assert_eq!(
            propose(&[], Resize::default()).unwrap_err(),
            SetupError::NoFrame
        );
    }

    #[test]
    fn the_proposed_threshold_shows_the_raw_frames_pins() {
        let f = frame();
        let resize = Resize {
            width: 80,
            height: 80,
        };
        let p = propose(&[f.clone(), f], resize).unwrap();
        assert_eq!(p.pins_processed as usize, p.pins_in_frame, "{p:?}");
        assert!(p.offset_range.0 <= p.offset_range.1);
        assert_eq!(p.noise_sigma, Some(0.0));
        assert!(p.brightness > 20.0 && p.brightness < 180.0);
    }
}
