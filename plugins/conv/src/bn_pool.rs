//! Batch norm → activation → 2×2 max-pool as one fused candle op, forward and backward.
//!
//! The plain kernels work on NCHW `f32` slices and are parallel over images; the per-channel
//! reductions are accumulated in `f64`. The candle op keeps the batch statistics of its
//! forward call so that its backward and the layer's running statistics use the same values.

use std::sync::{Arc, Mutex};

use candle_core::{CpuStorage, CustomOp1, CustomOp3, Layout, Result, Shape, Tensor, Var, bail};
use rayon::prelude::*;

use crate::op::f32_data;

/// The activation between the batch norm and the pool.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Activation {
    /// Exponential linear unit, α = 1: `z` for `z > 0`, else `exp(z) − 1`.
    Elu,
    /// Rectified linear unit: `max(z, 0)`.
    Relu,
}

impl Activation {
    #[inline]
    fn apply(self, z: f32) -> f32 {
        match self {
            Activation::Elu if z > 0.0 => z,
            Activation::Elu => z.exp_m1(),
            Activation::Relu => z.max(0.0),
        }
    }

    /// The derivative at the input that gave the output `a` (both are monotonic, and
    /// ELU's derivative below zero is `exp(z) = a + 1`), so no exponential is recomputed.
    #[inline]
    fn slope_at_output(self, a: f32) -> f32 {
        let below = match self {
            Activation::Elu => a + 1.0,
            Activation::Relu => 0.0,
        };
        if a > 0.0 { 1.0 } else { below }
    }
}

/// Sizes of one NCHW tensor.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Dims {
    n: usize,
    c: usize,
    h: usize,
    w: usize,
}

impl Dims {
    fn of(l: &Layout) -> Result<Self> {
        let (n, c, h, w) = l.shape().dims4()?;
        if h < 2 || w < 2 {
            bail!("batch-norm + pool needs at least 2×2 pixels, got {h}×{w}");
        }
        Ok(Self { n, c, h, w })
    }
    fn plane(&self) -> usize {
        self.h * self.w
    }
    fn pooled(&self) -> (usize, usize) {
        (self.h / 2, self.w / 2)
    }
    fn pooled_len(&self) -> usize {
        let (ph, pw) = self.pooled();
        self.n * self.c * ph * pw
    }
}

/// Per-channel mean and biased variance over batch and pixels.
pub(crate) fn channel_stats(d: Dims, x: &[f32]) -> (Vec<f32>, Vec<f32>) {
    let plane = d.plane();
    let zero = || vec![[0f64; 2]; d.c];
    let sums = x
        .par_chunks_exact(d.c * plane)
        .fold(zero, |mut acc, image| {
            for (a, p) in acc.iter_mut().zip(image.chunks_exact(plane)) {
                let [s, ss] = sum_and_squares(p);
                a[0] += s;
                a[1] += ss;
            }
            acc
        })
        .reduce(zero, add_sums);
    let m = (d.n * plane) as f64;
    sums.iter()
        .map(|[s, ss]| {
            let mean = s / m;
            (mean as f32, (ss / m - mean * mean).max(0.0) as f32)
        })
        .unzip()
}

/// Partial sums of the f64 reductions: this many interleaved accumulators, so that the adds
/// do not wait on each other and the compiler can vectorise them.
const LANES: usize = 8;

/// `[Σ v, Σ v²]` over `p`, in f64 (each `v²` of an `f32` is exact in f64).
fn sum_and_squares(p: &[f32]) -> [f64; 2] {
    let (mut s, mut ss) = ([0f64; LANES], [0f64; LANES]);
    let chunks = p.chunks_exact(LANES);
    let rest = chunks.remainder();
    for chunk in chunks {
        for ((s, ss), &v) in s.iter_mut().zip(&mut ss).zip(chunk) {
            let v = f64::from(v);
            *s += v;
            *ss += v * v;
        }
    }
    let mut total = [s.iter().sum::<f64>(), ss.iter().sum::<f64>()];
    for &v in rest {
        let v = f64::from(v);
        total[0] += v;
        total[1] += v * v;
    }
    total
}

