//! The plain kernels of the fused batch norm → activation → 2×2 max-pool: NCHW `f32`
//! slices in, parallel over images, per-channel reductions accumulated in `f64`.

use candle_core::{Layout, Result, bail};
use rayon::prelude::*;

use super::Activation;

/// Sizes of one NCHW tensor.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Dims {
    pub n: usize,
    pub c: usize,
    pub h: usize,
    pub w: usize,
}

impl Dims {
    pub fn of(l: &Layout) -> Result<Self> {
        let (n, c, h, w) = l.shape().dims4()?;
        Self::new(n, c, h, w)
    }
    pub fn new(n: usize, c: usize, h: usize, w: usize) -> Result<Self> {
        if h < 2 || w < 2 {
            bail!("batch-norm + pool needs at least 2×2 pixels, got {h}×{w}");
        }
        if c == 0 {
            bail!("batch-norm + pool needs at least one channel");
        }
        Ok(Self { n, c, h, w })
    }
    pub fn plane(&self) -> usize {
        self.h * self.w
    }
    pub fn pooled(&self) -> (usize, usize) {
        (self.h / 2, self.w / 2)
    }
    pub fn pooled_len(&self) -> usize {
        let (ph, pw) = self.pooled();
        self.n * self.c * ph * pw
    }
}

/// Per-channel mean and biased variance over batch and pixels.
pub(crate) fn channel_stats(d: Dims, x: &[f32]) -> (Vec<f32>, Vec<f32>) {
    let plane = d.plane();
    let zero = || vec![[0f64; 2]; d.c];
    let per_image: Vec<_> = x
        .par_chunks_exact(d.c * plane)
        .map(|image| {
            let mut acc = zero();
            add_image_stats(&mut acc, image, plane);
            acc
        })
        .collect();
    let sums = in_image_order(per_image, zero());
    let m = (d.n * plane) as f64;
    sums.iter()
        .map(|[s, ss]| {
            let mean = s / m;
            (mean as f32, (ss / m - mean * mean).max(0.0) as f32)
        })
        .unzip()
}

/// Adds one image's pixels to each channel's running `[Σ v, Σ v²]` (f64; each `v²` of an
/// `f32` is exact), pixel after pixel like one running sum per channel: that order fixes the
/// f64 rounding and with it the bits of trained weights (summing in lanes instead changed a
/// ReLU network's weights). Four channels go side by side, so their chains of dependent adds
/// overlap.
fn add_image_stats(acc: &mut [[f64; 2]], image: &[f32], plane: usize) {
    for (accs, planes) in acc.chunks_mut(4).zip(image.chunks(4 * plane)) {
        if let [a0, a1, a2, a3] = &mut *accs {
            let (p0, rest) = planes.split_at(plane);
            let (p1, rest) = rest.split_at(plane);
            let (p2, p3) = rest.split_at(plane);
            for (((&v0, &v1), &v2), &v3) in p0.iter().zip(p1).zip(p2).zip(p3) {
                for (a, v) in [
                    (&mut *a0, v0),
                    (&mut *a1, v1),
                    (&mut *a2, v2),
                    (&mut *a3, v3),
                ] {
                    let v = f64::from(v);
                    a[0] += v;
                    a[1] += v * v;
                }
            }
        } else {
            for (a, p) in accs.iter_mut().zip(planes.chunks_exact(plane)) {
                for &v in p {
                    let v = f64::from(v);
                    a[0] += v;
                    a[1] += v * v;
                }
            }
        }
    }
}

/// The batch's per-channel `[f64; 2]` sums from each image's, added in image order onto
/// `zero`: whichever thread summed which image, the same bits (a rayon fold's parts follow
/// its work stealing).
fn in_image_order(per_image: Vec<Vec<[f64; 2]>>, zero: Vec<[f64; 2]>) -> Vec<[f64; 2]> {
    per_image.into_iter().fold(zero, |mut total, image| {
        for (t, i) in total.iter_mut().zip(image) {
            t[0] += i[0];
            t[1] += i[1];
        }
        total
    })
}

