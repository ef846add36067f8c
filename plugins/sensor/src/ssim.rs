//! Mean structural similarity (SSIM) of two grey images, exactly as Wang et al. 2004.
//!
//! Conventions (all fixed, matching the paper and scikit-image's
//! `structural_similarity(a, b, gaussian_weights=True, sigma=1.5,
//! use_sample_covariance=False, data_range=255)`):
//!
//! * local statistics are weighted by an 11×11 Gaussian window, σ = 1.5 px,
//!   normalised to sum to 1 (the separable product of a 1-D kernel of radius 5);
//! * variances and the covariance are *population* moments (no N/(N−1) factor);
//! * `C1 = (0.01·255)²`, `C2 = (0.03·255)²`;
//! * the result is the mean of the SSIM map over the pixels whose whole 11×11
//!   window lies inside the image, i.e. the map cropped by 5 px on every side.
//!   There is therefore no border mode: an `W×H` pair yields `(W−10)·(H−10)`
//!   map values.
//!
//! The result equals scikit-image's to ~1e-14 on the fixtures (tests check 1e-6).
//!
//! # Implementation
//!
//! The four moment maps `x`, `y`, `x²+y²` and `x·y` (σx² and σy² only appear
//! as a sum) are filtered separably: each input row horizontally into a ring
//! of the last 12 filtered rows of a 64-column tile (24 KiB, stays in L1),
//! then vertically two output rows at a time, which feed the SSIM formula.
//! Values are shifted by the images' common mean `c` first (variances are
//! shift-invariant; `c` is added back to the local means). Arithmetic is `f64`:
//! in `f32`, even shifted, a half-dark/half-bright frame with sparse specks is
//! off by 2.3e-6 (the `stress_flat_specks` fixture), as local moments near
//! 128² keep only ~1e-3 absolute precision. On x86-64 a copy of the kernel
//! compiled for AVX2+FMA is selected at run time; elsewhere the portable one.
//!
//! Two 0/255 images — thresholded frames, what the contact detector compares every frame —
//! take a faster kernel (module `binary`): three maps instead of four, the vertical pass a table
//! look-up per pixel. It agrees with the general kernel to ~1e-15.

use image::GrayImage;
#[cfg(target_arch = "x86_64")]
use tacpalm_core::VectorUnit;

mod binary;

/// Side of the square Gaussian window, pixels.
pub const WINDOW: u32 = 11;
/// Standard deviation of the Gaussian window, pixels.
pub const SIGMA: f64 = 1.5;
/// Luminance stabiliser factor K1 (C1 = (K1·L)²).
pub const K1: f64 = 0.01;
/// Contrast stabiliser factor K2 (C2 = (K2·L)²).
pub const K2: f64 = 0.03;
/// Dynamic range L of 8-bit grey values.
pub const DATA_RANGE: f64 = 255.0;

/// Kernel radius, pixels.
const RADIUS: usize = 5;
/// Number of filter taps.
const TAPS: usize = 2 * RADIUS + 1;
/// Moment maps filtered: x, y, x²+y², x·y.
const MAPS: usize = 4;
/// Output columns per tile: 4 maps × 12 rows × 64 × 8 B = 24 KiB of ring buffer.
const TILE: usize = 64;
/// Ring slots: 11 rows for one output row, plus one to produce output rows in pairs.
const RING: usize = TAPS + 1;
/// Lanes of the SSIM-sum accumulator (lets the reduction vectorise).
const LANES: usize = 8;

/// Why two images cannot be compared.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum SsimError {
    /// The two images differ in size.
    #[error("SSIM needs equal sizes, got {a_width}x{a_height} and {b_width}x{b_height} pixels")]
    SizeMismatch {
        /// Width of the first image, pixels.
        a_width: u32,
        /// Height of the first image, pixels.
        a_height: u32,
        /// Width of the second image, pixels.
        b_width: u32,
        /// Height of the second image, pixels.
        b_height: u32,
    },
    /// The images are smaller than the 11×11 window in some dimension.
    #[error("SSIM needs images of at least 11x11 pixels, got {width}x{height}")]
    TooSmall {
        /// Width of the images, pixels.
        width: u32,
        /// Height of the images, pixels.
        height: u32,
    },
}

/// Reusable buffers for [`SsimScratch::ssim`].
///
/// Buffers are sized on the first call (at most a 64-column tile, ~30 KiB) and
/// reused afterwards: repeated calls at one image size allocate nothing.
#[derive(Debug, Clone)]
pub struct SsimScratch {
    /// Half of the normalised 1-D Gaussian: `half[d]` is the weight at distance `d`.
    half: [f64; RADIUS + 1],
    /// Ring, row and vertical-output buffers.
    buf: Buffers,
    /// Tile width the buffers are sized for, output columns.
    cap: usize,
    /// Tables and buffers of the kernel for 0/255 images.
    binary: binary::BinaryScratch,
}

