//! The TacTip skin: dome geometry, the pin layout, and the indentation field an object makes.
//!
//! Model (all in the palm frame, mm): the undeformed outer surface is a spherical cap of
//! radius of curvature `R` whose apex is the palm-frame origin, so it sits `sag(r)` above the
//! apex at radius `r`. An object whose top is at palm-frame height `z_obj(x, y)` interpenetrates
//! the undeformed skin by `d = z_obj − sag(r)`. The skin conforms where `d > 0` and, being an
//! elastic layer over gel, drapes smoothly around the contact: the indentation field is the
//! Gaussian *dilation* `w(p) = max_q d⁺(q) · exp(−|p − q|² / 2σ²)`, so `w ≥ d⁺` everywhere (no
//! interpenetration) and falls off over σ outside the contact. It is capped at the skin
//! thickness, where the rigid window stops it. Pins, fixed to the inside of the skin, are
//! pushed towards the camera by `w` and swing sideways as the surface tilts:
//! `Δ = −L ∇w`, L being the pin lever (pins spread away from a contact, as on a real TacTip).

use serde::{Deserialize, Serialize};

use crate::check::{self, BadSetting};

/// Most hexagonal pin rings a skin may have: 30 rings are 2791 pins, far more than a palm's
/// camera resolves (the paper's TacTip has 6 rings, 127 pins); the pins are drawn every frame.
pub const MAX_PIN_RINGS: u32 = 30;

/// Finest grid the indentation field may be computed on, mm. The field's cells grow as the
/// inverse square of the spacing and its smoothing kernel as the inverse, so a frame costs
/// about (1 mm / grid)³ times the default's: 64× at 0.25 mm (some milliseconds), and at
/// 0.05 mm (8000×) a run takes minutes.
pub const MIN_GRID_MM: f64 = 0.25;

/// Geometry and elasticity of the palm skin. Defaults follow the paper's palm; the elastic and
/// pin parameters are assumptions stated in `docs/sim-model.md`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SkinModel {
    /// Diameter of the skin, mm (paper: 40); in [5, 80].
    pub diameter_mm: f64,
    /// Radius of curvature of the dome, mm (paper: 41.5); at least the skin's radius (a
    /// hemisphere), at most 100 000 (all but flat).
    pub curvature_radius_mm: f64,
    /// Thickness of skin + gel down to the rigid window, mm (paper: 5); in (0, 20].
    pub thickness_mm: f64,
    /// Number of hexagonal pin rings around the centre pin (paper: 6, i.e. 127 pins); at
    /// most [`MAX_PIN_RINGS`].
    pub pin_rings: u32,
    /// Distance between neighbouring pins, mm; in [0.5, 20].
    pub pin_spacing_mm: f64,
    /// Diameter of the centre pin's tip, mm; in (0, 10].
    pub pin_diameter_mm: f64,
    /// Pin tip diameter at the skin's rim over the centre pin's (dimensionless): a pin's
    /// diameter grows linearly with its undeformed distance from the palm axis, reaching
    /// `pin_diameter_mm × pin_rim_growth` at the skin's radius. 1: every pin alike (the
    /// default); in [0.25, 4].
    pub pin_rim_growth: f64,
    /// How far inside the outer surface the pin tips sit, mm; in [0, 20].
    pub pin_depth_mm: f64,
    /// Lever from surface tilt to sideways pin-tip motion, mm; in [0, 20].
    pub pin_lever_mm: f64,
    /// Spread of the skin's deflection around a contact (Gaussian σ), mm; in (0, 10].
    pub elastic_spread_mm: f64,
    /// Spacing of the grid the indentation field is computed on, mm; in
    /// [[`MIN_GRID_MM`], 5]: a frame's cost grows as the cube of its inverse.
    pub grid_mm: f64,
    /// Fraction of the indented volume that bulges the free skin outwards (1: an
    /// incompressible gel in a sealed dome; 0: no bulging); in [0, 1].
    pub gel_incompressibility: f64,
}

impl Default for SkinModel {
    fn default() -> Self {
        Self {
            diameter_mm: 40.0,
            curvature_radius_mm: 41.5,
            thickness_mm: 5.0,
            pin_rings: 6,
            pin_spacing_mm: 3.0,
            pin_diameter_mm: 1.5,
            pin_rim_growth: 1.0,
            pin_depth_mm: 3.0,
            pin_lever_mm: 3.0,
            elastic_spread_mm: 2.5,
            grid_mm: 1.0,
            gel_incompressibility: 1.0,
        }
    }
}

