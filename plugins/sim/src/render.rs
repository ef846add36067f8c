//! The TacTip image renderer: pins seen through a wide-angle lens from inside the palm.
//!
//! Camera model: a fisheye (equidistant: image radius = f·θ) on the palm axis, looking at the
//! inside of the skin. Each pin tip is drawn as a Gaussian blob whose size follows its angular
//! size and whose brightness follows vignetting and the tilt of the skin under it; inside the
//! skin's disc the background is dark, outside it the LED ring and housing are bright. Then a
//! slow global lighting drift and per-pixel sensor noise are applied and the frame is quantised
//! to 8 bits. Levels default to those measured on published TacTip frames (background ≈ 26,
//! pin peaks ≈ 153, surround ≈ 147, noise ≈ 1 grey level).
//!
//! Image axes: column = palm +x, row = palm +y, centre of the image on the palm axis.

use std::sync::{Arc, Mutex};

use image::GrayImage;
use serde::{Deserialize, Serialize};

use crate::check::{self, BadSetting};
use crate::instance::{Creep, DrawnSensor, Lighting, SensorInstance};
use crate::noise::quantise;
use crate::pin_profile::{PinProfile, disc_level, disc_reach_px};
use crate::rng::SimRng;
use crate::skin::{IndentationField, SkinModel};

/// Largest frame side the synthetic camera renders, pixels: a 4096 × 4096 frame's canvas,
/// background and image take about 150 MB, and 4096 is more than any TacTip camera's side.
pub const MAX_SIDE_PX: u32 = 4096;

/// The palm camera and its lighting. Everything is configurable from the scene file.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CameraModel {
    /// Frame width, pixels; in [16, [`MAX_SIDE_PX`]].
    pub width: u32,
    /// Frame height, pixels; in [16, [`MAX_SIDE_PX`]].
    pub height: u32,
    /// Fisheye focal length, pixels per radian (equidistant projection); in (0, 100 000].
    pub focal_px_per_rad: f64,
    /// Distance from the lens to the skin apex along the palm axis, mm; more than the skin's
    /// thickness (the camera sits behind the skin), at most 500.
    pub camera_height_mm: f64,
    /// Grey level between pins at the centre of the disc; in [0, 255].
    pub background: f64,
    /// Grey level at the centre of an untilted pin in the middle of the disc; in [0, 255].
    pub pin_peak: f64,
    /// Grey level outside the skin's disc (LED ring, housing); in [0, 255].
    pub surround: f64,
    /// Fraction of brightness lost at the rim of the disc (quadratic in view angle); in
    /// [0, 1].
    pub vignetting: f64,
    /// Standard deviation of per-pixel temporal noise, grey levels; in [0, 255].
    pub noise_sigma: f64,
    /// Relative amplitude of the slow lighting drift (0.03 = ±3 %); in [0, 1].
    pub drift_amplitude: f64,
    /// Period of the lighting drift, s; in (0, 1 000 000].
    pub drift_period_s: f64,
    /// Where the lens axis meets the frame, from the frame's centre, pixels (column, row):
    /// a real camera is never mounted exactly on centre; each within a quarter of its side.
    pub centre_offset_px: [f64; 2],
    /// Width of a bright ring just outside the skin's disc (the lit edge of the skin's
    /// mount, as a real TacTip frame shows), pixels; 0: none. In [0, 1000].
    pub rim_width_px: f64,
    /// Grey level of that ring; in [0, 255].
    pub rim: f64,
    /// The grey-level profile of a pin's image: `Gaussian` (the default) or
    /// `Disc(edge_px: …)`, a flat disc of the pin's image size with a blurred edge.
    pub pin_profile: PinProfile,
}

impl Default for CameraModel {
    fn default() -> Self {
        Self {
            width: 320,
            height: 240,
            focal_px_per_rad: 140.0,
            camera_height_mm: 28.0,
            background: 26.0,
            pin_peak: 153.0,
            surround: 147.0,
            vignetting: 0.3,
            noise_sigma: 1.0,
            drift_amplitude: 0.03,
            drift_period_s: 20.0,
            centre_offset_px: [0.0, 0.0],
            rim_width_px: 0.0,
            rim: 147.0,
            pin_profile: PinProfile::Gaussian,
        }
    }
}