/// `y = maxpool2(act(x · scale[c] + shift[c]))`, an odd last row or column dropped.
pub(crate) fn forward(
    d: Dims,
    x: &[f32],
    scale: &[f32],
    shift: &[f32],
    act: Activation,
) -> Vec<f32> {
    let (ph, pw) = d.pooled();
    let mut y = vec![0f32; d.pooled_len()];
    #[cfg_attr(not(target_arch = "x86_64"), allow(unused_variables))]
    let avx2 = has_avx2();
    y.par_chunks_exact_mut(d.c * ph * pw)
        .zip(x.par_chunks_exact(d.c * d.plane()))
        .for_each(|(yi, xi)| {
            #[cfg(target_arch = "x86_64")]
            if avx2 {
                // SAFETY: the CPU has AVX2.
                unsafe { forward_image_avx2(d, xi, (scale, shift), act, yi) };
                return;
            }
            forward_image(d, xi, (scale, shift), act, yi);
        });
    y
}

/// [`forward`] of one image `xi` into `yi`.
#[inline(always)]
fn forward_image(
    d: Dims,
    xi: &[f32],
    (scale, shift): (&[f32], &[f32]),
    act: Activation,
    yi: &mut [f32],
) {
    let (ph, pw) = d.pooled();
    for ((yc, xc), (&s, &b)) in yi
        .chunks_exact_mut(ph * pw)
        .zip(xi.chunks_exact(d.plane()))
        .zip(scale.iter().zip(shift))
    {
        for (r, out) in yc.chunks_exact_mut(pw).enumerate() {
            let top = xc[2 * r * d.w..][..2 * pw].chunks_exact(2);
            let bottom = xc[(2 * r + 1) * d.w..][..2 * pw].chunks_exact(2);
            for ((o, t), u) in out.iter_mut().zip(top).zip(bottom) {
                let m = (t[0] * s + b)
                    .max(t[1] * s + b)
                    .max(u[0] * s + b)
                    .max(u[1] * s + b);
                // Both activations are monotonic: pool first, activate once.
                *o = act.apply(m);
            }
        }
    }
}

/// [`forward_image`] compiled for AVX2.
///
/// # Safety
/// The CPU must support AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn forward_image_avx2(
    d: Dims,
    xi: &[f32],
    affine: (&[f32], &[f32]),
    act: Activation,
    yi: &mut [f32],
) {
    forward_image(d, xi, affine, act, yi);
}

/// Per-channel constants of one training-mode call: `z = x · scale + shift` with
/// `scale = γ·σ⁻¹`, `shift = β − μ·scale`.
#[derive(Debug, Clone)]
pub(crate) struct Affine {
    pub mean: Vec<f32>,
    pub invstd: Vec<f32>,
    pub scale: Vec<f32>,
    pub shift: Vec<f32>,
}

impl Affine {
    /// From the batch statistics, `γ`, `β` and the variance epsilon.
    pub fn new(mean: Vec<f32>, var: &[f32], gamma: &[f32], beta: &[f32], eps: f32) -> Self {
        let invstd: Vec<f32> = var.iter().map(|v| 1.0 / (v + eps).sqrt()).collect();
        let scale: Vec<f32> = gamma.iter().zip(&invstd).map(|(g, i)| g * i).collect();
        let shift = (0..mean.len())
            .map(|c| beta[c] - mean[c] * scale[c])
            .collect();
        Self {
            mean,
            invstd,
            scale,
            shift,
        }
    }
}

/// The training-mode forward pass: batch statistics of `x`, the affine constants they give
/// with `gamma`, `beta` and `eps`, and `y = maxpool2(act(x · scale + shift))`. Returns `(y,
/// the constants, the biased batch variance)`.
pub(crate) fn train_forward(
    d: Dims,
    x: &[f32],
    (gamma, beta, eps): (&[f32], &[f32], f32),
    act: Activation,
) -> (Vec<f32>, Affine, Vec<f32>) {
    let (mean, var) = channel_stats(d, x);
    let affine = Affine::new(mean, &var, gamma, beta, eps);
    let y = forward(d, x, &affine.scale, &affine.shift, act);
    (y, affine, var)
}