impl Default for SsimScratch {
    fn default() -> Self {
        Self::new()
    }
}

impl SsimScratch {
    /// Empty scratch; the first call sizes its buffers.
    pub fn new() -> Self {
        Self {
            half: gaussian_half_kernel(),
            buf: Buffers::default(),
            cap: 0,
            binary: binary::BinaryScratch::default(),
        }
    }

    /// Mean SSIM of `a` and `b` (see the module docs for the exact definition).
    ///
    /// Symmetric in its arguments; 1 for identical images; in `[-1, 1]`.
    ///
    /// # Errors
    /// [`SsimError::SizeMismatch`] if the sizes differ, [`SsimError::TooSmall`]
    /// if either side is under 11 pixels.
    pub fn ssim(&mut self, a: &GrayImage, b: &GrayImage) -> Result<f64, SsimError> {
        let (w, h) = a.dimensions();
        if a.dimensions() != b.dimensions() {
            return Err(SsimError::SizeMismatch {
                a_width: w,
                a_height: h,
                b_width: b.width(),
                b_height: b.height(),
            });
        }
        if w < WINDOW || h < WINDOW {
            return Err(SsimError::TooSmall {
                width: w,
                height: h,
            });
        }
        let count = f64::from(w - (WINDOW - 1)) * f64::from(h - (WINDOW - 1));
        let pixels = w as usize * h as usize;
        // (an image's container may be longer than its pixels)
        let (raw_a, raw_b) = (&a.as_raw()[..pixels], &b.as_raw()[..pixels]);
        if binary::is_binary(raw_a, raw_b) {
            let sum = binary::ssim_sum(raw_a, raw_b, w as usize, h as usize, &mut self.binary);
            return Ok(sum / count);
        }
        let job = self.job(a, b);
        Ok(run_kernel(&job, &mut self.buf) / count)
    }

    /// Sizes the buffers for `a` and `b` (already checked) and describes the work.
    fn job<'a>(&mut self, a: &'a GrayImage, b: &'a GrayImage) -> Job<'a> {
        let (width, height) = (a.width() as usize, a.height() as usize);
        self.reserve((width - 2 * RADIUS).min(TILE));
        // (an image's container may be longer than its pixels)
        let (a, b) = (&a.as_raw()[..width * height], &b.as_raw()[..width * height]);
        let shift = common_mean(a, b, width);
        let (half, cap) = (self.half, self.cap);
        Job {
            a,
            b,
            width,
            height,
            shift,
            half,
            cap,
        }
    }

    /// Grows the buffers to tiles of `cap` output columns (never shrinks).
    fn reserve(&mut self, cap: usize) {
        if cap > self.cap {
            self.cap = cap;
            self.buf.ring.resize(MAPS * RING * cap, 0.0);
            self.buf.row.resize(MAPS * (cap + 2 * RADIUS), 0.0);
            self.buf.vert.resize(MAPS * 2 * cap, 0.0);
        }
    }
}

/// Mean SSIM of `a` and `b` with fresh buffers; see [`SsimScratch::ssim`].
///
/// # Errors
/// As [`SsimScratch::ssim`].
pub fn ssim(a: &GrayImage, b: &GrayImage) -> Result<f64, SsimError> {
    SsimScratch::new().ssim(a, b)
}

/// The normalised Gaussian of scipy.ndimage (radius `int(3.5·σ + 0.5)` = 5), right half.
fn gaussian_half_kernel() -> [f64; RADIUS + 1] {
    let mut full = [0.0; TAPS];
    for (i, w) in full.iter_mut().enumerate() {
        let x = i as f64 - RADIUS as f64;
        *w = (-0.5 * x * x / (SIGMA * SIGMA)).exp();
    }
    let total: f64 = full.iter().sum();
    let mut half = [0.0; RADIUS + 1];
    for (d, w) in half.iter_mut().enumerate() {
        *w = full[RADIUS + d] / total;
    }
    half
}

/// Shift `c`: the mean of both images over every 8th row, rounded to a grey
/// level (shifted values stay integers; any `c` gives the same SSIM, one near
/// the mean keeps the moments small).
fn common_mean(a: &[u8], b: &[u8], width: usize) -> f64 {
    let (mut sum, mut n) = (0u64, 0usize);
    for img in [a, b] {
        for row in img.chunks_exact(width).step_by(8) {
            sum += u64::from(row.iter().map(|&v| u32::from(v)).sum::<u32>());
            n += row.len();
        }
    }
    (sum as f64 / n.max(1) as f64).round()
}