impl CameraModel {
    /// Checks every setting is finite and within the range on its field, and that the camera
    /// sits behind `skin`; the error names the field (`focal_px_per_rad`).
    pub fn validate(&self, skin: &SkinModel) -> Result<(), BadSetting> {
        check::count("width", self.width, 16, MAX_SIDE_PX, "pixels")?;
        check::count("height", self.height, 16, MAX_SIDE_PX, "pixels")?;
        check::above(
            "focal_px_per_rad",
            self.focal_px_per_rad,
            0.0,
            1e5,
            "pixels/radian",
        )?;
        check::above(
            "camera_height_mm",
            self.camera_height_mm,
            skin.thickness_mm,
            500.0,
            "mm (behind the skin: more than its thickness_mm)",
        )?;
        for (field, level) in [
            ("background", self.background),
            ("pin_peak", self.pin_peak),
            ("surround", self.surround),
            ("noise_sigma", self.noise_sigma),
        ] {
            check::closed(field, level, 0.0, 255.0, "grey levels")?;
        }
        check::closed("vignetting", self.vignetting, 0.0, 1.0, "")?;
        check::closed("rim", self.rim, 0.0, 255.0, "grey levels")?;
        check::closed("rim_width_px", self.rim_width_px, 0.0, 1000.0, "pixels")?;
        let [dx, dy] = self.centre_offset_px;
        check::closed(
            "centre_offset_px[0]",
            dx,
            -f64::from(self.width) / 4.0,
            f64::from(self.width) / 4.0,
            "pixels (a quarter of the width)",
        )?;
        check::closed(
            "centre_offset_px[1]",
            dy,
            -f64::from(self.height) / 4.0,
            f64::from(self.height) / 4.0,
            "pixels (a quarter of the height)",
        )?;
        self.pin_profile.validate()?;
        check::closed("drift_amplitude", self.drift_amplitude, 0.0, 1.0, "")?;
        check::above("drift_period_s", self.drift_period_s, 0.0, 1e6, "s")
    }

    /// The default camera at another resolution, the lens scaled so the skin fills the frame
    /// alike (focal length proportional to the shorter side).
    pub fn with_resolution(width: u32, height: u32) -> Self {
        let base = Self::default();
        let scale = width.min(height) as f64 / base.width.min(base.height) as f64;
        Self {
            width,
            height,
            focal_px_per_rad: base.focal_px_per_rad * scale,
            ..base
        }
    }
}

/// What can be wrong with a camera model.
#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    /// A camera or skin setting out of its range (its path: `camera.width`, `skin.grid_mm`).
    #[error(transparent)]
    BadSetting(#[from] BadSetting),
}

/// Renders palm frames; holds the precomputed background and scratch so that a frame costs no
/// allocation.
#[derive(Debug, Clone)]
pub struct Renderer {
    camera: CameraModel,
    skin: SkinModel,
    /// The pins as this physical sensor has them (its lens offset is in
    /// `camera.centre_offset_px`).
    pins: Vec<PinTip>,
    /// This sensor's uneven lighting.
    lighting: Lighting,
    /// This sensor's creep over a session.
    creep: Creep,
    /// The frame without pins (dark disc, soft rim, bright surround), shared by every renderer
    /// of the same camera and disc ([`shared_background`]).
    base: Arc<[f32]>,
    canvas: Vec<f32>,
    /// The [`IndentationField::version`] and the creep step whose pins `canvas` holds, if any.
    canvas_for: Option<(u64, i64)>,
    /// The index ranges of `canvas` the pins drew on; everywhere else it equals `base`.
    drawn: Vec<std::ops::Range<usize>>,
    rng: SimRng,
    drift_phase: f64,
    disc_radius_px: f64,
    /// How far into its session the sensor was at time 0, s (for the creep).
    session_start_s: f64,
}

/// One pin tip as this sensor has it.
#[derive(Debug, Clone, Copy, PartialEq)]
struct PinTip {
    /// Undeformed position, palm frame, mm.
    at: [f64; 2],
    /// Diameter over the nominal one.
    scale: f64,
}

impl Renderer {
    /// A renderer for the nominal sensor of this camera and skin; all randomness (noise,
    /// drift phase) from `seed`.
    pub fn new(camera: CameraModel, skin: SkinModel, seed: u64) -> Result<Self, RenderError> {
        Self::for_sensor(camera, skin, None, seed)
    }