/// `[Σ a, Σ b]` over two equally long slices, in f64.
fn sum_pair(a: &[f32], b: &[f32]) -> [f64; 2] {
    let (mut sa, mut sb) = ([0f64; LANES], [0f64; LANES]);
    let (ca, cb) = (a.chunks_exact(LANES), b.chunks_exact(LANES));
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (x, y) in ca.zip(cb) {
        for l in 0..LANES {
            sa[l] += f64::from(x[l]);
            sb[l] += f64::from(y[l]);
        }
    }
    let mut total = [sa.iter().sum::<f64>(), sb.iter().sum::<f64>()];
    for (&x, &y) in ra.iter().zip(rb) {
        total[0] += f64::from(x);
        total[1] += f64::from(y);
    }
    total
}

/// Adds per-channel `[f64; 2]` sums of two parts of the batch.
fn add_sums(mut a: Vec<[f64; 2]>, b: Vec<[f64; 2]>) -> Vec<[f64; 2]> {
    for (x, y) in a.iter_mut().zip(b) {
        x[0] += y[0];
        x[1] += y[1];
    }
    a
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
    y.par_chunks_exact_mut(d.c * ph * pw)
        .zip(x.par_chunks_exact(d.c * d.plane()))
        .for_each(|(yi, xi)| {
            for ((yc, xc), (&s, &b)) in yi
                .chunks_exact_mut(ph * pw)
                .zip(xi.chunks_exact(d.plane()))
                .zip(scale.iter().zip(shift))
            {
                for r in 0..ph {
                    let top = &xc[2 * r * d.w..];
                    let bottom = &xc[(2 * r + 1) * d.w..];
                    for q in 0..pw {
                        let m = (top[2 * q] * s + b)
                            .max(top[2 * q + 1] * s + b)
                            .max(bottom[2 * q] * s + b)
                            .max(bottom[2 * q + 1] * s + b);
                        // Both activations are monotonic: pool first, activate once.
                        yc[r * pw + q] = act.apply(m);
                    }
                }
            }
        });
    y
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

/// Gradients of the training-mode block from its input `x`, output `y` and the output's
/// gradient `dy`: `(dx, dgamma, dbeta)` packed as one vector `[dx (n·c·h·w), dgamma (c),
/// dbeta (c)]`.
///
/// Two passes over `x`, one plane at a time so that the plane stays in cache: the first
/// sums dz and dz·x̂ per channel (dz lives at each window's maximum only), the second writes
/// dx = γ·σ⁻¹·(dz − mean(dz) − x̂·mean(dz·x̂)) everywhere — first with dz = 0, then again at
/// each window's maximum. dx is written once and never read back.
pub(crate) fn backward(
    d: Dims,
    x: &[f32],
    y: &[f32],
    dy: &[f32],
    a: &Affine,
    act: Activation,
) -> Vec<f32> {
    let (plane, pooled) = (d.plane(), d.pooled_len() / (d.n * d.c).max(1));
    let zero = || vec![[0f64; 2]; d.c];
    // Pass 1: Σ dz and Σ dz·x̂ per channel.
    let sums = x
        .par_chunks_exact(d.c * plane)
        .zip(dy.par_chunks_exact(d.c * pooled))
        .zip(y.par_chunks_exact(d.c * pooled))
        .fold(zero, |mut acc, ((xi, dyi), yi)| {
            let (mut dz, mut dzx) = (vec![0f32; pooled], vec![0f32; pooled]);
            for (c, ((xc, dyc), yc)) in xi
                .chunks_exact(plane)
                .zip(dyi.chunks_exact(pooled))
                .zip(yi.chunks_exact(pooled))
                .enumerate()
            {
                pooled_dz(act, dyc, yc, &mut dz);
                for_each_window(d, xc, a.scale[c], a.shift[c], |o, _, at_max| {
                    dzx[o] = dz[o] * ((at_max - a.mean[c]) * a.invstd[c]);
                });
                let [sdz, sdzx] = sum_pair(&dz, &dzx);
                acc[c][0] += sdz;
                acc[c][1] += sdzx;
            }
            acc
        })
        .reduce(zero, add_sums);
    // Pass 2: dx everywhere, then at the maxima.
    let m = (d.n * plane) as f64;
    let mut out = Vec::with_capacity(d.n * d.c * plane + 2 * d.c);
    out.spare_capacity_mut()[..d.n * d.c * plane]
        .par_chunks_exact_mut(d.c * plane)
        .zip(x.par_chunks_exact(d.c * plane))
        .zip(dy.par_chunks_exact(d.c * pooled))
        .zip(y.par_chunks_exact(d.c * pooled))
        .for_each(|(((dxi, xi), dyi), yi)| {
            let mut dz = vec![0f32; pooled];
            for (c, (((dxc, xc), dyc), yc)) in dxi
                .chunks_exact_mut(plane)
                .zip(xi.chunks_exact(plane))
                .zip(dyi.chunks_exact(pooled))
                .zip(yi.chunks_exact(pooled))
                .enumerate()
            {
                let (k, mu, is) = (a.scale[c], a.mean[c], a.invstd[c]);
                let mdz = (sums[c][0] / m) as f32;
                let mdzx = (sums[c][1] / m) as f32;
                let grad = |g: f32, v: f32| k * (g - mdz - (v - mu) * is * mdzx);
                for (out, &v) in dxc.iter_mut().zip(xc) {
                    out.write(grad(0.0, v));
                }
                pooled_dz(act, dyc, yc, &mut dz);
                for_each_window(d, xc, a.scale[c], a.shift[c], |o, at, at_max| {
                    dxc[at].write(grad(dz[o], at_max));
                });
            }
        });
    // SAFETY: pass 2 wrote every one of the first n·c·h·w elements (each plane in full).
    unsafe { out.set_len(d.n * d.c * plane) };
    out.extend(sums.iter().map(|[_, sdzx]| *sdzx as f32));
    out.extend(sums.iter().map(|[sdz, _]| *sdz as f32));
    out
}

/// dz at each pooled pixel: the output's gradient times the activation's slope there.
fn pooled_dz(act: Activation, dy: &[f32], y: &[f32], dz: &mut [f32]) {
    for ((dz, &g), &out) in dz.iter_mut().zip(dy).zip(y) {
        *dz = g * act.slope_at_output(out);
    }
}

/// Calls `f(o, i, v)` for each 2×2 window of one plane `xc` (`o`: the window's pooled index,
/// `i`: the plane index of its maximum of `x · scale + shift`, `v`: the input there).
#[inline]
fn for_each_window(
    d: Dims,
    xc: &[f32],
    scale: f32,
    shift: f32,
    mut f: impl FnMut(usize, usize, f32),
) {
    let (ph, pw) = d.pooled();
    for r in 0..ph {
        let (top, bottom) = (2 * r * d.w, (2 * r + 1) * d.w);
        for q in 0..pw {
            let corners = [
                top + 2 * q,
                top + 2 * q + 1,
                bottom + 2 * q,
                bottom + 2 * q + 1,
            ];
            let (pick, at_max) = first_max(corners.map(|i| xc[i]), scale, shift);
            f(r * pw + q, corners[pick as usize], at_max);
        }
    }
}

/// Which pixel of a 2×2 window (row-major) the max-pool passed on, and its input: the first
/// with the largest `x · scale + shift`, found as a running "strictly greater" search. The
/// comparisons are data-dependent and unpredictable, so the choices are bit masks, not
/// branches (the compiler turned plain `if`s into jumps here).
#[inline]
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
#[inline]
fn all_ones_if(condition: bool) -> u32 {
    u32::from(condition).wrapping_neg()
}

/// What one training forward call keeps: its affine constants, the biased batch variance and
/// the elements per channel.
type Stats = (Affine, Vec<f32>, usize);

/// Training-mode block on `(x, gamma, beta)`, normalising with the batch's own statistics.
struct TrainOp {
    act: Activation,
    eps: f32,
    stats: Arc<Mutex<Option<Stats>>>,
}

impl TrainOp {
    fn saved(&self) -> Result<Stats> {
        self.stats
            .lock()
            .map_err(|_| candle_core::Error::Msg("batch statistics lock poisoned".into()))?
            .clone()
            .ok_or_else(|| candle_core::Error::Msg("backward before forward".into()))
    }
}

impl CustomOp3 for TrainOp {
    fn name(&self) -> &'static str {
        "tacpalm-batchnorm-act-pool"
    }

    fn cpu_fwd(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
        s3: &CpuStorage,
        l3: &Layout,
    ) -> Result<(CpuStorage, Shape)> {
        let d = Dims::of(l1)?;
        let x = f32_data(s1, l1, self.name())?;
        let gamma = f32_data(s2, l2, self.name())?;
        let beta = f32_data(s3, l3, self.name())?;
        if gamma.len() != d.c || beta.len() != d.c {
            bail!("{}: scale/shift are not [{}]", self.name(), d.c);
        }
        let (mean, var) = channel_stats(d, x);
        let affine = Affine::new(mean, &var, gamma, beta, self.eps);
        let y = forward(d, x, &affine.scale, &affine.shift, self.act);
        *self
            .stats
            .lock()
            .map_err(|_| candle_core::Error::Msg("batch statistics lock poisoned".into()))? =
            Some((affine, var, d.n * d.plane()));
        let (ph, pw) = d.pooled();
        Ok((CpuStorage::F32(y), Shape::from((d.n, d.c, ph, pw))))
    }

    fn bwd(
        &self,
        x: &Tensor,
        _gamma: &Tensor,
        _beta: &Tensor,
        res: &Tensor,
        grad_res: &Tensor,
    ) -> Result<(Option<Tensor>, Option<Tensor>, Option<Tensor>)> {
        let (affine, _, _) = self.saved()?;
        let op = GradOp {
            act: self.act,
            affine,
        };
        let packed = x.apply_op3_no_bwd(&res.contiguous()?, &grad_res.contiguous()?, &op)?;
        let (n, c, h, w) = x.dims4()?;
        let len = n * c * h * w;
        let dx = packed.narrow(0, 0, len)?.reshape((n, c, h, w))?;
        let dgamma = packed.narrow(0, len, c)?;
        let dbeta = packed.narrow(0, len + c, c)?;
        Ok((Some(dx), Some(dgamma), Some(dbeta)))
    }
}