/// Everything the kernel reads.
struct Job<'a> {
    a: &'a [u8],
    b: &'a [u8],
    width: usize,
    height: usize,
    shift: f64,
    half: [f64; RADIUS + 1],
    cap: usize,
}

/// The kernel's working memory (see [`SsimScratch`]).
#[derive(Debug, Clone, Default)]
struct Buffers {
    /// Ring of horizontally filtered rows: `[map][slot][column]`, `RING` slots of `cap`.
    ring: Vec<f64>,
    /// Shifted input products of one row: `[map][column]`, `cap + 10` columns each.
    row: Vec<f64>,
    /// Vertically filtered values of two output rows: `[map][row][column]`.
    vert: Vec<f64>,
}

/// How the kernel multiplies and adds: fused where the CPU has FMA.
trait MulAdd {
    /// `a·b + c`.
    fn madd(a: f64, b: f64, c: f64) -> f64;
}

/// `a·b + c` with one rounding (needs hardware FMA to be fast).
struct Fused;
impl MulAdd for Fused {
    #[inline(always)]
    fn madd(a: f64, b: f64, c: f64) -> f64 {
        a.mul_add(b, c)
    }
}

/// `a·b + c` with two roundings (portable).
#[allow(dead_code)] // unused where FMA is part of the baseline
struct Unfused;
impl MulAdd for Unfused {
    #[inline(always)]
    fn madd(a: f64, b: f64, c: f64) -> f64 {
        a * b + c
    }
}

/// Sum of the SSIM map over the valid region, on the best kernel for this CPU.
fn run_kernel(job: &Job<'_>, buf: &mut Buffers) -> f64 {
    #[cfg(target_arch = "x86_64")]
    if VectorUnit::detect() >= VectorUnit::Avx2Fma {
        // SAFETY: the CPU supports AVX2 and FMA (`VectorUnit::Avx2Fma` or wider).
        return unsafe { kernel_avx2_fma(job, buf) };
    }
    kernel_portable(job, buf)
}

/// The kernel compiled for AVX2 + FMA.
///
/// # Safety
/// The CPU must support AVX2 and FMA.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn kernel_avx2_fma(job: &Job<'_>, buf: &mut Buffers) -> f64 {
    ssim_sum::<Fused>(job, buf)
}

/// The kernel for the baseline target (FMA where the baseline has it).
fn kernel_portable(job: &Job<'_>, buf: &mut Buffers) -> f64 {
    #[cfg(any(target_arch = "aarch64", target_feature = "fma"))]
    {
        ssim_sum::<Fused>(job, buf)
    }
    #[cfg(not(any(target_arch = "aarch64", target_feature = "fma")))]
    {
        ssim_sum::<Unfused>(job, buf)
    }
}

/// Sum of the SSIM map over all valid pixels, tile by tile.
#[inline(always)]
fn ssim_sum<M: MulAdd>(job: &Job<'_>, buf: &mut Buffers) -> f64 {
    let out_w = job.width - 2 * RADIUS;
    let mut total = 0.0;
    let mut x0 = 0;
    while x0 < out_w {
        let tw = job.cap.min(out_w - x0);
        total += tile_sum::<M>(job, x0, tw, buf);
        x0 += tw;
    }
    total
}

/// Sum of the SSIM map over output columns `x0 .. x0 + tw` (valid-region
/// coordinates, i.e. image columns `x0 + 5 ..`), all valid rows.
///
/// Output rows are produced in pairs: the pair `(o, o + 1)` combines the 12
/// horizontally filtered input rows `o ..= o + 11`, so each ring row loaded
/// serves two outputs.
#[inline(always)]
fn tile_sum<M: MulAdd>(job: &Job<'_>, x0: usize, tw: usize, buf: &mut Buffers) -> f64 {
    let (cap, in_w, out_h) = (job.cap, tw + 2 * RADIUS, job.height - 2 * RADIUS);
    let row_cap = cap + 2 * RADIUS;
    let mut total = 0.0;
    for r in 0..job.height {
        // 1. shifted products of input row r, columns x0 .. x0 + in_w
        let start = r * job.width + x0;
        let (src_a, src_b) = (&job.a[start..start + in_w], &job.b[start..start + in_w]);
        let (px, rest) = buf.row.split_at_mut(row_cap);
        let (py, rest) = rest.split_at_mut(row_cap);
        let (ps, pp) = rest.split_at_mut(row_cap);
        products::<M>(src_a, src_b, job.shift, [px, py, ps, pp]);
        // 2. horizontal pass into ring slot r mod RING
        for m in 0..MAPS {
            let input = &buf.row[m * row_cap..m * row_cap + in_w];
            let taps: [&[f64]; TAPS] = slices(|k| &input[k..k + tw]);
            let at = (m * RING + r % RING) * cap;
            filter11::<M>(&taps, &mut buf.ring[at..at + tw], &job.half);
        }
        // 3. vertical pass: a pair of output rows once rows o ..= o + 11 are in,
        //    or the last, unpaired output row
        if r > 2 * RADIUS && (r - 2 * RADIUS - 1).is_multiple_of(2) {
            total += output_rows::<M>(job, r - 2 * RADIUS - 1, 2, tw, buf);
        } else if r == job.height - 1 && out_h % 2 == 1 {
            total += output_rows::<M>(job, out_h - 1, 1, tw, buf);
        }
    }
    total
}