    /// A renderer for the physical sensor `instance` draws from this camera and skin (the
    /// nominal one for `None`); the noise and drift phase from `seed`.
    pub fn for_sensor(
        mut camera: CameraModel,
        skin: SkinModel,
        instance: Option<&SensorInstance>,
        seed: u64,
    ) -> Result<Self, RenderError> {
        skin.validate().map_err(|e| e.within("skin"))?;
        camera.validate(&skin).map_err(|e| e.within("camera"))?;
        let layout = skin.pin_layout();
        let DrawnSensor {
            pins: departures,
            lens_offset_px,
            lighting,
            creep,
        } = match instance {
            Some(i) => {
                i.validate().map_err(|e| e.within("instance"))?;
                i.draw(layout.len())
            }
            None => DrawnSensor::nominal(layout.len()),
        };
        for (axis, side) in [(0, camera.width), (1, camera.height)] {
            let quarter = f64::from(side) / 4.0;
            let moved = camera.centre_offset_px[axis] + lens_offset_px[axis];
            camera.centre_offset_px[axis] = moved.clamp(-quarter, quarter);
        }
        let pins = layout
            .iter()
            .zip(&departures)
            .map(|(p, d)| PinTip {
                at: [p[0] + d.offset_mm[0], p[1] + d.offset_mm[1]],
                scale: d.scale,
            })
            .collect();
        let mut rng = SimRng::new(seed);
        let drift_phase = rng.uniform(0.0, std::f64::consts::TAU);
        let mut r = Self {
            camera,
            skin,
            pins,
            lighting,
            creep,
            base: Arc::from([]),
            canvas: vec![0.0; (camera.width * camera.height) as usize],
            canvas_for: None,
            drawn: Vec::new(),
            rng,
            drift_phase,
            disc_radius_px: 0.0,
            session_start_s: 0.0,
        };
        r.disc_radius_px =
            r.view_angle(skin.radius_mm(), skin.sag(skin.radius_mm())) * camera.focal_px_per_rad;
        let base = shared_background(&camera, r.disc_radius_px, lighting.gradient, || {
            r.background()
        });
        r.base = base;
        Ok(r)
    }

    /// Restarts the noise and drift from `seed`, as if the renderer were new.
    pub fn reseed(&mut self, seed: u64) {
        self.rng = SimRng::new(seed);
        self.drift_phase = self.rng.uniform(0.0, std::f64::consts::TAU);
    }

    /// Starts time 0 of [`Renderer::render`] `session_s` s into the sensor's session: a drawn
    /// sensor's pins have crept that far (the lighting drift still runs from time 0).
    pub fn start_session_at(&mut self, session_s: f64) {
        self.session_start_s = session_s;
    }

    /// Wears the skin: `fraction` of the pins (0–1, which ones drawn from `seed`) lose their
    /// white tips and no longer show in the image.
    pub fn lose_pins(&mut self, fraction: f64, seed: u64) {
        let mut rng = SimRng::new(seed ^ 0x9e37_79b9_7f4a_7c15);
        self.pins.retain(|_| rng.unit() >= fraction);
        self.canvas_for = None;
    }

    /// The camera model in use.
    pub fn camera(&self) -> &CameraModel {
        &self.camera
    }

    /// Radius of the skin's disc in the image, pixels.
    pub fn disc_radius_px(&self) -> f64 {
        self.disc_radius_px
    }

    /// Renders the frame for the skin deflection `field` at time `time_s` (s) into `out`
    /// (resized to the camera's resolution if needed).
    pub fn render(&mut self, field: &IndentationField, time_s: f64, out: &mut GrayImage) {
        let (w, h) = (self.camera.width, self.camera.height);
        if out.dimensions() != (w, h) {
            *out = GrayImage::new(w, h);
        }
        // The pins only move when the field or the creep does; noise and drift are new
        // every frame.
        let creep = self.creep.step_at(self.session_start_s + time_s);
        let drawn_for = (field.version(), creep);
        if self.canvas_for != Some(drawn_for) {
            self.clear_pins();
            let radius = self.skin.radius_mm();
            for p in 0..self.pins.len() {
                let PinTip { at, scale } = self.pins[p];
                let [cx, cy] = self.creep.offset_mm(drawn_for.1, at, radius);
                let (x, y) = (at[0] + cx, at[1] + cy);
                let (defl, gx, gy) = field.sample(x, y);
                self.splat_pin(x, y, scale, defl, gx, gy);
            }
            self.canvas_for = Some(drawn_for);
        }
        let gain = 1.0
            + self.camera.drift_amplitude
                * (std::f64::consts::TAU * time_s / self.camera.drift_period_s.max(1e-3)
                    + self.drift_phase)
                    .sin();
        let pixels = (w * h) as usize;
        quantise(
            &self.canvas,
            gain as f32,
            self.camera.noise_sigma as f32,
            &mut self.rng,
            &mut out.as_mut()[..pixels],
        );
    }

