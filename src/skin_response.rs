//! The skin's response to a flat press, measured as issue 38 measured a real TacTip: a flat
//! top wider than the skin, centred under the palm, pressed 0 → 5 mm; every frame goes
//! through a scene's preprocessing (crop, resize, adaptive threshold) and is compared with
//! the free frame by SSIM ([`SsimProbe`], the contact detector's measurement). The pins are
//! the white blobs of the processed frames.
//!
//! Frames: processed-frame pixels (column right, row down); lengths in the results are in
//! the skin's disc as the processed frame shows it (its diameter for pin sizes, its radius
//! for pin motion), so that they compare with frames of any resolution.

use anyhow::{Context, Result};
use image::GrayImage;
use tacpalm_core::Pose;
use tacpalm_sensor::blobs::blobs;
use tacpalm_sensor::preprocess::{Crop, Preprocessing, Preprocessor, Resize};
use tacpalm_sensor::ssim::ssim;
use tacpalm_sim::objects::{Family, ObjectSpec, Pose2};
use tacpalm_sim::{SimConfig, World};

use crate::trials::{SsimProbe, trial_world};

/// Width of the flat top pressed on the skin, mm: a cuboid this wide (and 100 mm long) covers
/// the whole 40 mm skin, so only its flat top touches.
pub const FLAT_TOP_WIDTH_MM: f64 = 120.0;

/// The depths a flat press is measured at, mm (the real set's tap range is 0–4 mm).
pub const FLAT_PRESS_DEPTHS_MM: [f64; 6] = [0.0, 1.0, 2.0, 3.0, 4.0, 5.0];

/// Depth the pin motion and growth are measured at, mm (the real set's range: 0 → 4 mm).
pub const MOTION_DEPTH_MM: f64 = 4.0;

/// Depth step the pins are followed in from the free skin to [`MOTION_DEPTH_MM`], mm: small
/// enough that no pin moves half a spacing between two frames.
pub const FOLLOW_STEP_MM: f64 = 0.1;

/// Pins whose free image lies within this fraction of the disc's radius from its centre are
/// "in the contact" of a 4 mm flat press (which covers the skin out to 18 mm of its 20).
pub const CONTACT_FRACTION: f64 = 0.5;

/// A pin's image in a processed frame: a 4-connected white blob (pixels ≥ 128).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PinBlob {
    /// Centroid (column, row), processed-frame pixels (pixel centres at +0.5).
    pub centre_px: (f64, f64),
    /// Area, pixels.
    pub pixels: usize,
}

impl PinBlob {
    /// Diameter of the disc of the blob's area, pixels.
    pub fn diameter_px(&self) -> f64 {
        2.0 * (self.pixels as f64 / std::f64::consts::PI).sqrt()
    }
}

/// The pins of a processed frame: white blobs of 2 pixels up to 1 % of the frame (as
/// `tacpalm_sensor::health::count_pins` counts them) that do not touch the frame's edge.
pub fn pin_blobs(processed: &GrayImage) -> Vec<PinBlob> {
    let max_px = (processed.width() as usize * processed.height() as usize / 100).max(2);
    blobs(processed, |v| v >= 128)
        .into_iter()
        .filter(|b| (2..=max_px).contains(&b.pixels) && !b.touches_edge)
        .map(|b| PinBlob {
            centre_px: b.centroid(),
            pixels: b.pixels,
        })
        .collect()
}

/// Fraction of a processed frame's pixels that are white (≥ 128), 0–1.
pub fn white_fraction(processed: &GrayImage) -> f64 {
    let raw = processed.as_raw();
    let white = raw.iter().filter(|&&v| v >= 128).count();
    white as f64 / raw.len().max(1) as f64
}

/// The skin's disc in the processed frame, pixels.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DiscInFrame {
    /// Centre (column, row), processed-frame pixels.
    pub centre_px: (f64, f64),
    /// Radius, processed-frame pixels.
    pub radius_px: f64,
}