/// Gradients of the training-mode block from its input `x`, output `y` and the output's
/// gradient `dy`: `(dx, dgamma, dbeta)` packed as one vector `[dx (n·c·h·w), dgamma (c),
/// dbeta (c)]`.
///
/// Two passes over `x`, one plane at a time so that the plane stays in cache: the first
/// sums dz and dz·x̂ per channel (dz lives at each window's maximum only), the second writes
/// dx = γ·σ⁻¹·(dz − mean(dz) − x̂·mean(dz·x̂)) everywhere, dz being 0 off the maxima. Each
/// pass first finds every window's maximum of the plane ([`window_maxima`]), in loops the
/// compiler vectorises (with AVX2 where the CPU has it: the same bits, see [`has_avx2`]).
pub(crate) fn backward(
    d: Dims,
    x: &[f32],
    y: &[f32],
    dy: &[f32],
    a: &Affine,
    act: Activation,
) -> Vec<f32> {
    let (ph, pw) = d.pooled();
    let (plane, pooled) = (d.plane(), ph * pw);
    let zero = || vec![[0f64; 2]; d.c];
    #[cfg_attr(not(target_arch = "x86_64"), allow(unused_variables))]
    let avx2 = has_avx2();
    // Pass 1: Σ dz and Σ dz·x̂ per channel.
    let sums = x
        .par_chunks_exact(d.c * plane)
        .zip(dy.par_chunks_exact(d.c * pooled))
        .zip(y.par_chunks_exact(d.c * pooled))
        .map(|((xi, dyi), yi)| {
            let mut acc = zero();
            let mut scratch = Scratch::new(pooled);
            for (c, ((xc, dyc), yc)) in xi
                .chunks_exact(plane)
                .zip(dyi.chunks_exact(pooled))
                .zip(yi.chunks_exact(pooled))
                .enumerate()
            {
                let plane = Plane {
                    d,
                    x: xc,
                    scale: a.scale[c],
                    shift: a.shift[c],
                };
                let normalise = (a.mean[c], a.invstd[c]);
                let (pooled, sums) = ((dyc, yc), &mut acc[c]);
                #[cfg(target_arch = "x86_64")]
                if avx2 {
                    // SAFETY: the CPU has AVX2.
                    unsafe { plane_sums_avx2(plane, act, pooled, normalise, &mut scratch, sums) };
                    continue;
                }
                plane_sums(plane, act, pooled, normalise, &mut scratch, sums);
            }
            acc
        })
        .collect::<Vec<_>>();
    let sums = in_image_order(sums, zero());
    // Pass 2: dx.
    let m = (d.n * plane) as f64;
    let mut out = Vec::with_capacity(d.n * d.c * plane + 2 * d.c);
    out.spare_capacity_mut()[..d.n * d.c * plane]
        .par_chunks_exact_mut(d.c * plane)
        .zip(x.par_chunks_exact(d.c * plane))
        .zip(dy.par_chunks_exact(d.c * pooled))
        .zip(y.par_chunks_exact(d.c * pooled))
        .for_each(|(((dxi, xi), dyi), yi)| {
            let mut scratch = Scratch::new(pooled);
            for (c, (((dxc, xc), dyc), yc)) in dxi
                .chunks_exact_mut(plane)
                .zip(xi.chunks_exact(plane))
                .zip(dyi.chunks_exact(pooled))
                .zip(yi.chunks_exact(pooled))
                .enumerate()
            {
                let plane = Plane {
                    d,
                    x: xc,
                    scale: a.scale[c],
                    shift: a.shift[c],
                };
                let means = ((sums[c][0] / m) as f32, (sums[c][1] / m) as f32);
                let constants = (a.scale[c], a.mean[c], a.invstd[c], means);
                #[cfg(target_arch = "x86_64")]
                if avx2 {
                    // SAFETY: the CPU has AVX2.
                    unsafe { plane_dx_avx2(plane, act, (dyc, yc), constants, &mut scratch, dxc) };
                    continue;
                }
                plane_dx(plane, act, (dyc, yc), constants, &mut scratch, dxc);
            }
        });
    // SAFETY: pass 2 wrote every one of the first n·c·h·w elements (each plane in full).
    unsafe { out.set_len(d.n * d.c * plane) };
    out.extend(sums.iter().map(|[_, sdzx]| *sdzx as f32));
    out.extend(sums.iter().map(|[sdz, _]| *sdz as f32));
    out
}