impl SkinModel {
    /// Checks every parameter is finite and within the range on its field; the error names
    /// the field (`grid_mm`).
    pub fn validate(&self) -> Result<(), BadSetting> {
        check::closed("diameter_mm", self.diameter_mm, 5.0, 80.0, "mm")?;
        check::closed(
            "curvature_radius_mm",
            self.curvature_radius_mm,
            self.radius_mm(),
            1e5,
            "mm (at least the skin's radius)",
        )?;
        check::above("thickness_mm", self.thickness_mm, 0.0, 20.0, "mm")?;
        check::count("pin_rings", self.pin_rings, 0, MAX_PIN_RINGS, "rings")?;
        check::closed("pin_spacing_mm", self.pin_spacing_mm, 0.5, 20.0, "mm")?;
        check::above("pin_diameter_mm", self.pin_diameter_mm, 0.0, 10.0, "mm")?;
        check::closed("pin_rim_growth", self.pin_rim_growth, 0.25, 4.0, "")?;
        check::closed("pin_depth_mm", self.pin_depth_mm, 0.0, 20.0, "mm")?;
        check::closed("pin_lever_mm", self.pin_lever_mm, 0.0, 20.0, "mm")?;
        check::above("elastic_spread_mm", self.elastic_spread_mm, 0.0, 10.0, "mm")?;
        check::closed("grid_mm", self.grid_mm, MIN_GRID_MM, 5.0, "mm")?;
        check::closed(
            "gel_incompressibility",
            self.gel_incompressibility,
            0.0,
            1.0,
            "",
        )
    }

    /// Radius of the skin, mm.
    pub fn radius_mm(&self) -> f64 {
        self.diameter_mm / 2.0
    }

    /// Height of the undeformed outer surface above the apex at radius `r` mm, mm.
    pub fn sag(&self, r: f64) -> f64 {
        let rc = self.curvature_radius_mm;
        rc - (rc * rc - r * r).max(0.0).sqrt()
    }

    /// Diameter of the tip of the pin whose undeformed position is `r` mm from the palm
    /// axis, mm: `pin_diameter_mm`, graded linearly to `pin_rim_growth` times it at the rim.
    pub fn pin_diameter_at(&self, r: f64) -> f64 {
        let rim = r / self.radius_mm().max(1e-9);
        self.pin_diameter_mm * (1.0 + (self.pin_rim_growth - 1.0) * rim)
    }

    /// Undeformed pin positions (x, y) in the palm frame, mm: a centred hexagonal grid, centre
    /// pin first, then ring by ring (1 + 6 + 12 + … pins).
    pub fn pin_layout(&self) -> Vec<[f64; 2]> {
        let s = self.pin_spacing_mm;
        let mut pins = vec![[0.0, 0.0]];
        let corners: Vec<[f64; 2]> = (0..6)
            .map(|k| {
                let a = (k as f64 * 60.0).to_radians();
                [a.cos(), a.sin()]
            })
            .collect();
        // (capped: a scene's `pin_rings` is checked at load, this keeps a bad one in memory)
        for ring in 1..=self.pin_rings.min(MAX_PIN_RINGS) as usize {
            for side in 0..6 {
                let a = corners[side];
                let b = corners[(side + 1) % 6];
                for step in 0..ring {
                    let t = step as f64 / ring as f64;
                    let r = ring as f64 * s;
                    pins.push([
                        r * (a[0] + (b[0] - a[0]) * t),
                        r * (a[1] + (b[1] - a[1]) * t),
                    ]);
                }
            }
        }
        pins
    }
}

/// `v` if it is finite, else `fallback`.
fn finite_or(v: f64, fallback: f64) -> f64 {
    if v.is_finite() { v } else { fallback }
}

/// The indentation field over the palm, reused frame to frame (no allocation once sized).
#[derive(Debug, Clone, Default)]
pub struct IndentationField {
    n: usize,
    cell_mm: f64,
    half_mm: f64,
    penetration: Vec<f64>,
    tmp: Vec<f64>,
    deflection: Vec<f64>,
    kernel: Vec<f64>,
    sag: Vec<f64>,
    /// The cells on the skin's disc by rising sag (ties by index).
    apex_outwards: Vec<u32>,
    bulge: Vec<f64>,
    peak_mm: f64,
    bulge_gain: f64,
    /// Changes whenever what [`IndentationField::sample`] returns may have changed; unique
    /// across all fields (see [`IndentationField::version`]).
    version: u64,
}