impl DiscInFrame {
    /// Distance of `p` from the disc's centre, in disc radii.
    pub fn radius_of(&self, p: (f64, f64)) -> f64 {
        (p.0 - self.centre_px.0).hypot(p.1 - self.centre_px.1) / self.radius_px
    }
}

/// Where the disc of a raw frame (centre and radius in raw pixels) of `raw_size` pixels lies
/// after `preprocessing`'s crop and resize.
pub fn disc_after_preprocessing(
    centre_px: (f64, f64),
    radius_px: f64,
    raw_size: (u32, u32),
    preprocessing: &Preprocessing,
) -> DiscInFrame {
    let crop = preprocessing.crop.unwrap_or(Crop {
        x: 0,
        y: 0,
        width: raw_size.0,
        height: raw_size.1,
    });
    let Resize { width, height } = preprocessing.resize.unwrap_or(Resize {
        width: crop.width,
        height: crop.height,
    });
    let (sx, sy) = (
        f64::from(width) / f64::from(crop.width.max(1)),
        f64::from(height) / f64::from(crop.height.max(1)),
    );
    DiscInFrame {
        centre_px: (
            (centre_px.0 - f64::from(crop.x)) * sx,
            (centre_px.1 - f64::from(crop.y)) * sy,
        ),
        radius_px: radius_px * (sx * sy).sqrt(),
    }
}

/// Distance from each blob's centre to its nearest neighbour's, pixels (∞ for a lone blob).
pub fn nearest_neighbour_px(blobs: &[PinBlob]) -> Vec<f64> {
    blobs
        .iter()
        .enumerate()
        .map(|(i, a)| {
            let others = blobs.iter().enumerate().filter(|&(j, _)| j != i);
            others
                .map(|(_, b)| (a.centre_px.0 - b.centre_px.0).hypot(a.centre_px.1 - b.centre_px.1))
                .fold(f64::INFINITY, f64::min)
        })
        .collect()
}

/// Pin size and spacing of a free frame, at the centre and at the rim.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PinGeometry {
    /// Mean pin diameter within a quarter of the disc's radius from its centre, in disc
    /// diameters.
    pub diameter_centre: f64,
    /// Mean pin diameter of the outer ring (pins beyond 90 % of the outermost pin's radius),
    /// in disc diameters.
    pub diameter_rim: f64,
    /// Mean of diameter ÷ nearest-neighbour distance of the centre pins.
    pub ratio_centre: f64,
    /// Mean of diameter ÷ nearest-neighbour distance of the outer ring.
    pub ratio_rim: f64,
    /// Pins found (blobs whose centre lies inside the disc).
    pub pins: usize,
}

/// The [`PinGeometry`] of the pins `blobs` of a frame showing `disc`; `None` without pins at
/// the centre or at the rim.
pub fn pin_geometry(blobs: &[PinBlob], disc: &DiscInFrame) -> Option<PinGeometry> {
    // pins lie inside the disc: specks of the bright rim or the corners are not pins
    let blobs: Vec<PinBlob> = blobs
        .iter()
        .copied()
        .filter(|b| disc.radius_of(b.centre_px) < 0.97)
        .collect();
    let blobs = &blobs[..];
    let spacing = nearest_neighbour_px(blobs);
    let radii: Vec<f64> = blobs.iter().map(|b| disc.radius_of(b.centre_px)).collect();
    let outermost = radii.iter().copied().fold(0.0, f64::max);
    let mean_over = |keep: &dyn Fn(f64) -> bool| {
        let (mut n, mut d, mut ratio) = (0usize, 0.0, 0.0);
        for ((b, &r), &s) in blobs.iter().zip(&radii).zip(&spacing) {
            if keep(r) && s.is_finite() {
                n += 1;
                d += b.diameter_px();
                ratio += b.diameter_px() / s;
            }
        }
        (n > 0).then(|| (d / n as f64 / (2.0 * disc.radius_px), ratio / n as f64))
    };
    let (diameter_centre, ratio_centre) = mean_over(&|r| r < 0.25)?;
    let (diameter_rim, ratio_rim) = mean_over(&|r| r >= 0.9 * outermost)?;
    Some(PinGeometry {
        diameter_centre,
        diameter_rim,
        ratio_centre,
        ratio_rim,
        pins: blobs.len(),
    })
}

