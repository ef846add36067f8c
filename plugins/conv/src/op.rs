//! The candle custom ops: the convolution itself (with `bwd`) and its two gradient ops.

use candle_core::backend::BackendStorage;
use candle_core::{
    CpuStorage, CustomOp1, CustomOp2, CustomOp3, Error, Layout, Result, Shape, Tensor, bail,
};

use crate::geom::ConvGeom;
use crate::kernels;

/// Name used for the forward op in candle errors.
pub(crate) const OP_NAME: &str = "tacpalm-conv2d";

/// Locks the state a custom op keeps between its forward and backward calls, or a candle
/// error naming `what` if a panic poisoned it.
pub(crate) fn lock_state<'a, T>(
    state: &'a std::sync::Mutex<T>,
    what: &str,
) -> Result<std::sync::MutexGuard<'a, T>> {
    state
        .lock()
        .map_err(|_| candle_core::Error::Msg(format!("{what} lock poisoned")))
}

/// The contiguous `f32` data of a CPU storage, or a candle error naming `op`.
pub(crate) fn f32_data<'a>(s: &'a CpuStorage, l: &Layout, op: &'static str) -> Result<&'a [f32]> {
    let CpuStorage::F32(v) = s else {
        return Err(Error::UnsupportedDTypeForOp(s.dtype(), op).bt());
    };
    match l.contiguous_offsets() {
        Some((start, end)) => Ok(&v[start..end]),
        None => Err(Error::RequiresContiguous { op }.bt()),
    }
}

/// Forward convolution `conv(input [n, c_in, h, w], kernel [c_out, c_in, kh, kw])`; applied
/// to three tensors, `(input, kernel, bias [c_out])`, it adds a per-output-channel bias
/// inside the GEMM pass (no separate broadcast pass or reduction op).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Conv2dOp {
    /// Zero padding on every side, in pixels.
    pub padding: usize,
    /// Stride in both directions, in pixels.
    pub stride: usize,
}

/// The name of the biased form, in candle's errors.
const BIAS_OP_NAME: &str = "tacpalm-conv2d-bias";

impl Conv2dOp {
    /// The forward pass of either form (`bias`: the third tensor, if any).
    fn forward(
        &self,
        name: &'static str,
        (s1, l1): (&CpuStorage, &Layout),
        (s2, l2): (&CpuStorage, &Layout),
        bias: Option<(&CpuStorage, &Layout)>,
    ) -> Result<(CpuStorage, Shape)> {
        let g = ConvGeom::new(
            l1.shape().dims4()?,
            l2.shape().dims4()?,
            self.padding,
            self.stride,
        )?;
        let x = f32_data(s1, l1, name)?;
        let k = f32_data(s2, l2, name)?;
        let b = match bias {
            Some((s3, l3)) => {
                if l3.shape().dims1()? != g.c_out {
                    bail!("{name}: bias {:?} is not [{}]", l3.shape(), g.c_out);
                }
                Some(f32_data(s3, l3, name)?)
            }
            None => None,
        };
        let out = kernels::forward(&g, x, k, b);
        Ok((
            CpuStorage::F32(out),
            Shape::from((g.n, g.c_out, g.oh, g.ow)),
        ))
    }
}

impl CustomOp2 for Conv2dOp {
    fn name(&self) -> &'static str {
        OP_NAME
    }

    fn cpu_fwd(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
    ) -> Result<(CpuStorage, Shape)> {
        self.forward(OP_NAME, (s1, l1), (s2, l2), None)
    }

    /// Returns `(grad_input, grad_kernel)`; see [`conv_grads`].
    fn bwd(
        &self,
        input: &Tensor,
        kernel: &Tensor,
        _res: &Tensor,
        grad_res: &Tensor,
    ) -> Result<(Option<Tensor>, Option<Tensor>)> {
        conv_grads(
            self.padding,
            self.stride,
            input,
            kernel,
            &grad_res.contiguous()?,
        )
    }
}

impl CustomOp3 for Conv2dOp {
    fn name(&self) -> &'static str {
        BIAS_OP_NAME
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
        self.forward(BIAS_OP_NAME, (s1, l1), (s2, l2), Some((s3, l3)))
    }

    /// Returns `(grad_input, grad_kernel, grad_bias)`, each only for an argument that takes
    /// part in autograd (see [`conv_grads`]).
    fn bwd(
        &self,
        input: &Tensor,
        kernel: &Tensor,
        bias: &Tensor,
        _res: &Tensor,
        grad_res: &Tensor,
    ) -> Result<(Option<Tensor>, Option<Tensor>, Option<Tensor>)> {
        let grad = grad_res.contiguous()?;
        let (gi, gk) = conv_grads(self.padding, self.stride, input, kernel, &grad)?;
        let gb = if bias.track_op() {
            Some(grad.apply_op1_no_bwd(&GradBiasOp)?)
        } else {
            None
        };
        Ok((gi, gk, gb))
    }
}

