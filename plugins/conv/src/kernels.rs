//! The three convolution kernels (forward, grad wrt input, grad wrt kernel) on plain `f32`
//! slices, as im2col/col2im + GEMM, with the threading policy.

use std::cell::RefCell;
use std::sync::OnceLock;

use gemm::Parallelism;
use rayon::prelude::*;

use crate::geom::ConvGeom;
use crate::im2col::{col2im_add, im2col};
use crate::sgemm::{View, sgemm};

/// How a call spreads over threads.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Plan {
    /// Images in parallel on rayon's global pool, one single-threaded GEMM per image.
    Batch,
    /// Images one after the other, each GEMM split over this many rayon threads (only when
    /// forced with `TACPALM_CONV_THREADING=gemm`; see [`plan`]).
    Gemm(usize),
    /// Everything on the calling thread.
    Serial,
}

/// `TACPALM_CONV_THREADING` (`auto` | `batch` | `gemm` | `serial`), read once.
fn forced_plan() -> Option<&'static str> {
    static FORCED: OnceLock<Option<&'static str>> = OnceLock::new();
    *FORCED.get_or_init(
        || match std::env::var("TACPALM_CONV_THREADING").ok().as_deref() {
            Some("batch") => Some("batch"),
            Some("gemm") => Some("gemm"),
            Some("serial") => Some("serial"),
            _ => None,
        },
    )
}

/// Candle's thread count, asked once: candle works it out anew on every call (on Linux by
/// reading `/proc/cpuinfo`), which cost more than a single frame's convolution.
fn thread_count() -> usize {
    static THREADS: OnceLock<usize> = OnceLock::new();
    *THREADS.get_or_init(candle_core::utils::get_num_threads)
}

/// Picks the threading for a batch of `n` images with candle's thread count.
fn plan(n: usize) -> Plan {
    let threads = thread_count();
    match forced_plan() {
        Some("serial") => return Plan::Serial,
        Some("batch") if threads > 1 => return Plan::Batch,
        Some("gemm") if threads > 1 => return Plan::Gemm(threads),
        _ => {}
    }
    if threads > 1 && n >= threads {
        Plan::Batch
    } else {
        // Fewer images than threads (a single frame at inference): splitting each GEMM
        // over the pool cost more in hand-overs than it saved at these sizes (one 64×64
        // frame through the shipped network: 0.53–0.63 ms serial, 1.15–1.36 ms split;
        // BENCHMARKS.md), so such a batch runs on the calling thread.
        Plan::Serial
    }
}

impl Plan {
    /// The GEMM parallelism used inside one image's work.
    fn inner(self) -> Parallelism {
        match self {
            Plan::Gemm(t) => Parallelism::Rayon(t),
            Plan::Batch | Plan::Serial => Parallelism::None,
        }
    }
}

thread_local! {
    /// Per-thread im2col scratch buffer, grown on demand and reused across calls.
    static SCRATCH: RefCell<Vec<f32>> = const { RefCell::new(Vec::new()) };
}

/// Runs `f` on a scratch slice of `len` floats (contents unspecified) from this thread's
/// reusable buffer; a fresh allocation is used if the buffer is already in use (re-entrant
/// call from a rayon work-stealing GEMM).
fn with_scratch<R>(len: usize, f: impl FnOnce(&mut [f32]) -> R) -> R {
    SCRATCH.with(|cell| match cell.try_borrow_mut() {
        Ok(mut buf) => {
            if buf.len() < len {
                buf.resize(len, 0.0);
            }
            f(&mut buf[..len])
        }
        Err(_) => f(&mut vec![0.0; len]),
    })
}

/// Forward convolution of one image: `out[c_out, P] = kernel[c_out, K] × col[K, P]`, added
/// onto what `out` holds when `accumulate` (each row's bias), else overwriting it.
fn forward_image(
    g: &ConvGeom,
    x: &[f32],
    kernel: &[f32],
    accumulate: bool,
    out: &mut [f32],
    par: Parallelism,
) {
    let (k, p) = (g.k_len(), g.p_len());
    let dims = (g.c_out, p, k);
    let lhs = View::row_major(kernel, k);
    if g.is_pointwise() {
        sgemm(dims, out, accumulate, lhs, View::row_major(x, p), par);
    } else {
        with_scratch(k * p, |col| {
            im2col(g, x, col);
            sgemm(dims, out, accumulate, lhs, View::row_major(col, p), par);
        });
    }
}

/// Grad wrt one input image: `dcol[K, P] = kernelᵀ[K, c_out] × dy[c_out, P]`, then col2im.
fn grad_input_image(g: &ConvGeom, kernel: &[f32], dy: &[f32], dx: &mut [f32], par: Parallelism) {
    let (k, p) = (g.k_len(), g.p_len());
    let dims = (k, p, g.c_out);
    let lhs = View::transposed(kernel, k);
    let rhs = View::row_major(dy, p);
    if g.is_pointwise() {
        sgemm(dims, dx, false, lhs, rhs, par);
    } else {
        with_scratch(k * p, |dcol| {
            sgemm(dims, dcol, false, lhs, rhs, par);
            col2im_add(g, dcol, dx);
        });
    }
}