    /// Puts the background back under the pins drawn last (the whole canvas when it holds no
    /// known frame); a frame's pins cover a few percent of it.
    fn clear_pins(&mut self) {
        if self.canvas_for.is_none() {
            self.canvas.copy_from_slice(&self.base);
        } else {
            for span in &self.drawn {
                // a stamp's row is short: copy a fixed `STAMP_LANES` values from its start
                // where they fit (the values past the span are the background already), not a
                // library copy per row
                let lanes = span.start..span.start + STAMP_LANES;
                let fixed = self.canvas.get_mut(lanes.clone()).zip(self.base.get(lanes));
                match fixed {
                    Some((to, from)) if span.len() <= STAMP_LANES => {
                        let to: &mut [f32; STAMP_LANES] = to.try_into().expect("the lanes");
                        let from: &[f32; STAMP_LANES] = from.try_into().expect("the lanes");
                        *to = *from;
                    }
                    _ => self.canvas[span.clone()].copy_from_slice(&self.base[span.clone()]),
                }
            }
        }
        self.drawn.clear();
    }

    /// View angle from the lens axis to a point `rho` mm off-axis at `rise` mm above the apex
    /// plane (towards the camera), for the pin tips' depth behind the surface.
    fn view_angle(&self, rho: f64, rise: f64) -> f64 {
        let depth = self.camera.camera_height_mm - rise - self.skin.pin_depth_mm;
        rho.atan2(depth.max(1e-3))
    }

    fn vignette(&self, theta: f64, theta_rim: f64) -> f64 {
        1.0 - self.camera.vignetting * (theta / theta_rim).powi(2).min(1.5)
    }

    /// Where the lens axis meets the frame, pixels (column, row).
    fn centre(&self) -> (f64, f64) {
        let c = &self.camera;
        let [dx, dy] = c.centre_offset_px;
        (c.width as f64 / 2.0 + dx, c.height as f64 / 2.0 + dy)
    }

    fn background(&self) -> Vec<f32> {
        let c = &self.camera;
        let (cx, cy) = self.centre();
        let theta_rim = self.disc_radius_px / c.focal_px_per_rad;
        let mut base = Vec::with_capacity((c.width * c.height) as usize);
        for row in 0..c.height {
            for col in 0..c.width {
                let (dx, dy) = (col as f64 + 0.5 - cx, row as f64 + 0.5 - cy);
                let r = dx.hypot(dy);
                let theta = r / c.focal_px_per_rad;
                let disc = self.disc_radius_px.max(1e-9);
                let lit = self.lighting.gain(dx / disc, dy / disc);
                let inside = c.background * self.vignette(theta, theta_rim) * lit;
                // A 3-pixel soft rim between the dark disc and the bright surround.
                let t = ((r - self.disc_radius_px) / 3.0 + 0.5).clamp(0.0, 1.0);
                let t = t * t * (3.0 - 2.0 * t);
                let outside = match c.rim_width_px > 0.0 && r - self.disc_radius_px < c.rim_width_px
                {
                    true => c.rim,
                    false => c.surround,
                };
                base.push((inside * (1.0 - t) + outside * t) as f32);
            }
        }
        base
    }