/// Source of [`IndentationField::version`] numbers; 0 is left for fields never computed.
static NEXT_VERSION: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(1);

impl IndentationField {
    /// Fills the field from `object_height(x, y)`: the object's top height in the palm frame at
    /// palm-frame point (x, y), mm, or `None` where there is no object; it is never above
    /// `ceiling_mm` (`f64::INFINITY` when not known). Returns the true indentation depth: the
    /// largest interpenetration of object and undeformed skin over the skin's disc, mm
    /// (negative: the gap to the nearest point).
    ///
    /// The cells are visited from the apex outwards, the skin rising all the way: once even
    /// an object reaching `ceiling_mm` everywhere could neither touch a cell nor come nearer to
    /// it than the deepest point found, no cell further out can either, and the rest are left
    /// untouched (the same field and depth as visiting every cell, with fewer evaluations).
    pub fn compute(
        &mut self,
        skin: &SkinModel,
        ceiling_mm: f64,
        object_height: impl Fn(f64, f64) -> Option<f64>,
    ) -> f64 {
        self.resize(skin);
        self.touch();
        self.bulge_gain = skin.gel_incompressibility;
        let (n, cell, half) = (self.n, self.cell_mm, self.half_mm);
        let mut deepest = f64::NEG_INFINITY;
        let mut bbox = [usize::MAX, usize::MAX, 0, 0];
        self.penetration.fill(0.0);
        for &k in &self.apex_outwards {
            let k = k as usize;
            let sag = self.sag[k];
            if ceiling_mm - sag <= deepest.min(0.0) {
                break;
            }
            let (i, j) = (k % n, k / n);
            let (x, y) = (i as f64 * cell - half, j as f64 * cell - half);
            let d = object_height(x, y).map_or(f64::NEG_INFINITY, |z| z - sag);
            deepest = deepest.max(d);
            self.penetration[k] = d.max(0.0);
            if d > 0.0 {
                bbox = [
                    bbox[0].min(i),
                    bbox[1].min(j),
                    bbox[2].max(i),
                    bbox[3].max(j),
                ];
            }
        }
        self.peak_mm = deepest.max(0.0);
        if deepest > 0.0 {
            self.dilate(skin.thickness_mm, bbox);
            self.conserve_volume(skin.thickness_mm);
        } else {
            self.deflection.fill(0.0);
        }
        deepest
    }

    /// The gel is incompressible: the volume the contact pushes in bulges the free skin out.
    /// The bulge has the shape of a clamped membrane, `B (1 − r²/R²)`, with `B` set so the
    /// bulge's volume equals the indented volume; where the object holds the skin, the skin
    /// stays on the object (`w ≥ d⁺`).
    fn conserve_volume(&mut self, cap_mm: f64) {
        // The skin is clamped at its rim: nothing outside the disc moves.
        for (w, &shape) in self.deflection.iter_mut().zip(&self.bulge) {
            if shape == 0.0 {
                *w = 0.0;
            }
        }
        let pushed: f64 = self.deflection.iter().sum();
        let room: f64 = self.bulge.iter().sum();
        let lift = self.bulge_gain * pushed / room.max(1e-12);
        for ((w, &shape), &d) in self
            .deflection
            .iter_mut()
            .zip(&self.bulge)
            .zip(&self.penetration)
        {
            if shape > 0.0 {
                *w = (*w - lift * shape).max(d.min(cap_mm));
            }
        }
    }

    /// Sets the field to "nothing touches".
    pub fn clear(&mut self) {
        if self.peak_mm > 0.0 {
            self.touch();
        }
        self.peak_mm = 0.0;
    }

    /// A number that stays the same as long as the field's samples do, and that no other
    /// field with other samples has: a renderer keeps the pins it drew for it.
    pub fn version(&self) -> u64 {
        self.version
    }

    fn touch(&mut self) {
        self.version = NEXT_VERSION.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    }

    /// Largest skin deflection, mm (0 when nothing touches).
    pub fn peak_mm(&self) -> f64 {
        self.peak_mm
    }

