//! Fast CPU 2-D convolution for candle.
//!
//! [`conv2d`] computes an NCHW × OIHW `f32` convolution on the CPU as im2col into a reusable
//! per-thread buffer followed by one GEMM per image (the `gemm` crate that candle's own
//! `matmul` uses), registered as a candle `CustomOp2` whose backward is GEMM-based too:
//! `grad_input = col2im(kernelᵀ × grad_output)` and
//! `grad_kernel = Σ_batch grad_output × im2col(input)ᵀ`, replacing candle's direct
//! `conv_transpose2d` backward; `loss.backward()` and the `candle_nn` optimizers work through
//! it. [`conv2d_with_bias`] also fuses a per-channel bias into the same pass (and its gradient
//! into a direct sum). Work is spread over candle's thread count
//! (`candle_core::utils::get_num_threads()`, asked once: `RAYON_NUM_THREADS`, else the physical
//! cores): images in parallel with single-threaded GEMMs when the batch has at least that
//! many images, otherwise on the calling thread (a single frame: splitting its small GEMMs cost
//! more than it saved); `TACPALM_CONV_THREADING=batch|gemm|serial` (read once) forces a
//! policy, `gemm` being one image at a time with a multi-threaded GEMM, for measurement.
//! Results are the same bits on every host and thread count, so that a retrain reproduces
//! shipped weights: the kernel gradient sums the batch's two halves apart, whatever the
//! threads; batch-norm sums are added image by image in order; and the GEMMs sum their
//! inner dimension in blocks of at most 512 themselves where `gemm` would size the blocks
//! from the L1 cache.
//! [`Conv2d`] (in [`nn`], built by [`nn::conv2d`] / [`nn::conv2d_no_bias`]) is a drop-in for
//! `candle_nn::Conv2d`. Any padding and stride are supported; dilation, groups, other dtypes
//! and devices are not (the layer falls back to candle's built-in conv for them, the
//! functions return an error).
//!
//! [`BatchNormActPool`] fuses what follows each convolution in a small CNN — batch norm, ELU or
//! ReLU, 2×2 max-pool — into one op each way (candle's versions take about a dozen
//! full-size passes and allocations forward and more backward); its per-plane loops are
//! written for the compiler to vectorise and compiled for AVX2 where the CPU has it (plain
//! `f32` arithmetic, so the same bits either way). Its gradients follow the
//! finite differences; candle 0.11's own max-pool backward scales the gradient by ¼ for a
//! unique maximum and misplaces it for odd sizes (see the tests). [`ConvBlock`] trains a
//! convolution and its batch norm → activation → pool as one op, so that the full-size
//! convolution output and its gradient never become candle tensors (same bits as the two
//! layers apart).
#![warn(missing_docs)]

mod block;
mod bn_pool;
mod geom;
mod im2col;
mod kernels;
pub mod nn;
mod op;
mod sgemm;

use candle_core::{DType, Error, Result, Tensor, bail};

pub use block::ConvBlock;
pub use bn_pool::{Activation, BatchNormActPool};
pub use candle_nn::Conv2dConfig;
pub use nn::Conv2d;

/// 2-D convolution, NCHW input `[n, c_in, h, w]`, OIHW kernel `[c_out, c_in, kh, kw]`, f32,
/// CPU; returns `[n, c_out, oh, ow]` with `oh = (h + 2 * padding - kh) / stride + 1` (same
/// for `ow`).
///
/// `padding` is the zero border added on each side and `stride` the step of the kernel,
/// both in pixels and the same in both directions; there is no dilation, no groups and no
/// bias (see [`conv2d_with_bias`], or use [`Conv2d`]). Non-contiguous arguments are made
/// contiguous first. Gradients flow to both `input` and `kernel` (see the crate docs).
///
/// ```
/// use candle_core::{Device, Tensor, Var};
/// let x = Tensor::randn(0f32, 1., (2, 1, 16, 16), &Device::Cpu)?;
/// let w = Var::randn(0f32, 0.1, (8, 1, 3, 3), &Device::Cpu)?;
/// let y = tacpalm_conv::conv2d(&x, w.as_tensor(), 1, 1)?;
/// assert_eq!(y.dims(), &[2, 8, 16, 16]);
/// let grads = y.sum_all()?.backward()?;
/// assert_eq!(grads.get(w.as_tensor()).map(|g| g.dims().to_vec()), Some(vec![8, 1, 3, 3]));
/// # Ok::<(), candle_core::Error>(())
/// ```
///
/// # Errors
/// A candle error when either tensor is not on the CPU, not `f32` or not 4-D, when the
/// channel counts differ, `stride` is 0, or the kernel is larger than the padded input.
pub fn conv2d(input: &Tensor, kernel: &Tensor, padding: usize, stride: usize) -> Result<Tensor> {
    check_args(&[("input", input), ("kernel", kernel)])?;
    geom::ConvGeom::new(input.dims4()?, kernel.dims4()?, padding, stride)?;
    let input = input.contiguous()?;
    let kernel = kernel.contiguous()?;
    input.apply_op2(&kernel, op::Conv2dOp { padding, stride })
}

/// [`conv2d`] plus an optional per-output-channel bias `[c_out]`, added inside the
/// convolution's own pass: `out[n, o, y, x] = conv(input, kernel)[n, o, y, x] + bias[o]`.
///
/// Same as `conv2d(..)?.broadcast_add(&bias.reshape((1, c_out, 1, 1))?)` but without the
/// extra full-size tensor pass forward and the broadcast reduction backward; the bias
/// gradient is computed by a direct per-channel sum. `None` is exactly [`conv2d`].
///
/// # Errors
/// As [`conv2d`], and when the bias is not a 1-D `f32` CPU tensor of length `c_out`.
pub fn conv2d_with_bias(
    input: &Tensor,
    kernel: &Tensor,
    bias: Option<&Tensor>,
    padding: usize,
    stride: usize,
) -> Result<Tensor> {
    let Some(bias) = bias else {
        return conv2d(input, kernel, padding, stride);
    };
    check_args(&[("input", input), ("kernel", kernel), ("bias", bias)])?;
    let g = geom::ConvGeom::new(input.dims4()?, kernel.dims4()?, padding, stride)?;
    if bias.dims() != [g.c_out] {
        bail!(
            "tacpalm_conv::conv2d_with_bias: bias has shape {:?}, expected [{}]",
            bias.dims(),
            g.c_out
        );
    }
    let input = input.contiguous()?;
    let kernel = kernel.contiguous()?;
    let bias = bias.contiguous()?;
    input.apply_op3(&kernel, &bias, op::Conv2dOp { padding, stride })
}

/// Errors unless every tensor is an `f32` tensor on the CPU.
fn check_args(args: &[(&str, &Tensor)]) -> Result<()> {
    for &(what, t) in args {
        if !t.device().is_cpu() {
            bail!(
                "tacpalm_conv::conv2d: the {what} is on {:?}; only the CPU is supported",
                t.device().location()
            );
        }
        if t.dtype() != DType::F32 {
            return Err(Error::UnsupportedDTypeForOp(t.dtype(), op::OP_NAME).bt());
        }
    }
    Ok(())
}