    /// Adds the pin whose undeformed tip is at (`x`, `y`) (palm frame, mm; its diameter
    /// `scale` times the nominal one) to the canvas, for the skin deflected there by `defl` mm
    /// with slope (`gx`, `gy`).
    fn splat_pin(&mut self, x: f64, y: f64, scale: f64, defl: f64, gx: f64, gy: f64) {
        let c = self.camera;
        let lever = self.skin.pin_lever_mm;
        let (tx, ty) = (x - lever * gx, y - lever * gy);
        let rise = self.skin.sag(x.hypot(y)) + defl;
        let rho = tx.hypot(ty);
        let theta = self.view_angle(rho, rise);
        let r_img = c.focal_px_per_rad * theta;
        let (ux, uy) = if rho > 1e-9 {
            (tx / rho, ty / rho)
        } else {
            (0.0, 0.0)
        };
        let (cx, cy) = self.centre();
        let (px, py) = (cx + r_img * ux, cy + r_img * uy);
        let depth = c.camera_height_mm - rise - self.skin.pin_depth_mm;
        let dist = rho.hypot(depth);
        let size_px = c.focal_px_per_rad * self.skin.pin_diameter_at(x.hypot(y)) * scale / dist;
        let sigma = (size_px / 3.0).max(0.4);
        let theta_rim = self.disc_radius_px / c.focal_px_per_rad;
        let tilt = 1.0 / (1.0 + gx * gx + gy * gy).sqrt();
        let disc = self.disc_radius_px.max(1e-9);
        let lit = self.lighting.gain(r_img * ux / disc, r_img * uy / disc);
        let amp = (c.pin_peak - c.background) * self.vignette(theta, theta_rim) * tilt * lit;
        // A pin the camera cannot place (a lens of infinite focal length, a NaN level) or one
        // far off the frame draws nothing; the bounds keep the integer arithmetic below in
        // range whatever the settings (a validated camera never comes near them).
        let far = MAX_STAMP as f64 + f64::from(c.width.max(c.height));
        let placed = |v: f64| v.is_finite() && v.abs() <= far;
        if !(placed(px) && placed(py) && sigma.is_finite() && amp.is_finite()) {
            return;
        }
        if let PinProfile::Disc { edge_px } = c.pin_profile {
            self.stamp_disc(px, py, size_px / 2.0, edge_px, amp);
            return;
        }
        let reach = (2.5 * sigma).ceil().min(MAX_REACH_PX) as i64;
        let (x0, y0) = (px.floor() as i64 - reach, py.floor() as i64 - reach);
        let span = (2 * reach + 1).min(MAX_STAMP as i64) as usize;
        let a = 0.5 / (sigma * sigma);
        let mut wx = [0.0f32; MAX_STAMP];
        let mut wy = [0.0f32; MAX_STAMP];
        gaussian_taps(x0 as f64 + 0.5 - px, a, 1.0, &mut wx[..span]);
        gaussian_taps(y0 as f64 + 0.5 - py, a, amp, &mut wy[..span]);
        let (w, h) = (c.width as i64, c.height as i64);
        let (cols_lo, cols_hi) = (
            (-x0).max(0) as usize,
            ((w - x0).min(span as i64)).max(0) as usize,
        );
        if cols_lo >= cols_hi {
            return;
        }
        // The row's taps padded with zeros to `STAMP_LANES`, for stamps that narrow: adding
        // `gy · 0` leaves a pixel as it was, so a fixed-width loop (which vectorises whole)
        // draws the same pixels as the span's own.
        let taps = &wx[cols_lo..cols_hi];
        let mut padded = [0.0f32; STAMP_LANES];
        if let Some(lanes) = padded.get_mut(..taps.len()) {
            lanes.copy_from_slice(taps);
        }
        for (k, &gy) in wy.iter().take(span).enumerate() {
            let row = y0 + k as i64;
            if row < 0 || row >= h {
                continue;
            }
            // (`x0 + cols_lo` ≥ 0: the span's first pixel lies in the frame)
            let start = (row * w + x0 + cols_lo as i64) as usize;
            let span = start..start + (cols_hi - cols_lo);
            self.drawn.push(span.clone());
            let fixed = self
                .canvas
                .get_mut(span.start..span.start + STAMP_LANES)
                .filter(|_| taps.len() <= STAMP_LANES);
            match fixed {
                Some(dst) => {
                    for (d, &gx) in dst.iter_mut().zip(&padded) {
                        *d += gy * gx;
                    }
                }
                None => {
                    for (d, &gx) in self.canvas[span].iter_mut().zip(taps) {
                        *d += gy * gx;
                    }
                }
            }
        }
    }
}

impl Renderer {
    /// Adds a disc pin of radius `radius_px` and edge `edge_px` centred at (`px`, `py`)
    /// (frame pixels, finite and near the frame) with peak `amp` grey levels to the canvas,
    /// row span by row span (kept in `drawn`).
    fn stamp_disc(&mut self, px: f64, py: f64, radius_px: f64, edge_px: f64, amp: f64) {
        let (w, h) = (i64::from(self.camera.width), i64::from(self.camera.height));
        let reach = disc_reach_px(radius_px, edge_px).min(MAX_STAMP as f64 / 2.0);
        let (x0, x1) = ((px - reach).floor() as i64, (px + reach).ceil() as i64);
        let (y0, y1) = ((py - reach).floor() as i64, (py + reach).ceil() as i64);
        let (x0, x1) = (x0.max(0), x1.min(w - 1));
        if x0 > x1 {
            return;
        }
        for row in y0.max(0)..=y1.min(h - 1) {
            let start = (row * w + x0) as usize;
            let span = start..start + (x1 - x0 + 1) as usize;
            let dy = row as f64 + 0.5 - py;
            for (k, v) in self.canvas[span.clone()].iter_mut().enumerate() {
                let dx = (x0 + k as i64) as f64 + 0.5 - px;
                *v += (amp * disc_level(dx.hypot(dy), radius_px, edge_px)) as f32;
            }
            self.drawn.push(span);
        }
    }
}