/// Vertical pass and SSIM formula for `count` (1 or 2) output rows from `first`.
#[inline(always)]
fn output_rows<M: MulAdd>(
    job: &Job<'_>,
    first: usize,
    count: usize,
    tw: usize,
    buf: &mut Buffers,
) -> f64 {
    let cap = job.cap;
    for m in 0..MAPS {
        let rows: [&[f64]; RING] = slices(|k| {
            let at = (m * RING + (first + k) % RING) * cap;
            &buf.ring[at..at + tw]
        });
        let (out0, out1) = buf.vert[m * 2 * cap..(m + 1) * 2 * cap].split_at_mut(cap);
        if count == 2 {
            filter11_pair::<M>(&rows, &mut out0[..tw], &mut out1[..tw], &job.half);
        } else {
            let taps: &[&[f64]; TAPS] = match rows[..TAPS].try_into() {
                Ok(t) => t,
                Err(_) => unreachable!("RING > TAPS"),
            };
            filter11::<M>(taps, &mut out0[..tw], &job.half);
        }
    }
    let c1 = (K1 * DATA_RANGE) * (K1 * DATA_RANGE);
    let c2 = (K2 * DATA_RANGE) * (K2 * DATA_RANGE);
    let mut total = 0.0;
    for i in 0..count {
        let (vx, rest) = buf.vert.split_at_mut(2 * cap);
        let at = |m: usize| (2 * (m - 1) + i) * cap;
        let (my, ms, mp) = (
            &rest[at(1)..][..tw],
            &rest[at(2)..][..tw],
            &rest[at(3)..][..tw],
        );
        total += formula_sum::<M>(
            &mut vx[i * cap..i * cap + tw],
            my,
            ms,
            mp,
            job.shift,
            c1,
            c2,
        );
    }
    total
}

/// `[f(0), …, f(N − 1)]`; unlike `array::from_fn` always inlined into the kernel.
#[inline(always)]
fn slices<'a, const N: usize>(f: impl Fn(usize) -> &'a [f64]) -> [&'a [f64]; N] {
    let mut out: [&[f64]; N] = [&[]; N];
    for (k, o) in out.iter_mut().enumerate() {
        *o = f(k);
    }
    out
}

/// Shifted values `x = a − c`, `y = b − c` and the products `x² + y²`, `x·y`,
/// into `out = [x, y, x² + y², x·y]`.
#[inline(always)]
fn products<M: MulAdd>(a: &[u8], b: &[u8], shift: f64, out: [&mut [f64]; MAPS]) {
    let n = a.len();
    let b = &b[..n];
    let [px, py, ps, pp] = out;
    let (px, py, ps, pp) = (&mut px[..n], &mut py[..n], &mut ps[..n], &mut pp[..n]);
    for i in 0..n {
        let x = f64::from(a[i]) - shift;
        let y = f64::from(b[i]) - shift;
        px[i] = x;
        py[i] = y;
        ps[i] = M::madd(x, x, y * y);
        pp[i] = x * y;
    }
}