    /// Deflection towards the camera (mm) and its gradient (dimensionless) at palm-frame point
    /// (x, y), by bilinear interpolation.
    pub fn sample(&self, x: f64, y: f64) -> (f64, f64, f64) {
        if self.peak_mm <= 0.0 || self.n < 3 {
            return (0.0, 0.0, 0.0);
        }
        let n = self.n;
        let fx = ((x + self.half_mm) / self.cell_mm).clamp(1.0, (n - 2) as f64 - 1e-9);
        let fy = ((y + self.half_mm) / self.cell_mm).clamp(1.0, (n - 2) as f64 - 1e-9);
        let (i, j) = (fx as usize, fy as usize);
        let (tx, ty) = (fx - i as f64, fy - j as f64);
        let w = &self.deflection;
        let at = |i: usize, j: usize| w[j * n + i];
        let grad = |i: usize, j: usize| {
            (
                (at(i + 1, j) - at(i - 1, j)) / (2.0 * self.cell_mm),
                (at(i, j + 1) - at(i, j - 1)) / (2.0 * self.cell_mm),
            )
        };
        let mut out = (0.0, 0.0, 0.0);
        for (di, dj, k) in [
            (0, 0, (1.0 - tx) * (1.0 - ty)),
            (1, 0, tx * (1.0 - ty)),
            (0, 1, (1.0 - tx) * ty),
            (1, 1, tx * ty),
        ] {
            let (gx, gy) = grad(i + di, j + dj);
            out.0 += k * at(i + di, j + dj);
            out.1 += k * gx;
            out.2 += k * gy;
        }
        out
    }

    fn resize(&mut self, skin: &SkinModel) {
        // (clamped to the ranges `SkinModel::validate` enforces at load, so that a skin that
        // skipped it cannot ask for gigabytes or minutes a frame)
        let cell = finite_or(skin.grid_mm, 1.0).clamp(MIN_GRID_MM, 5.0);
        let radius = finite_or(skin.radius_mm(), 20.0).clamp(2.5, 40.0);
        let n = (2.0 * (radius + cell) / cell).ceil() as usize + 1;
        let sigma_cells = finite_or(skin.elastic_spread_mm, 2.5).clamp(1e-6, 10.0) / cell;
        let reach = (3.0 * sigma_cells).ceil() as usize;
        if n != self.n || self.kernel.len() != 2 * reach + 1 || self.cell_mm != cell {
            self.n = n;
            self.cell_mm = cell;
            self.half_mm = (n - 1) as f64 * cell / 2.0;
            self.penetration = vec![0.0; n * n];
            self.tmp = vec![0.0; n * n];
            self.deflection = vec![0.0; n * n];
            let half = self.half_mm;
            let r_skin = skin.radius_mm();
            let at = |k: usize| {
                let (x, y) = ((k % n) as f64 * cell - half, (k / n) as f64 * cell - half);
                (x * x + y * y).sqrt()
            };
            self.sag = (0..n * n)
                .map(|k| {
                    if at(k) <= r_skin {
                        skin.sag(at(k))
                    } else {
                        f64::NAN
                    }
                })
                .collect();
            let on_disc = (0..n * n).filter(|&k| !self.sag[k].is_nan());
            self.apex_outwards = on_disc.map(|k| k as u32).collect();
            let sag = &self.sag;
            self.apex_outwards
                .sort_by(|&a, &b| sag[a as usize].total_cmp(&sag[b as usize]).then(a.cmp(&b)));
            self.bulge = (0..n * n)
                .map(|k| (1.0 - (at(k) / r_skin).powi(2)).max(0.0))
                .collect();
            self.kernel = (0..=2 * reach)
                .map(|k| {
                    let t = k as f64 - reach as f64;
                    (-0.5 * t * t / (sigma_cells * sigma_cells)).exp()
                })
                .collect();
        }
    }