/// Adds one image's kernel grad: `dw[c_out, K] (+)= dy[c_out, P] × colᵀ[P, K]`.
fn grad_kernel_image(
    g: &ConvGeom,
    x: &[f32],
    dy: &[f32],
    dw: &mut [f32],
    accumulate: bool,
    par: Parallelism,
) {
    let (k, p) = (g.k_len(), g.p_len());
    let dims = (g.c_out, k, p);
    let lhs = View::row_major(dy, p);
    if g.is_pointwise() {
        sgemm(dims, dw, accumulate, lhs, View::transposed(x, p), par);
    } else {
        with_scratch(k * p, |col| {
            im2col(g, x, col);
            sgemm(dims, dw, accumulate, lhs, View::transposed(col, p), par);
        });
    }
}

/// Forward convolution of a batch.
///
/// `x` is `[n, c_in, h, w]`, `kernel` `[c_out, c_in, kh, kw]`, both contiguous; returns
/// `[n, c_out, oh, ow]` contiguous.
/// `bias`, when given, is `[c_out]`.
pub(crate) fn forward(g: &ConvGeom, x: &[f32], kernel: &[f32], bias: Option<&[f32]>) -> Vec<f32> {
    forward_with(plan(g.n), g, x, kernel, bias)
}

fn forward_with(
    plan: Plan,
    g: &ConvGeom,
    x: &[f32],
    kernel: &[f32],
    bias: Option<&[f32]>,
) -> Vec<f32> {
    // With a bias, every row starts at it, written once (not zeroed first), and the GEMMs
    // add onto it; without, they overwrite zeros.
    let (mut out, biased) = match bias {
        Some(bias) => {
            let mut out = Vec::with_capacity(g.n * g.out_len());
            for _ in 0..g.n {
                for &b in bias {
                    out.extend(std::iter::repeat_n(b, g.p_len()));
                }
            }
            (out, true)
        }
        None => (vec![0.0f32; g.n * g.out_len()], false),
    };
    if out.is_empty() {
        return out;
    }
    match plan {
        Plan::Batch => {
            let par_chunks = out
                .par_chunks_exact_mut(g.out_len())
                .zip(x.par_chunks_exact(g.in_len()));
            par_chunks
                .for_each(|(o, xi)| forward_image(g, xi, kernel, biased, o, Parallelism::None));
        }
        Plan::Gemm(_) | Plan::Serial => {
            let chunks = out
                .chunks_exact_mut(g.out_len())
                .zip(x.chunks_exact(g.in_len()));
            chunks.for_each(|(o, xi)| forward_image(g, xi, kernel, biased, o, plan.inner()));
        }
    }
    out
}

/// Gradient wrt the input, `[n, c_in, h, w]`, from `dy` `[n, c_out, oh, ow]` and the kernel.
pub(crate) fn grad_input(g: &ConvGeom, kernel: &[f32], dy: &[f32]) -> Vec<f32> {
    grad_input_with(plan(g.n), g, kernel, dy)
}

fn grad_input_with(plan: Plan, g: &ConvGeom, kernel: &[f32], dy: &[f32]) -> Vec<f32> {
    let mut dx = vec![0.0f32; g.n * g.in_len()];
    if dx.is_empty() || g.p_len() == 0 {
        return dx;
    }
    match plan {
        Plan::Batch => {
            let par_chunks = dx
                .par_chunks_exact_mut(g.in_len())
                .zip(dy.par_chunks_exact(g.out_len()));
            par_chunks.for_each(|(d, dyi)| grad_input_image(g, kernel, dyi, d, Parallelism::None));
        }
        Plan::Gemm(_) | Plan::Serial => {
            let chunks = dx
                .chunks_exact_mut(g.in_len())
                .zip(dy.chunks_exact(g.out_len()));
            chunks.for_each(|(d, dyi)| grad_input_image(g, kernel, dyi, d, plan.inner()));
        }
    }
    dx
}

/// Gradient wrt the kernel, `[c_out, c_in, kh, kw]`, from the input `x` and `dy`, summed
/// over the batch.
pub(crate) fn grad_kernel(g: &ConvGeom, x: &[f32], dy: &[f32]) -> Vec<f32> {
    grad_kernel_with(plan(g.n), g, x, dy)
}