/// How the pins moved and grew from the free frame to a pressed one.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PinMotion {
    /// Mean outward (radial, from the disc's centre) displacement of the matched pins, in disc
    /// radii.
    pub outward_mean: f64,
    /// Largest outward displacement of a matched pin, in disc radii.
    pub outward_max: f64,
    /// Mean relative growth of the diameter of the matched pins in the contact (free image
    /// within [`CONTACT_FRACTION`] of the disc's radius): 0.04 = 4 %.
    pub growth_in_contact: f64,
    /// Pins followed from the free frame to the pressed one ([`follow_pins`]).
    pub matched: usize,
}

/// The blob of `among` nearest `p`, and its distance, pixels.
fn nearest(p: (f64, f64), among: &[PinBlob]) -> Option<(usize, f64)> {
    among
        .iter()
        .enumerate()
        .map(|(i, b)| (i, (p.0 - b.centre_px.0).hypot(p.1 - b.centre_px.1)))
        .min_by(|a, b| a.1.total_cmp(&b.1))
}

/// Follows the pins of the free frame `free` through the frames `steps` (each a few tenths of
/// a millimetre deeper than the one before): a pin moves to the blob nearest it that has it as
/// its nearest pin, less than half the pin's free nearest-neighbour distance away, and is lost
/// otherwise. Returns each pin followed to the last frame: (free blob, last blob).
pub fn follow_pins(free: &[PinBlob], steps: &[Vec<PinBlob>]) -> Vec<(PinBlob, PinBlob)> {
    let spacing = nearest_neighbour_px(free);
    let mut at: Vec<Option<PinBlob>> = free.iter().copied().map(Some).collect();
    for frame in steps {
        let now: Vec<PinBlob> = at.iter().flatten().copied().collect();
        let owner: Vec<usize> = (0..at.len()).filter(|&i| at[i].is_some()).collect();
        at = at
            .iter()
            .enumerate()
            .map(|(i, pin)| {
                let p = (*pin)?;
                let (j, dist) = nearest(p.centre_px, frame)?;
                let (k, _) = nearest(frame[j].centre_px, &now)?;
                (owner[k] == i && dist < 0.5 * spacing[i]).then_some(frame[j])
            })
            .collect();
    }
    free.iter()
        .zip(at)
        .filter_map(|(a, b)| Some((*a, b?)))
        .collect()
}

/// The [`PinMotion`] of pins followed from the free frame (`.0`) to a pressed one (`.1`);
/// `None` when no pin in the contact was followed.
pub fn pin_motion(followed: &[(PinBlob, PinBlob)], disc: &DiscInFrame) -> Option<PinMotion> {
    let (mut outward, mut outward_max) = (0.0, f64::NEG_INFINITY);
    let (mut growth, mut in_contact) = (0.0, 0usize);
    for (a, b) in followed {
        let (rx, ry) = (
            a.centre_px.0 - disc.centre_px.0,
            a.centre_px.1 - disc.centre_px.1,
        );
        let r = rx.hypot(ry);
        let radial = if r > 1e-9 {
            ((b.centre_px.0 - a.centre_px.0) * rx + (b.centre_px.1 - a.centre_px.1) * ry) / r
        } else {
            0.0
        } / disc.radius_px;
        outward += radial;
        outward_max = outward_max.max(radial);
        if r / disc.radius_px < CONTACT_FRACTION {
            in_contact += 1;
            growth += b.diameter_px() / a.diameter_px() - 1.0;
        }
    }
    (in_contact > 0).then(|| PinMotion {
        outward_mean: outward / followed.len() as f64,
        outward_max,
        growth_in_contact: growth / in_contact as f64,
        matched: followed.len(),
    })
}