/// The packed gradients on `(x, y, grad_y)`; see [`backward`].
struct GradOp {
    act: Activation,
    affine: Affine,
}

impl CustomOp3 for GradOp {
    fn name(&self) -> &'static str {
        "tacpalm-batchnorm-act-pool-grad"
    }

    fn cpu_fwd(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
        s3: &CpuStorage,
        l3: &Layout,
    ) -> Result<(CpuStorage, Shape)> {
        let d = Dims::of(l1)?;
        let x = f32_data(s1, l1, self.name())?;
        let y = f32_data(s2, l2, self.name())?;
        let dy = f32_data(s3, l3, self.name())?;
        if y.len() != d.pooled_len() || dy.len() != d.pooled_len() || self.affine.mean.len() != d.c
        {
            bail!(
                "{}: gradient does not match the forward shapes",
                self.name()
            );
        }
        let out = backward(d, x, y, dy, &self.affine, self.act);
        let len = out.len();
        Ok((CpuStorage::F32(out), Shape::from(len)))
    }
}

/// Inference-mode block on `x` with fixed per-channel scale and shift (no backward).
struct EvalOp {
    act: Activation,
    scale: Vec<f32>,
    shift: Vec<f32>,
}

impl CustomOp1 for EvalOp {
    fn name(&self) -> &'static str {
        "tacpalm-batchnorm-act-pool-eval"
    }

    fn cpu_fwd(&self, s: &CpuStorage, l: &Layout) -> Result<(CpuStorage, Shape)> {
        let d = Dims::of(l)?;
        if self.scale.len() != d.c {
            bail!(
                "{}: input has {} channels, not {}",
                self.name(),
                d.c,
                self.scale.len()
            );
        }
        let y = forward(
            d,
            f32_data(s, l, self.name())?,
            &self.scale,
            &self.shift,
            self.act,
        );
        let (ph, pw) = d.pooled();
        Ok((CpuStorage::F32(y), Shape::from((d.n, d.c, ph, pw))))
    }
}