    /// Separable max-product dilation of the penetration by the Gaussian kernel, capped at
    /// the skin thickness. Only the contact's bounding box `[i0, j0, i1, j1]` (cells) holds
    /// penetration, so only it, grown by the kernel's reach, is visited.
    fn dilate(&mut self, cap_mm: f64, bbox: [usize; 4]) {
        let n = self.n;
        let reach = self.kernel.len() / 2;
        let [i0, j0, i1, j1] = bbox;
        let grow = |lo: usize, hi: usize| (lo.saturating_sub(reach), (hi + reach).min(n - 1));
        let (gi0, gi1) = grow(i0, i1);
        let (gj0, gj1) = grow(j0, j1);
        self.tmp.fill(0.0);
        self.deflection.fill(0.0);
        // Tap by tap over whole row spans, so the inner loops are contiguous and vectorise.
        for j in j0..=j1 {
            let row = &self.penetration[j * n..(j + 1) * n];
            let out = &mut self.tmp[j * n..(j + 1) * n];
            for (k, &kk) in self.kernel.iter().enumerate() {
                // out[i] takes row[i + k − reach] for i in the grown span, within the row.
                let lo = gi0.max(reach.saturating_sub(k));
                let hi = gi1.min(n - 1 + reach - k);
                if lo > hi {
                    continue;
                }
                let src = &row[lo + k - reach..=hi + k - reach];
                for (o, &d) in out[lo..=hi].iter_mut().zip(src) {
                    *o = o.max(d * kk);
                }
            }
        }
        for j in gj0..=gj1 {
            let out = &mut self.deflection[j * n + gi0..=j * n + gi1];
            for (k, &kk) in self.kernel.iter().enumerate() {
                let Some(q) = (j + k).checked_sub(reach) else {
                    continue;
                };
                if q < j0 || q > j1 {
                    continue;
                }
                let src = &self.tmp[q * n + gi0..=q * n + gi1];
                for (o, &d) in out.iter_mut().zip(src) {
                    *o = o.max(d * kk);
                }
            }
            for o in out {
                *o = o.min(cap_mm);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn skins_out_of_range_are_refused_naming_the_field() {
        assert_eq!(SkinModel::default().validate(), Ok(()));
        let d = SkinModel::default();
        for (skin, field) in [
            (
                SkinModel {
                    pin_rings: 100_000,
                    ..d
                },
                "pin_rings",
            ),
            (SkinModel { grid_mm: 1e-9, ..d }, "grid_mm"),
            (
                SkinModel {
                    pin_rim_growth: 0.0,
                    ..d
                },
                "pin_rim_growth",
            ),
            (
                SkinModel {
                    pin_rim_growth: f64::NAN,
                    ..d
                },
                "pin_rim_growth",
            ),
            (
                SkinModel {
                    grid_mm: f64::NAN,
                    ..d
                },
                "grid_mm",
            ),
            (
                SkinModel {
                    diameter_mm: f64::NAN,
                    ..d
                },
                "diameter_mm",
            ),
            (
                SkinModel {
                    thickness_mm: -1.0,
                    ..d
                },
                "thickness_mm",
            ),
            (
                SkinModel {
                    curvature_radius_mm: 10.0,
                    ..d
                },
                "curvature_radius_mm",
            ),
            (
                SkinModel {
                    gel_incompressibility: 2.0,
                    ..d
                },
                "gel_incompressibility",
            ),
            (
                SkinModel {
                    elastic_spread_mm: f64::INFINITY,
                    ..d
                },
                "elastic_spread_mm",
            ),
        ] {
            assert_eq!(skin.validate().unwrap_err().field, field);
        }
    }

    #[test]
    fn an_unchecked_skin_stays_within_memory_and_time() {
        // as if `validate` had been skipped: the layout and the grid stay at their bounds
        let skin = SkinModel {
            pin_rings: 100_000,
            grid_mm: 1e-9,
            elastic_spread_mm: f64::NAN,
            ..SkinModel::default()
        };
        assert_eq!(skin.pin_layout().len(), 1 + 3 * 30 * 31);
        let mut field = IndentationField::default();
        field.compute(&skin, 1.0, |_, _| Some(1.0));
        assert!(
            field.n <= 2 * (20.0 / MIN_GRID_MM) as usize + 3,
            "{}",
            field.n
        );
    }

    #[test]
    fn seven_rings_make_127_pins_inside_the_skin() {
        let skin = SkinModel::default();
        let pins = skin.pin_layout();
        assert_eq!(pins.len(), 127);
        for p in &pins {
            assert!(p[0].hypot(p[1]) < skin.radius_mm());
        }
        // No two pins coincide.
        for (a, p) in pins.iter().enumerate() {
            for q in &pins[a + 1..] {
                assert!((p[0] - q[0]).hypot(p[1] - q[1]) > 0.99 * skin.pin_spacing_mm);
            }
        }
    }

    #[test]
    fn pin_diameter_grows_linearly_to_the_rim_and_is_uniform_by_default() {
        let uniform = SkinModel::default();
        for r in [0.0, 7.5, 18.0] {
            assert_eq!(uniform.pin_diameter_at(r), uniform.pin_diameter_mm);
        }
        let graded = SkinModel {
            pin_rim_growth: 1.4,
            ..uniform
        };
        assert_eq!(graded.pin_diameter_at(0.0), graded.pin_diameter_mm);
        assert!((graded.pin_diameter_at(10.0) - 1.5 * 1.2).abs() < 1e-12);
        assert!((graded.pin_diameter_at(20.0) - 1.5 * 1.4).abs() < 1e-12);
    }

    #[test]
    fn dome_sag_matches_the_spherical_cap() {
        let skin = SkinModel::default();
        assert_eq!(skin.sag(0.0), 0.0);
        let rim = skin.sag(20.0);
        assert!((rim - (41.5 - (41.5f64 * 41.5 - 400.0).sqrt())).abs() < 1e-12);
        assert!(rim > 5.0 && rim < 5.3);
    }

    #[test]
    fn flat_plate_indents_by_its_overlap_and_never_below_it() {
        let skin = SkinModel::default();
        let mut field = IndentationField::default();
        let depth = field.compute(&skin, 2.0, |_, _| Some(2.0));
        assert!((depth - 2.0).abs() < 1e-9);
        let (w, gx, gy) = field.sample(0.0, 0.0);
        assert!((w - 2.0).abs() < 1e-6, "{w}");
        assert!(gx.abs() < 1e-6 && gy.abs() < 1e-6);
        // Conforms inside the contact, drapes outside it.
        for r in [3.0, 6.0, 9.0, 12.0, 15.0] {
            let want = (2.0 - skin.sag(r)).max(0.0);
            let (w, _, _) = field.sample(r, 0.0);
            assert!(w + 0.05 >= want, "r {r}: {w} < {want}");
            assert!(w <= 2.0 + 1e-9);
        }
    }

    #[test]
    fn no_object_no_indentation() {
        let skin = SkinModel::default();
        let mut field = IndentationField::default();
        let depth = field.compute(&skin, -1.0, |_, _| Some(-1.0));
        assert!((depth + 1.0).abs() < 1e-9);
        assert_eq!(field.sample(1.0, 2.0), (0.0, 0.0, 0.0));
        assert_eq!(
            field.compute(&skin, f64::NEG_INFINITY, |_, _| None),
            f64::NEG_INFINITY
        );
    }

    #[test]
    fn deflection_is_capped_at_the_skin_thickness() {
        let skin = SkinModel::default();
        let mut field = IndentationField::default();
        field.compute(&skin, 9.0, |_, _| Some(9.0));
        assert!(field.sample(0.0, 0.0).0 <= skin.thickness_mm + 1e-12);
    }

    #[test]
    fn a_ceiling_gives_the_field_and_depth_of_visiting_every_cell() {
        let skin = SkinModel::default();
        // a ball off-centre (pressed in, grazing, clear), a tilted plate and an edge that
        // leaves part of the disc bare: (ceiling, height)
        let ball = |top: f64| {
            move |x: f64, y: f64| {
                let d2 = (x - 4.0).powi(2) + (y + 2.5).powi(2);
                (d2 < 400.0).then(|| top + (400.0 - d2).sqrt() - 20.0)
            }
        };
        let plate = |x: f64, y: f64| Some(1.5 - 0.05 * x - 0.02 * y);
        let edge = |x: f64, _: f64| (x < 3.0).then_some(2.0);
        type Height = Box<dyn Fn(f64, f64) -> Option<f64>>;
        let cases: [(f64, Height); 6] = [
            (3.0, Box::new(ball(3.0))),
            (0.01, Box::new(ball(0.01))),
            (-4.0, Box::new(ball(-4.0))),
            (1.5 + 0.05 * 20.0 + 0.02 * 20.0, Box::new(plate)),
            (2.0, Box::new(edge)),
            (-2.0, Box::new(|x: f64, _: f64| (x > 12.0).then_some(-2.0))),
        ];
        for (ceiling, height) in &cases {
            let (mut every, mut pruned) =
                (IndentationField::default(), IndentationField::default());
            let want = every.compute(&skin, f64::INFINITY, height);
            assert_eq!(
                pruned.compute(&skin, *ceiling, height),
                want,
                "ceiling {ceiling}"
            );
            assert_eq!(pruned.penetration, every.penetration);
            assert_eq!(pruned.deflection, every.deflection);
            assert_eq!(pruned.peak_mm, every.peak_mm);
        }
        // and it does leave cells out: a 3 mm press of the ball reaches well inside the rim
        let visits = std::cell::Cell::new(0);
        let counted = |x: f64, y: f64| {
            visits.set(visits.get() + 1);
            ball(3.0)(x, y)
        };
        IndentationField::default().compute(&skin, 3.0, counted);
        let mut disc = IndentationField::default();
        disc.resize(&skin);
        assert!(
            visits.get() < disc.apex_outwards.len() * 3 / 4,
            "{} visits",
            visits.get()
        );
    }
}
