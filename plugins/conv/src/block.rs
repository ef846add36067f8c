//! A whole convolution block — convolution with bias → batch norm → activation → 2×2
//! max-pool — as one candle op in training mode.
//!
//! Same arithmetic as [`Conv2d`] followed by [`BatchNormActPool`], call for call, but the
//! convolution's full-size output and its gradient (4× the block's output) stay inside the op
//! instead of becoming candle tensors: no allocation for them in the autograd graph, and no
//! zero-filled accumulator plus add pass for the gradient in candle's backward. Inference
//! runs the two layers as they are.

use std::sync::{Arc, Mutex};

use candle_core::{CpuStorage, CustomOp3, Layout, Module, Result, Shape, Tensor, bail};

use crate::bn_pool::{self, Activation, Affine, Dims};
use crate::geom::ConvGeom;
use crate::op::{f32_data, lock_state};
use crate::{BatchNormActPool, Conv2d, kernels};

/// A convolution followed by its fused batch norm → activation → max-pool, trained as one op.
#[derive(Debug, Clone)]
pub struct ConvBlock {
    conv: Conv2d,
    bn: BatchNormActPool,
}

impl ConvBlock {
    /// The block of `conv` (with a bias) and `bn` (as many channels as `conv` has outputs).
    pub fn new(conv: Conv2d, bn: BatchNormActPool) -> Self {
        Self { conv, bn }
    }

    /// Applies the block to NCHW `x`; `train` normalises with the batch's statistics (and
    /// updates the running ones), as [`BatchNormActPool::forward_t`].
    pub fn forward_t(&self, x: &Tensor, train: bool) -> Result<Tensor> {
        let Some(bias) = self
            .conv
            .bias()
            .filter(|_| train && self.conv.uses_fast_path(x))
        else {
            return self.bn.forward_t(&self.conv.forward(x)?, train);
        };
        crate::check_args(&[("input", x), ("bias", bias)])?;
        let (gamma, beta, eps, act) = self.bn.parts();
        let params = Tensor::cat(&[bias, gamma, beta], 0)?;
        let config = self.conv.config();
        let saved = Arc::new(Mutex::new(None));
        let op = TrainOp {
            padding: config.padding,
            stride: config.stride,
            act,
            eps: eps as f32,
            saved: saved.clone(),
        };
        let y = x
            .contiguous()?
            .apply_op3(&self.conv.weight().contiguous()?, &params, op)?;
        let saved = lock_state(&saved, STATE)?
            .clone()
            .ok_or_else(|| candle_core::Error::Msg("forward kept no statistics".into()))?;
        let elements = saved.geom.n * saved.geom.oh * saved.geom.ow;
        self.bn
            .record_batch(&saved.affine.mean, &saved.var, elements)?;
        Ok(y)
    }
}

/// What [`lock_state`] calls the kept state in an error.
const STATE: &str = "convolution block state";

/// What the forward call keeps for the backward one.
#[derive(Clone)]
struct Saved {
    geom: ConvGeom,
    /// The convolution's output, `[n, c_out, oh, ow]`.
    conv_out: Arc<Vec<f32>>,
    /// The kernel the forward call used, `[c_out, c_in, kh, kw]`.
    kernel: Arc<Vec<f32>>,
    affine: Affine,
    /// The batch's biased variance per channel.
    var: Vec<f32>,
}

/// The training-mode block on `(x, kernel, [conv bias; γ; β])`.
struct TrainOp {
    padding: usize,
    stride: usize,
    act: Activation,
    eps: f32,
    saved: Arc<Mutex<Option<Saved>>>,
}