/// `(grad_input, grad_kernel)` of a convolution from the contiguous upstream gradient
/// `grad` `[n, c_out, oh, ow]`. A gradient is only computed for an argument that takes part
/// in autograd (`Tensor::track_op`); the other is `None`, so a plain input image costs no
/// input-gradient GEMM.
fn conv_grads(
    padding: usize,
    stride: usize,
    input: &Tensor,
    kernel: &Tensor,
    grad: &Tensor,
) -> Result<(Option<Tensor>, Option<Tensor>)> {
    let (_, _, h, w) = input.dims4()?;
    let (_, _, kh, kw) = kernel.dims4()?;
    let grad_input = if input.track_op() {
        let op = GradInputOp {
            padding,
            stride,
            h,
            w,
        };
        Some(grad.apply_op2_no_bwd(&kernel.contiguous()?, &op)?)
    } else {
        None
    };
    let grad_kernel = if kernel.track_op() {
        let op = GradKernelOp {
            padding,
            stride,
            kh,
            kw,
        };
        Some(input.contiguous()?.apply_op2_no_bwd(grad, &op)?)
    } else {
        None
    };
    Ok((grad_input, grad_kernel))
}

/// `grad_bias[c] = Σ_{n, y, x} grad_output[n, c, y, x]` on `grad_output`.
#[derive(Debug, Clone, Copy)]
struct GradBiasOp;

impl CustomOp1 for GradBiasOp {
    fn name(&self) -> &'static str {
        "tacpalm-conv2d-grad-bias"
    }

    fn cpu_fwd(&self, s: &CpuStorage, l: &Layout) -> Result<(CpuStorage, Shape)> {
        let (n, c_out, oh, ow) = l.shape().dims4()?;
        // Only n, c_out, oh, ow matter for the reduction: a 1×1 "convolution" of that output.
        let g = ConvGeom::new((n, 1, oh, ow), (c_out, 1, 1, 1), 0, 1)?;
        let dy = f32_data(s, l, self.name())?;
        Ok((
            CpuStorage::F32(kernels::grad_bias(&g, dy)),
            Shape::from(c_out),
        ))
    }
}

/// `grad_input = col2im(kernelᵀ × grad_output)` on `(grad_output, kernel)`.
#[derive(Debug, Clone, Copy)]
struct GradInputOp {
    padding: usize,
    stride: usize,
    /// Input height of the forward call, in pixels.
    h: usize,
    /// Input width of the forward call, in pixels.
    w: usize,
}

impl CustomOp2 for GradInputOp {
    fn name(&self) -> &'static str {
        "tacpalm-conv2d-grad-input"
    }

    fn cpu_fwd(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
    ) -> Result<(CpuStorage, Shape)> {
        let (n, c_out, oh, ow) = l1.shape().dims4()?;
        let kdims = l2.shape().dims4()?;
        let g = ConvGeom::new(
            (n, kdims.1, self.h, self.w),
            kdims,
            self.padding,
            self.stride,
        )?;
        if (g.c_out, g.oh, g.ow) != (c_out, oh, ow) {
            bail!(
                "{}: grad_output [{n}, {c_out}, {oh}, {ow}] does not match the forward geometry",
                self.name()
            );
        }
        let dy = f32_data(s1, l1, self.name())?;
        let k = f32_data(s2, l2, self.name())?;
        let dx = kernels::grad_input(&g, k, dy);
        Ok((CpuStorage::F32(dx), Shape::from((g.n, g.c_in, g.h, g.w))))
    }
}

/// `grad_kernel = Σ_batch grad_output × im2col(input)ᵀ` on `(input, grad_output)`.
#[derive(Debug, Clone, Copy)]
struct GradKernelOp {
    padding: usize,
    stride: usize,
    /// Kernel height, in pixels.
    kh: usize,
    /// Kernel width, in pixels.
    kw: usize,
}

impl CustomOp2 for GradKernelOp {
    fn name(&self) -> &'static str {
        "tacpalm-conv2d-grad-kernel"
    }

    fn cpu_fwd(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
    ) -> Result<(CpuStorage, Shape)> {
        let idims = l1.shape().dims4()?;
        let (n, c_out, oh, ow) = l2.shape().dims4()?;
        let kdims = (c_out, idims.1, self.kh, self.kw);
        let g = ConvGeom::new(idims, kdims, self.padding, self.stride)?;
        if (g.n, g.oh, g.ow) != (n, oh, ow) {
            bail!(
                "{}: grad_output [{n}, {c_out}, {oh}, {ow}] does not match the forward geometry",
                self.name()
            );
        }
        let x = f32_data(s1, l1, self.name())?;
        let dy = f32_data(s2, l2, self.name())?;
        let dk = kernels::grad_kernel(&g, x, dy);
        Ok((CpuStorage::F32(dk), Shape::from(kdims)))
    }
}