/// One channel's plane of the block's input and its affine constants.
#[derive(Clone, Copy)]
struct Plane<'a> {
    d: Dims,
    /// The plane, `h × w`.
    x: &'a [f32],
    scale: f32,
    shift: f32,
}

/// Per-window buffers of one plane, reused plane after plane.
struct Scratch {
    dz: Vec<f32>,
    picks: Vec<u32>,
    at_max: Vec<f32>,
}

impl Scratch {
    fn new(windows: usize) -> Self {
        Self {
            dz: vec![0.0; windows],
            picks: vec![0; windows],
            at_max: vec![0.0; windows],
        }
    }
}

/// Adds one plane's Σ dz and Σ dz·x̂ to `sums`, window after window (one running sum per
/// channel: see `add_image_stats`); `(mu, is)` are the channel's mean and σ⁻¹.
#[inline(always)]
fn plane_sums(
    p: Plane<'_>,
    act: Activation,
    (dy, y): (&[f32], &[f32]),
    (mu, is): (f32, f32),
    s: &mut Scratch,
    sums: &mut [f64; 2],
) {
    pooled_dz(act, dy, y, &mut s.dz);
    window_maxima(p, &mut s.picks, &mut s.at_max);
    for (&dz, &v) in s.dz.iter().zip(&s.at_max) {
        sums[0] += f64::from(dz);
        sums[1] += f64::from(dz * ((v - mu) * is));
    }
}

/// Writes one plane's dx: `k·(g − mean(dz) − (x − μ)·σ⁻¹·mean(dz·x̂))`, `g` the window's dz
/// at its maximum and 0 elsewhere (also on an odd last row or column, which no window
/// covers): first with `g = 0` everywhere, then again at each window's maximum. `constants`
/// are `(k = γ·σ⁻¹, μ, σ⁻¹, (mean(dz), mean(dz·x̂)))`.
#[inline(always)]
fn plane_dx(
    p: Plane<'_>,
    act: Activation,
    (dy, y): (&[f32], &[f32]),
    (k, mu, is, (mdz, mdzx)): (f32, f32, f32, (f32, f32)),
    s: &mut Scratch,
    dx: &mut [std::mem::MaybeUninit<f32>],
) {
    // `+ 0.0` turns −0 into +0, as adding the gradient to candle's zeroed accumulator does,
    // so the fused convolution block (which hands dx straight to the convolution's
    // backward) gives the same bits as the separate ops.
    let grad = |g: f32, v: f32| k * (g - mdz - (v - mu) * is * mdzx) + 0.0;
    for (out, &v) in dx.iter_mut().zip(p.x) {
        out.write(grad(0.0, v));
    }
    pooled_dz(act, dy, y, &mut s.dz);
    window_maxima(p, &mut s.picks, &mut s.at_max);
    let (w, pw) = (p.d.w, p.d.pooled().1);
    let rows = s.picks.chunks_exact(pw).zip(s.dz.chunks_exact(pw));
    for (r, ((picks, dzs), maxima)) in rows.zip(s.at_max.chunks_exact(pw)).enumerate() {
        let top = 2 * r * w;
        for (q, ((&pick, &dz), &at_max)) in picks.iter().zip(dzs).zip(maxima).enumerate() {
            let at = top + (pick >> 1) as usize * w + 2 * q + (pick & 1) as usize;
            dx[at].write(grad(dz, at_max));
        }
    }
}

