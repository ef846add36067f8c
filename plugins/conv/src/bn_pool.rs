//! Batch norm → activation → 2×2 max-pool as one fused candle op, forward and backward.
//!
//! The plain kernels (`kernels`) work on NCHW `f32` slices and are parallel over images; the
//! per-channel reductions are accumulated in `f64`. The candle op keeps the batch statistics
//! of its forward call so that its backward and the layer's running statistics use the same
//! values.

use std::sync::{Arc, Mutex};

use candle_core::{CpuStorage, CustomOp1, CustomOp3, Layout, Result, Shape, Tensor, Var, bail};

use crate::op::{f32_data, lock_state};

mod kernels;
pub(crate) use kernels::{Affine, Dims, backward, forward, train_forward};

/// The activation between the batch norm and the pool.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Activation {
    /// Exponential linear unit, α = 1: `z` for `z > 0`, else `exp(z) − 1`.
    Elu,
    /// Rectified linear unit: `max(z, 0)`.
    Relu,
}

impl Activation {
    #[inline(always)]
    pub(crate) fn apply(self, z: f32) -> f32 {
        match self {
            Activation::Elu if z > 0.0 => z,
            Activation::Elu => z.exp_m1(),
            Activation::Relu => z.max(0.0),
        }
    }

    /// The derivative at the input that gave the output `a` (both are monotonic, and
    /// ELU's derivative below zero is `exp(z) = a + 1`), so no exponential is recomputed.
    #[inline(always)]
    pub(crate) fn slope_at_output(self, a: f32) -> f32 {
        let below = match self {
            Activation::Elu => a + 1.0,
            Activation::Relu => 0.0,
        };
        if a > 0.0 { 1.0 } else { below }
    }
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
        lock_state(&self.stats, "batch statistics")?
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
        let (y, affine, var) = train_forward(d, x, (gamma, beta, self.eps), self.act);
        *lock_state(&self.stats, "batch statistics")? = Some((affine, var, d.n * d.plane()));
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
        let (affine, var, m) = lock_state(&stats, "batch statistics")?
            .clone()
            .ok_or_else(|| candle_core::Error::Msg("forward kept no statistics".into()))?;
        self.record_batch(&affine.mean, &var, m)?;
        Ok(y)
    }

    /// Scale `γ` and shift `β` (the variables `weight` and `bias`), the variance epsilon and
    /// the activation, for the fused convolution block.
    pub(crate) fn parts(&self) -> (&Tensor, &Tensor, f64, Activation) {
        (&self.weight, &self.bias, self.eps, self.act)
    }

    /// Moves the running statistics towards a training batch's mean and biased variance over
    /// `m` elements per channel.
    pub(crate) fn record_batch(&self, mean: &[f32], var: &[f32], m: usize) -> Result<()> {
        let unbias = m as f64 / (m as f64 - 1.0).max(1.0);
        self.update(&self.running_mean, mean, 1.0)?;
        self.update(&self.running_var, var, unbias)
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