/// Least-squares slope of `ssim` against `depths_mm` (1/mm; negative when SSIM falls), over
/// the points whose depth lies in `[from_mm, to_mm]`.
pub fn ssim_slope_per_mm(depths_mm: &[f64], ssim: &[f64], from_mm: f64, to_mm: f64) -> f64 {
    let points: Vec<(f64, f64)> = depths_mm
        .iter()
        .zip(ssim)
        .filter(|(d, _)| (from_mm..=to_mm).contains(*d))
        .map(|(&d, &s)| (d, s))
        .collect();
    let n = points.len() as f64;
    let (mx, my) = points
        .iter()
        .fold((0.0, 0.0), |(x, y), p| (x + p.0 / n, y + p.1 / n));
    let (sxy, sxx) = points.iter().fold((0.0, 0.0), |(xy, xx), p| {
        (xy + (p.0 - mx) * (p.1 - my), xx + (p.0 - mx).powi(2))
    });
    sxy / sxx
}

/// What a flat press shows through a scene's preprocessing.
#[derive(Debug, Clone, PartialEq)]
pub struct FlatPressResponse {
    /// The depths pressed, mm.
    pub depths_mm: Vec<f64>,
    /// SSIM of each depth's processed frame to the free one's.
    pub ssim: Vec<f64>,
    /// White fraction of the processed free frame, 0–1.
    pub white_fraction: f64,
    /// Pin size and spacing of the free frame.
    pub geometry: PinGeometry,
    /// Pin motion and growth from the free frame to [`MOTION_DEPTH_MM`].
    pub motion: PinMotion,
}

/// Presses a flat top ([`FLAT_TOP_WIDTH_MM`] wide, centred under the palm) on the skin of
/// `sim` at each of `depths_mm` (mm, each in [0, 5]) and measures the frames through
/// `preprocessing`; the free frame is taken 5 mm above first touch. All frames at time 0, so
/// the lighting drift is the same in every one.
pub fn flat_press_response(
    sim: &SimConfig,
    preprocessing: &Preprocessing,
    depths_mm: &[f64],
) -> Result<FlatPressResponse> {
    let (mut world, mut probe, free_pose) = free_flat_top(sim, preprocessing)?;
    let palm = sim.arm_start;
    let at_depth = |world: &mut World, depth: f64| palm_at_depth(world, &palm, depth);
    let ssim = depths_mm
        .iter()
        .map(|&d| {
            let pose = at_depth(&mut world, d)?;
            probe.measure(&mut world, &pose, 0.0)
        })
        .collect::<Result<Vec<f64>>>()?;
    let mut pre = Preprocessor::new(preprocessing.clone())?;
    let processed = |world: &mut World, pose: &Pose, pre: &mut Preprocessor| -> Result<GrayImage> {
        let (mut raw, mut out) = (GrayImage::new(1, 1), GrayImage::new(1, 1));
        world.render(pose, 0.0, &mut raw);
        pre.process(&raw, &mut out)?;
        Ok(out)
    };
    let free = processed(&mut world, &free_pose, &mut pre)?;
    let steps = (MOTION_DEPTH_MM / FOLLOW_STEP_MM).round() as usize;
    let frames = (0..=steps)
        .map(|k| {
            let pose = at_depth(&mut world, k as f64 * FOLLOW_STEP_MM)?;
            Ok(pin_blobs(&processed(&mut world, &pose, &mut pre)?))
        })
        .collect::<Result<Vec<_>>>()?;
    let disc = disc_of(&world, preprocessing);
    let free_pins = pin_blobs(&free);
    let followed = follow_pins(&free_pins, &frames);
    Ok(FlatPressResponse {
        depths_mm: depths_mm.to_vec(),
        ssim,
        white_fraction: white_fraction(&free),
        geometry: pin_geometry(&free_pins, &disc).context("no pins at the centre or the rim")?,
        motion: pin_motion(&followed, &disc).context("no pin of the contact could be followed")?,
    })
}