/// Batch norm (per channel, learnt scale `weight` and shift `bias`, running statistics) →
/// activation → 2×2 max-pool, on NCHW `f32` CPU input `[n, c, h, w]` → `[n, c, h/2, w/2]`.
///
/// Same numbers as `candle_nn::BatchNorm` (momentum 0.1, unbiased running variance) followed
/// by the activation and `max_pool2d(2)`, and the same variable names (`weight`, `bias`,
/// `running_mean`, `running_var`), so weights saved from either load into the other.
#[derive(Debug, Clone)]
pub struct BatchNormActPool {
    weight: Tensor,
    bias: Tensor,
    running_mean: Var,
    running_var: Var,
    eps: f64,
    momentum: f64,
    act: Activation,
}

impl BatchNormActPool {
    /// The layer for `channels` channels with its variables under `vb` (created as 1, 0, 0
    /// and 1 when new), batch-norm `eps` added to the variance.
    pub fn new(
        channels: usize,
        eps: f64,
        act: Activation,
        vb: candle_nn::VarBuilder,
    ) -> Result<Self> {
        use candle_nn::Init;
        let running_mean = vb.get_with_hints(channels, "running_mean", Init::Const(0.))?;
        let running_var = vb.get_with_hints(channels, "running_var", Init::Const(1.))?;
        Ok(Self {
            weight: vb.get_with_hints(channels, "weight", Init::Const(1.))?,
            bias: vb.get_with_hints(channels, "bias", Init::Const(0.))?,
            running_mean: Var::from_tensor(&running_mean)?,
            running_var: Var::from_tensor(&running_var)?,
            eps,
            momentum: 0.1,
            act,
        })
    }