/// Symmetric 11-tap filter over slices: `out[j] = Σ_k w_k · s[k][j]`, `w_k = half[|k − 5|]`.
///
/// Horizontally the slices are shifted views of one row, vertically 11 rows.
#[inline(always)]
fn filter11<M: MulAdd>(s: &[&[f64]; TAPS], out: &mut [f64], half: &[f64; RADIUS + 1]) {
    let n = out.len();
    let [s0, s1, s2, s3, s4, s5, s6, s7, s8, s9, s10] = *s;
    let (s0, s1, s2, s3, s4, s5) = (&s0[..n], &s1[..n], &s2[..n], &s3[..n], &s4[..n], &s5[..n]);
    let (s6, s7, s8, s9, s10) = (&s6[..n], &s7[..n], &s8[..n], &s9[..n], &s10[..n]);
    let [h0, h1, h2, h3, h4, h5] = *half;
    for j in 0..n {
        let mut acc = h0 * s5[j];
        acc = M::madd(h1, s4[j] + s6[j], acc);
        acc = M::madd(h2, s3[j] + s7[j], acc);
        acc = M::madd(h3, s2[j] + s8[j], acc);
        acc = M::madd(h4, s1[j] + s9[j], acc);
        out[j] = M::madd(h5, s0[j] + s10[j], acc);
    }
}

/// [`filter11`] for two adjacent output rows from 12 rows: `out0` from
/// `rows[0..11]`, `out1` from `rows[1..12]`; each row is loaded once for both.
#[inline(always)]
fn filter11_pair<M: MulAdd>(
    rows: &[&[f64]; RING],
    out0: &mut [f64],
    out1: &mut [f64],
    half: &[f64; RADIUS + 1],
) {
    let n = out0.len();
    let out1 = &mut out1[..n];
    let [r0, r1, r2, r3, r4, r5, r6, r7, r8, r9, r10, r11] = *rows;
    let (r0, r1, r2, r3, r4, r5) = (&r0[..n], &r1[..n], &r2[..n], &r3[..n], &r4[..n], &r5[..n]);
    let (r6, r7, r8, r9, r10, r11) = (&r6[..n], &r7[..n], &r8[..n], &r9[..n], &r10[..n], &r11[..n]);
    let [h0, h1, h2, h3, h4, h5] = *half;
    for j in 0..n {
        let (mut a, mut b) = (h0 * r5[j], h0 * r6[j]);
        a = M::madd(h1, r4[j] + r6[j], a);
        b = M::madd(h1, r5[j] + r7[j], b);
        a = M::madd(h2, r3[j] + r7[j], a);
        b = M::madd(h2, r4[j] + r8[j], b);
        a = M::madd(h3, r2[j] + r8[j], a);
        b = M::madd(h3, r3[j] + r9[j], b);
        a = M::madd(h4, r1[j] + r9[j], a);
        b = M::madd(h4, r2[j] + r10[j], b);
        out0[j] = M::madd(h5, r0[j] + r10[j], a);
        out1[j] = M::madd(h5, r1[j] + r11[j], b);
    }
}

/// SSIM of one pixel from its filtered shifted moments.
///
/// `mx`, `my`: local means of `x − c`, `y − c`; `ms`: of `x² + y²`; `mp`: of `x·y`.
#[inline(always)]
fn ssim_pixel<M: MulAdd>(mx: f64, my: f64, ms: f64, mp: f64, shift: f64, c1: f64, c2: f64) -> f64 {
    let ux = mx + shift;
    let uy = my + shift;
    let var_sum = ms - M::madd(mx, mx, my * my);
    let cov = M::madd(-mx, my, mp);
    let a1 = M::madd(2.0 * ux, uy, c1);
    let b1 = M::madd(ux, ux, M::madd(uy, uy, c1));
    let a2 = M::madd(2.0, cov, c2);
    let b2 = var_sum + c2;
    (a1 * a2) / (b1 * b2)
}

/// Sum of the SSIM of one output row segment; overwrites `mx` with the SSIM values.
#[inline(always)]
fn formula_sum<M: MulAdd>(
    mx: &mut [f64],
    my: &[f64],
    ms: &[f64],
    mp: &[f64],
    shift: f64,
    c1: f64,
    c2: f64,
) -> f64 {
    let n = mx.len();
    let (my, ms, mp) = (&my[..n], &ms[..n], &mp[..n]);
    // a plain map first (vectorises, divisions included) ...
    for j in 0..n {
        mx[j] = ssim_pixel::<M>(mx[j], my[j], ms[j], mp[j], shift, c1, c2);
    }
    // ... then a reduction
    lane_sum(mx)
}

/// Sum of `values` over [`LANES`] independent partial sums (so that it vectorises).
#[inline(always)]
fn lane_sum(values: &[f64]) -> f64 {
    let mut acc = [0.0f64; LANES];
    let mut chunks = values.chunks_exact(LANES);
    for c in &mut chunks {
        for (a, &v) in acc.iter_mut().zip(c) {
            *a += v;
        }
    }
    let tail: f64 = chunks.remainder().iter().sum();
    acc.iter().sum::<f64>() + tail
}

#[cfg(test)]
mod tests;