impl CustomOp3 for TrainOp {
    fn name(&self) -> &'static str {
        "tacpalm-conv-block"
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
        let dims = (l1.shape().dims4()?, l2.shape().dims4()?);
        let geom = ConvGeom::new(dims.0, dims.1, self.padding, self.stride)?;
        let (x, kernel) = (
            f32_data(s1, l1, self.name())?,
            f32_data(s2, l2, self.name())?,
        );
        let params = f32_data(s3, l3, self.name())?;
        if params.len() != 3 * geom.c_out {
            bail!("{}: parameters are not 3 × [{}]", self.name(), geom.c_out);
        }
        let (bias, rest) = params.split_at(geom.c_out);
        let (gamma, beta) = rest.split_at(geom.c_out);
        let d = Dims::new(geom.n, geom.c_out, geom.oh, geom.ow)?;
        let conv_out = kernels::forward(&geom, x, kernel, Some(bias));
        let (y, affine, var) =
            bn_pool::train_forward(d, &conv_out, (gamma, beta, self.eps), self.act);
        *lock_state(&self.saved, STATE)? = Some(Saved {
            geom,
            conv_out: Arc::new(conv_out),
            kernel: Arc::new(kernel.to_vec()),
            affine,
            var,
        });
        let (ph, pw) = d.pooled();
        Ok((CpuStorage::F32(y), Shape::from((d.n, d.c, ph, pw))))
    }

    fn bwd(
        &self,
        x: &Tensor,
        kernel: &Tensor,
        _params: &Tensor,
        res: &Tensor,
        grad_res: &Tensor,
    ) -> Result<(Option<Tensor>, Option<Tensor>, Option<Tensor>)> {
        let saved = lock_state(&self.saved, STATE)?
            .clone()
            .ok_or_else(|| candle_core::Error::Msg("backward before forward".into()))?;
        let g = saved.geom;
        let op = GradOp {
            act: self.act,
            input_grad: x.track_op(),
            kernel_grad: kernel.track_op(),
            saved,
        };
        let packed = x.apply_op3_no_bwd(&res.contiguous()?, &grad_res.contiguous()?, &op)?;
        let mut at = 0;
        let mut take = |wanted: bool, len: usize| -> Result<Option<Tensor>> {
            if !wanted {
                return Ok(None);
            }
            at += len;
            packed.narrow(0, at - len, len).map(Some)
        };
        let dx = take(op.input_grad, g.n * g.in_len())?;
        let dk = take(op.kernel_grad, g.kernel_len())?;
        let dparams = take(true, 3 * g.c_out)?;
        let shaped = |t: Option<Tensor>, shape: (usize, usize, usize, usize)| {
            t.map(|t| t.reshape(shape)).transpose()
        };
        Ok((
            shaped(dx, (g.n, g.c_in, g.h, g.w))?,
            shaped(dk, (g.c_out, g.c_in, g.kh, g.kw))?,
            dparams,
        ))
    }
}

/// The block's gradients on `(x, y, grad_y)`, packed as `[dx (when asked), dkernel (when
/// asked), dbias, dγ, dβ]`.
struct GradOp {
    act: Activation,
    input_grad: bool,
    kernel_grad: bool,
    saved: Saved,
}

impl CustomOp3 for GradOp {
    fn name(&self) -> &'static str {
        "tacpalm-conv-block-grad"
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
        let s = &self.saved;
        let g = &s.geom;
        let d = Dims::new(g.n, g.c_out, g.oh, g.ow)?;
        let x = f32_data(s1, l1, self.name())?;
        let (y, dy) = (
            f32_data(s2, l2, self.name())?,
            f32_data(s3, l3, self.name())?,
        );
        if x.len() != g.n * g.in_len() || y.len() != d.pooled_len() || dy.len() != y.len() {
            bail!(
                "{}: gradient does not match the forward shapes",
                self.name()
            );
        }
        let bn_grads = bn_pool::backward(d, &s.conv_out, y, dy, &s.affine, self.act);
        let (dconv, dgamma_dbeta) = bn_grads.split_at(g.n * g.out_len());
        let mut out = if self.input_grad {
            kernels::grad_input(g, &s.kernel, dconv)
        } else {
            Vec::new()
        };
        if self.kernel_grad {
            out.extend(kernels::grad_kernel(g, x, dconv));
        }
        out.extend(kernels::grad_bias(g, dconv));
        out.extend_from_slice(dgamma_dbeta);
        let len = out.len();
        Ok((CpuStorage::F32(out), Shape::from(len)))
    }
}

#[cfg(test)]
mod tests;