    /// Applies the block; `train` normalises with the batch's statistics (and updates the
    /// running ones), otherwise with the running statistics.
    pub fn forward_t(&self, x: &Tensor, train: bool) -> Result<Tensor> {
        crate::check_args(&[("input", x)])?;
        let x = x.contiguous()?;
        if !train {
            let gamma = self.weight.to_vec1::<f32>()?;
            let beta = self.bias.to_vec1::<f32>()?;
            let mean = self.running_mean.as_tensor().to_vec1::<f32>()?;
            let var = self.running_var.as_tensor().to_vec1::<f32>()?;
            let (scale, shift) = (0..gamma.len())
                .map(|c| {
                    let s = gamma[c] / (var[c] + self.eps as f32).sqrt();
                    (s, beta[c] - mean[c] * s)
                })
                .unzip();
            let op = EvalOp {
                act: self.act,
                scale,
                shift,
            };
            return x.apply_op1_no_bwd(&op);
        }
        let stats = Arc::new(Mutex::new(None));
        let op = TrainOp {
            act: self.act,
            eps: self.eps as f32,
            stats: stats.clone(),
        };
        let y = x.apply_op3(&self.weight, &self.bias, op)?;
        let (affine, var, m) = stats
            .lock()
            .map_err(|_| candle_core::Error::Msg("batch statistics lock poisoned".into()))?
            .clone()
            .ok_or_else(|| candle_core::Error::Msg("forward kept no statistics".into()))?;
        let unbias = m as f64 / (m as f64 - 1.0).max(1.0);
        self.update(&self.running_mean, &affine.mean, 1.0)?;
        self.update(&self.running_var, &var, unbias)?;
        Ok(y)
    }

    fn update(&self, running: &Var, batch: &[f32], factor: f64) -> Result<()> {
        let old = running.as_tensor().to_vec1::<f32>()?;
        let new: Vec<f32> = old
            .iter()
            .zip(batch)
            .map(|(&o, &b)| {
                ((1.0 - self.momentum) * f64::from(o) + self.momentum * factor * f64::from(b))
                    as f32
            })
            .collect();
        running.set(&Tensor::from_vec(new, batch.len(), running.device())?)
    }
}

#[cfg(test)]
mod tests;