/// The free skin's SSIM to its own mirror images through `preprocessing`: mirrored about the
/// processed frame's vertical axis (columns reversed), about its horizontal axis (rows
/// reversed), and turned half a turn — the three images the mirror-averaged estimate uses.
/// The frame is the palm at `sim`'s start pose with nothing under it, at time 0.
pub fn free_mirror_ssim(sim: &SimConfig, preprocessing: &Preprocessing) -> Result<[f64; 3]> {
    let free = free_frame(sim, preprocessing, 0.0)?;
    let mirrored = [
        image::imageops::flip_horizontal(&free),
        image::imageops::flip_vertical(&free),
        image::imageops::rotate180(&free),
    ];
    let mut out = [0.0; 3];
    for (o, m) in out.iter_mut().zip(&mirrored) {
        *o = ssim(&free, m)?;
    }
    Ok(out)
}

/// The free skin's SSIM at `time_s` s into the session to the free skin at its start,
/// through `preprocessing`: how far the sensor's creep (and lighting drift) move the frame
/// by themselves.
pub fn free_drift_ssim(sim: &SimConfig, preprocessing: &Preprocessing, time_s: f64) -> Result<f64> {
    let start = free_frame(sim, preprocessing, 0.0)?;
    let later = free_frame(sim, preprocessing, time_s)?;
    Ok(ssim(&start, &later)?)
}

/// The processed frame of `sim`'s sensor with nothing under the palm at `time_s`.
fn free_frame(sim: &SimConfig, preprocessing: &Preprocessing, time_s: f64) -> Result<GrayImage> {
    let mut world = World::for_sensor(sim.table_z_mm, None, sim.sensor(), sim.seed)?;
    let (mut raw, mut out) = (GrayImage::new(1, 1), GrayImage::new(1, 1));
    world.render(&sim.arm_start, time_s, &mut raw);
    Preprocessor::new(preprocessing.clone())?.process(&raw, &mut out)?;
    Ok(out)
}

/// `sim`'s world with a flat top ([`FLAT_TOP_WIDTH_MM`] wide) centred under its start pose,
/// a probe through `preprocessing` whose reference is the free frame 5 mm above first touch
/// at time 0, and that free palm pose.
pub(crate) fn free_flat_top(
    sim: &SimConfig,
    preprocessing: &Preprocessing,
) -> Result<(World, SsimProbe, Pose)> {
    let mut world = flat_top_world(sim)?;
    let mut probe = SsimProbe::new(preprocessing.clone())?;
    let free = palm_at_depth(&mut world, &sim.arm_start, -5.0)?;
    probe.take_reference(&mut world, &free, 0.0)?;
    Ok((world, probe, free))
}

/// `sim`'s world with a flat top ([`FLAT_TOP_WIDTH_MM`] wide) centred under its start pose.
fn flat_top_world(sim: &SimConfig) -> Result<World> {
    let spec = ObjectSpec::new(Family::Cuboid, FLAT_TOP_WIDTH_MM)?;
    // an edge's feature X is its distance from the palm centre: half the width centres it
    let feature = Pose2 {
        x: FLAT_TOP_WIDTH_MM / 2.0,
        y: 0.0,
        yaw_deg: 0.0,
    };
    Ok(trial_world(sim, spec, &sim.arm_start, feature, sim.seed)?.0)
}

/// The palm `palm` moved in z to `depth` mm past first touch of `world`'s object (negative:
/// above it).
pub(crate) fn palm_at_depth(world: &mut World, palm: &Pose, depth: f64) -> Result<Pose> {
    let z = world
        .palm_z_for_depth(palm, depth)
        .context("the flat top is not under the palm")?;
    Ok(Pose { z, ..*palm })
}