/// dz at each pooled pixel: the output's gradient times the activation's slope there.
#[inline(always)]
fn pooled_dz(act: Activation, dy: &[f32], y: &[f32], dz: &mut [f32]) {
    for ((dz, &g), &out) in dz.iter_mut().zip(dy).zip(y) {
        *dz = g * act.slope_at_output(out);
    }
}

/// For each 2×2 window of a plane (window `o` = `r · w/2 + q`), which corner the max-pool
/// passed on (0..4, row-major: [`first_max`]) and the input there.
#[inline(always)]
fn window_maxima(p: Plane<'_>, picks: &mut [u32], at_max: &mut [f32]) {
    let (d, (ph, pw)) = (p.d, p.d.pooled());
    for r in 0..ph {
        let (top, bottom) = (2 * r * d.w, (2 * r + 1) * d.w);
        let rows = p.x[top..top + 2 * pw]
            .chunks_exact(2)
            .zip(p.x[bottom..bottom + 2 * pw].chunks_exact(2));
        let out = picks[r * pw..(r + 1) * pw]
            .iter_mut()
            .zip(&mut at_max[r * pw..(r + 1) * pw]);
        for ((t, b), (pick, at)) in rows.zip(out) {
            (*pick, *at) = first_max([t[0], t[1], b[0], b[1]], p.scale, p.shift);
        }
    }
}

/// Whether the CPU has AVX2 (then each plane's passes run compiled for it: plain `f32`
/// arithmetic only, no fused multiply-add — Rust never contracts `a * b + c` — so both
/// versions give the same bits).
#[inline(always)]
fn has_avx2() -> bool {
    #[cfg(target_arch = "x86_64")]
    return std::arch::is_x86_feature_detected!("avx2");
    #[cfg(not(target_arch = "x86_64"))]
    false
}

/// [`plane_sums`] compiled for AVX2.
///
/// # Safety
/// The CPU must support AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn plane_sums_avx2(
    p: Plane<'_>,
    act: Activation,
    pooled: (&[f32], &[f32]),
    normalise: (f32, f32),
    s: &mut Scratch,
    sums: &mut [f64; 2],
) {
    plane_sums(p, act, pooled, normalise, s, sums);
}

/// [`plane_dx`] compiled for AVX2.
///
/// # Safety
/// The CPU must support AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn plane_dx_avx2(
    p: Plane<'_>,
    act: Activation,
    pooled: (&[f32], &[f32]),
    constants: (f32, f32, f32, (f32, f32)),
    s: &mut Scratch,
    dx: &mut [std::mem::MaybeUninit<f32>],
) {
    plane_dx(p, act, pooled, constants, s, dx);
}

/// Which pixel of a 2×2 window (row-major) the max-pool passed on, and its input: the first
/// with the largest `x · scale + shift`, found as a running "strictly greater" search. The
/// comparisons are data-dependent and unpredictable, so the choices are bit masks, not
/// branches (the compiler turned plain `if`s into jumps here).
#[inline(always)]
fn first_max(window: [f32; 4], scale: f32, shift: f32) -> (u32, f32) {
    let (mut pick, mut best, mut at) = (0u32, window[0] * scale + shift, window[0].to_bits());
    for (k, &v) in (1u32..).zip(&window[1..]) {
        let z = v * scale + shift;
        let mask = all_ones_if(z > best);
        pick ^= (pick ^ k) & mask;
        at ^= (at ^ v.to_bits()) & mask;
        best = f32::from_bits(best.to_bits() ^ ((best.to_bits() ^ z.to_bits()) & mask));
    }
    (pick, f32::from_bits(at))
}

/// `u32::MAX` when `condition` holds, else 0.
#[inline(always)]
fn all_ones_if(condition: bool) -> u32 {
    u32::from(condition).wrapping_neg()
}