fn grad_kernel_with(plan: Plan, g: &ConvGeom, x: &[f32], dy: &[f32]) -> Vec<f32> {
    let klen = g.kernel_len();
    let (in_len, out_len) = (g.in_len(), g.out_len());
    if g.n == 0 || in_len == 0 || g.p_len() == 0 {
        return vec![0.0; klen];
    }
    // Accumulates images `range` into one fresh partial sum.
    let partial = |range: std::ops::Range<usize>, par: Parallelism| {
        let mut dw = vec![0.0f32; klen];
        for (i, b) in range.enumerate() {
            let xi = &x[b * in_len..(b + 1) * in_len];
            let dyi = &dy[b * out_len..(b + 1) * out_len];
            grad_kernel_image(g, xi, dyi, &mut dw, i > 0, par);
        }
        dw
    };
    // The batch's two halves (one for a single image), each summed image by image, then
    // added: the same bits whatever the thread count (the halves run in parallel under
    // `Batch`).
    let half = g.n.div_ceil(2);
    let halves = [0..half, half..g.n];
    let halves = halves.into_iter().filter(|r| !r.is_empty());
    let sums: Vec<Vec<f32>> = match plan {
        Plan::Batch => halves
            .collect::<Vec<_>>()
            .into_par_iter()
            .map(|r| partial(r, Parallelism::None))
            .collect(),
        Plan::Gemm(_) | Plan::Serial => halves.map(|r| partial(r, plan.inner())).collect(),
    };
    let mut iter = sums.into_iter();
    let mut total = iter.next().unwrap_or_else(|| vec![0.0; klen]);
    for s in iter {
        total.iter_mut().zip(&s).for_each(|(a, b)| *a += b);
    }
    total
}

/// Sum of a slice with eight independent lanes (vectorises, and is more accurate than one
/// running sum), returned in f64.
fn lane_sum(v: &[f32]) -> f64 {
    let mut lanes = [0.0f32; 8];
    let chunks = v.chunks_exact(8);
    let tail: f32 = chunks.remainder().iter().sum();
    for c in chunks {
        for (l, x) in lanes.iter_mut().zip(c) {
            *l += x;
        }
    }
    lanes.iter().map(|&l| f64::from(l)).sum::<f64>() + f64::from(tail)
}

/// Gradient wrt the bias, `[c_out]`: `dy` `[n, c_out, oh, ow]` summed over batch and pixels.
pub(crate) fn grad_bias(g: &ConvGeom, dy: &[f32]) -> Vec<f32> {
    let (p, out_len) = (g.p_len(), g.out_len());
    if out_len == 0 || p == 0 {
        return vec![0.0; g.c_out];
    }
    let image_sums = |img: &[f32]| -> Vec<f64> { img.chunks_exact(p).map(lane_sum).collect() };
    let per_image: Vec<Vec<f64>> = match plan(g.n) {
        Plan::Batch => dy.par_chunks_exact(out_len).map(image_sums).collect(),
        Plan::Gemm(_) | Plan::Serial => dy.chunks_exact(out_len).map(image_sums).collect(),
    };
    let mut total = vec![0.0f64; g.c_out];
    for sums in &per_image {
        total.iter_mut().zip(sums).for_each(|(a, b)| *a += b);
    }
    total.into_iter().map(|v| v as f32).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn data(len: usize, seed: f32) -> Vec<f32> {
        (0..len).map(|i| (i as f32 * seed).sin()).collect()
    }

    fn close(a: &[f32], b: &[f32]) -> bool {
        let scale = b.iter().fold(0.0f32, |m, v| m.max(v.abs())).max(1e-12);
        a.len() == b.len() && a.iter().zip(b).all(|(x, y)| (x - y).abs() <= 1e-5 * scale)
    }

    /// Every threading plan gives the same bits, for batches below and above the pool size
    /// and for the pointwise (no im2col) path: the forward pass and the input gradient (each
    /// output element is one GEMM dot product in one order, whoever computes it) and the
    /// kernel gradient (the batch's two halves summed apart and added, on any thread count).
    #[test]
    fn all_plans_agree() {
        let plans = [Plan::Serial, Plan::Batch, Plan::Gemm(2), Plan::Gemm(3)];
        for (n, ci, co, hw, k, pad, s) in [
            (1, 3, 4, 9, 3, 1, 1),
            (5, 3, 4, 9, 3, 1, 1),
            (3, 2, 5, 7, 3, 0, 2),
            (4, 3, 2, 6, 1, 0, 1),
            (1, 16, 32, 32, 3, 1, 1),
        ] {
            let g = ConvGeom::new((n, ci, hw, hw), (co, ci, k, k), pad, s).expect("geometry");
            let x = data(n * g.in_len(), 0.31);
            let w = data(g.kernel_len(), 0.17);
            let dy = data(n * g.out_len(), 0.23);
            let b = data(co, 0.7);
            let y0 = forward_with(Plan::Serial, &g, &x, &w, None);
            let yb0 = forward_with(Plan::Serial, &g, &x, &w, Some(&b));
            let shifted: Vec<f32> = y0
                .iter()
                .enumerate()
                .map(|(i, v)| v + b[(i / g.p_len()) % co])
                .collect();
            assert!(close(&yb0, &shifted), "bias");
            let dx0 = grad_input_with(Plan::Serial, &g, &w, &dy);
            let dw0 = grad_kernel_with(Plan::Serial, &g, &x, &dy);
            for p in plans {
                assert_eq!(forward_with(p, &g, &x, &w, None), y0, "{p:?} forward");
                let yb = forward_with(p, &g, &x, &w, Some(&b));
                assert_eq!(yb, yb0, "{p:?} forward with bias");
                assert_eq!(grad_input_with(p, &g, &w, &dy), dx0, "{p:?} dx");
                assert_eq!(grad_kernel_with(p, &g, &x, &dy), dw0, "{p:?} dw");
            }
        }
    }
}