/// The skin's disc of `world`'s camera (with its sensor's lens offset) in the processed
/// frame.
fn disc_of(world: &World, preprocessing: &Preprocessing) -> DiscInFrame {
    let c = world.renderer().camera();
    let centre = (
        f64::from(c.width) / 2.0 + c.centre_offset_px[0],
        f64::from(c.height) / 2.0 + c.centre_offset_px[1],
    );
    let radius = world.renderer().disc_radius_px();
    disc_after_preprocessing(centre, radius, (c.width, c.height), preprocessing)
}

impl std::fmt::Display for FlatPressResponse {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "SSIM to the free skin by depth:")?;
        for (d, s) in self.depths_mm.iter().zip(&self.ssim) {
            write!(f, " {d:.0} mm {s:.3};")?;
        }
        let slope = ssim_slope_per_mm(&self.depths_mm, &self.ssim, 1.0, 5.0);
        writeln!(f, " slope 1–5 mm {slope:.3}/mm")?;
        let (g, m) = (&self.geometry, &self.motion);
        writeln!(
            f,
            "white fraction {:.3}; pins {}; diameter centre {:.4} rim {:.4} disc diameters; \
             diameter/spacing centre {:.2} rim {:.2}",
            self.white_fraction,
            g.pins,
            g.diameter_centre,
            g.diameter_rim,
            g.ratio_centre,
            g.ratio_rim
        )?;
        write!(
            f,
            "0→{MOTION_DEPTH_MM} mm: outward mean {:.4} max {:.4} disc radii; growth in contact \
             {:+.1} %; {} pins matched",
            m.outward_mean,
            m.outward_max,
            100.0 * m.growth_in_contact,
            m.matched
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A black `w × w` frame with white squares of side `side` at `centres`.
    fn frame(w: u32, side: u32, centres: &[(u32, u32)]) -> GrayImage {
        let mut img = GrayImage::new(w, w);
        for &(cx, cy) in centres {
            for y in cy..cy + side {
                for x in cx..cx + side {
                    img.put_pixel(x, y, image::Luma([255]));
                }
            }
        }
        img
    }

    #[test]
    fn blobs_are_found_with_their_centroid_and_area_and_edge_blobs_are_not_pins() {
        let img = frame(64, 3, &[(10, 10), (30, 20), (0, 40)]);
        let blobs = pin_blobs(&img);
        assert_eq!(blobs.len(), 2, "{blobs:?}");
        assert_eq!(blobs[0].pixels, 9);
        assert_eq!(blobs[0].centre_px, (11.5, 11.5));
        assert_eq!(blobs[1].centre_px, (31.5, 21.5));
        assert!((blobs[0].diameter_px() - 2.0 * (9.0 / std::f64::consts::PI).sqrt()).abs() < 1e-12);
        assert!((white_fraction(&img) - 27.0 / 4096.0).abs() < 1e-12);
    }

    #[test]
    fn the_disc_follows_the_crop_and_the_resize() {
        let pre = Preprocessing::bristol(Some(Crop {
            x: 49,
            y: 9,
            width: 222,
            height: 222,
        }));
        let d = disc_after_preprocessing((160.0, 120.0), 111.0, (320, 240), &pre);
        assert!((d.centre_px.0 - 111.0 * 128.0 / 222.0).abs() < 1e-9);
        assert!((d.centre_px.1 - 111.0 * 128.0 / 222.0).abs() < 1e-9);
        assert!((d.radius_px - 64.0).abs() < 1e-9);
        let none = disc_after_preprocessing((10.0, 20.0), 5.0, (40, 40), &Preprocessing::default());
        assert_eq!((none.centre_px, none.radius_px), ((10.0, 20.0), 5.0));
    }

    #[test]
    fn geometry_is_size_over_spacing_at_the_centre_and_the_rim() {
        // a 3-pixel pin at the centre, four around it 10 px away, four at the rim with 5-pixel
        // pins 40 px out (10 px apart from their neighbour)
        let c = 48;
        let mut centres = vec![(c - 1, c - 1)];
        centres.extend([
            (c + 9, c - 1),
            (c - 11, c - 1),
            (c - 1, c + 9),
            (c - 1, c - 11),
        ]);
        let img = frame(100, 3, &centres);
        let rim = frame(
            100,
            5,
            &[
                (c + 38, c - 2),
                (c + 38, c + 8),
                (c - 42, c - 2),
                (c - 42, c + 8),
            ],
        );
        let img = GrayImage::from_fn(100, 100, |x, y| {
            image::Luma([img[(x, y)][0].max(rim[(x, y)][0])])
        });
        let disc = DiscInFrame {
            centre_px: (48.5, 48.5),
            radius_px: 45.0,
        };
        let g = pin_geometry(&pin_blobs(&img), &disc).expect("pins at the centre and rim");
        let d3 = 2.0 * (9.0 / std::f64::consts::PI).sqrt();
        let d5 = 2.0 * (25.0 / std::f64::consts::PI).sqrt();
        assert!((g.diameter_centre - d3 / 90.0).abs() < 1e-9, "{g:?}");
        assert!((g.ratio_centre - d3 / 10.0).abs() < 1e-9, "{g:?}");
        assert!((g.diameter_rim - d5 / 90.0).abs() < 1e-9, "{g:?}");
        assert!((g.ratio_rim - d5 / 10.0).abs() < 1e-9, "{g:?}");
        assert_eq!(g.pins, 9);
    }

    #[test]
    fn pins_moving_out_and_growing_are_measured_in_disc_radii() {
        let disc = DiscInFrame {
            centre_px: (50.0, 50.0),
            radius_px: 40.0,
        };
        let blob = |x: f64, y: f64, pixels: usize| PinBlob {
            centre_px: (x, y),
            pixels,
        };
        let free = [
            blob(50.0, 50.0, 16),
            blob(60.0, 50.0, 16),
            blob(50.0, 30.0, 16),
        ];
        // the centre pin stays, the one at +x moves 1 px out, the one 20 px up 2 px out;
        // a stray pressed blob far away matches nothing
        let pressed = [
            blob(50.0, 50.0, 25),
            blob(61.0, 50.0, 25),
            blob(50.0, 28.0, 16),
            blob(90.0, 90.0, 4),
        ];
        let followed = follow_pins(&free, &[pressed.to_vec()]);
        let m = pin_motion(&followed, &disc).expect("pins in the contact");
        assert_eq!(m.matched, 3);
        assert!((m.outward_mean - 1.0 / 40.0).abs() < 1e-12, "{m:?}");
        assert!((m.outward_max - 2.0 / 40.0).abs() < 1e-12, "{m:?}");
        // in the contact (within half the radius, 20 px): the first two, each 25 % wider
        assert!((m.growth_in_contact - 0.25).abs() < 1e-12, "{m:?}");
        // a pin that jumps more than half a spacing in one step is lost, one that moves there
        // in small steps is followed
        let jumped = [blob(44.0, 50.0, 16)];
        assert!(follow_pins(&free[..2], &[jumped.to_vec()]).is_empty());
        let steps: Vec<Vec<PinBlob>> = (1..=3)
            .map(|k| vec![blob(50.0 - 2.0 * k as f64, 50.0, 16), blob(60.0, 50.0, 16)])
            .collect();
        let walked = follow_pins(&free[..2], &steps);
        assert_eq!(walked.len(), 2);
        assert_eq!(walked[0].1.centre_px, (44.0, 50.0));
    }

    #[test]
    fn slope_is_least_squares_over_the_range() {
        let d = [0.0, 1.0, 2.0, 3.0, 4.0, 5.0];
        let s = [1.0, 0.9, 0.8, 0.7, 0.6, 0.5];
        assert!((ssim_slope_per_mm(&d, &s, 1.0, 5.0) + 0.1).abs() < 1e-12);
        let bent = [1.0, 0.5, 0.8, 0.7, 0.6, 0.5];
        assert!((ssim_slope_per_mm(&d, &bent, 2.0, 5.0) + 0.1).abs() < 1e-12);
    }
}