/// A background and what it was computed for ([`background_key`]).
type KeyedBackground = ([u64; 13], Arc<[f32]>);

/// The backgrounds computed so far; a few, most recent last.
static BACKGROUNDS: Mutex<Vec<KeyedBackground>> = Mutex::new(Vec::new());

/// How many backgrounds [`BACKGROUNDS`] keeps: more than the cameras any command or test
/// binary renders with (one in an experiment, six in this crate's tests), so that none is
/// dropped and computed again while it is still in use.
const KEPT_BACKGROUNDS: usize = 8;

/// Everything a background depends on: frame size, focal length, grey levels, vignetting,
/// the lens axis's offset, the rim, the disc's radius in the image (pixels) and the lighting
/// gradient (per disc radius, column and row), as bits.
fn background_key(camera: &CameraModel, disc_radius_px: f64, gradient: [f64; 2]) -> [u64; 13] {
    [
        u64::from(camera.width),
        u64::from(camera.height),
        camera.focal_px_per_rad.to_bits(),
        camera.background.to_bits(),
        camera.surround.to_bits(),
        camera.vignetting.to_bits(),
        disc_radius_px.to_bits(),
        camera.centre_offset_px[0].to_bits(),
        camera.centre_offset_px[1].to_bits(),
        camera.rim_width_px.to_bits(),
        camera.rim.to_bits(),
        gradient[0].to_bits(),
        gradient[1].to_bits(),
    ]
}

/// The background for `camera` and a disc of `disc_radius_px`, computed by `compute` only if
/// no renderer of this process has computed it yet: every trial of an experiment renders
/// with the same camera, and a background costs milliseconds (a `hypot` per pixel).
fn shared_background(
    camera: &CameraModel,
    disc_radius_px: f64,
    gradient: [f64; 2],
    compute: impl FnOnce() -> Vec<f32>,
) -> Arc<[f32]> {
    let key = background_key(camera, disc_radius_px, gradient);
    // A poisoned lock only means another thread panicked while holding it: the list of
    // finished backgrounds is still whole.
    let cached =
        |list: &Vec<KeyedBackground>| list.iter().find(|(k, _)| *k == key).map(|(_, b)| b.clone());
    if let Some(base) = cached(&BACKGROUNDS.lock().unwrap_or_else(|e| e.into_inner())) {
        return base;
    }
    let base: Arc<[f32]> = compute().into();
    let mut list = BACKGROUNDS.lock().unwrap_or_else(|e| e.into_inner());
    if cached(&list).is_none() {
        if list.len() == KEPT_BACKGROUNDS {
            list.remove(0);
        }
        list.push((key, base.clone()));
    }
    base
}

/// Stamp rows at most this wide are drawn and cleared as this many pixels (zero weights past
/// the stamp), pixels.
const STAMP_LANES: usize = 16;

/// Widest pin stamp, pixels.
const MAX_STAMP: usize = 64;

/// Largest reach of a pin's stamp from its centre that is computed, pixels (a stamp draws
/// at most [`MAX_STAMP`] of it): a bound that keeps a huge blob's arithmetic in range.
const MAX_REACH_PX: f64 = 1e6;

/// Fills `out[k] = scale · exp(−a (d0 + k)²)` with three `exp` calls in all, by the recurrence
/// g(k+1) = g(k)·q(k), q(k+1) = q(k)·e^(−2a).
fn gaussian_taps(d0: f64, a: f64, scale: f64, out: &mut [f32]) {
    let mut g = scale * (-a * d0 * d0).exp();
    let mut q = (-a * (2.0 * d0 + 1.0)).exp();
    let c = (-2.0 * a).exp();
    for v in out {
        *v = g as f32;
        g *= q;
        q *= c;
    }
}

#[cfg(test)]
mod tests;
