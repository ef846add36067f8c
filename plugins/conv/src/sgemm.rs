//! The one `f32` GEMM every convolution kernel calls, summing its inner dimension in blocks
//! that do not depend on the host.
//!
//! The `gemm` crate sums a product's inner dimension `k` in blocks of `kc` (each block one
//! chain of fused multiply-adds per output, the blocks then added in order). For products
//! larger than 64 × 64 it sizes `kc` from the L1 data cache: 512 on a 32 KiB 8-way L1 (AMD
//! Zen 2–4), 1 024 on a 48 KiB 12-way one (AMD Zen 5, recent Intel Xeons). So a 64 × 64
//! network's second-layer kernel gradient (`k` = 32 × 32 positions) came out in other bits on
//! such hosts, and a retrain did not reproduce weights trained elsewhere. [`sgemm`] hands
//! `gemm` such a product in balanced blocks of at most [`K_BLOCK`] itself (what `gemm`
//! does on a 32 KiB L1), so that every host sums in the same blocks.

use gemm::Parallelism;

/// The most of the inner dimension summed as one chain: `gemm`'s smallest cache block.
pub(crate) const K_BLOCK: usize = 512;

/// A read-only strided matrix view: element `(i, j)` is `data[i * rs + j * cs]`.
#[derive(Clone, Copy)]
pub(crate) struct View<'a> {
    data: &'a [f32],
    rs: usize,
    cs: usize,
}

impl<'a> View<'a> {
    /// A row-major `[rows, cols]` matrix.
    pub(crate) fn row_major(data: &'a [f32], cols: usize) -> Self {
        Self {
            data,
            rs: cols,
            cs: 1,
        }
    }

    /// The transpose of a row-major `[rows, cols]` matrix, seen as `[cols, rows]`.
    pub(crate) fn transposed(data: &'a [f32], cols: usize) -> Self {
        Self {
            data,
            rs: 1,
            cs: cols,
        }
    }

    /// The columns from `start` on.
    fn cols_from(self, start: usize) -> Self {
        Self {
            data: &self.data[(start * self.cs).min(self.data.len())..],
            ..self
        }
    }

    /// The rows from `start` on.
    fn rows_from(self, start: usize) -> Self {
        Self {
            data: &self.data[(start * self.rs).min(self.data.len())..],
            ..self
        }
    }

    fn check(&self, rows: usize, cols: usize) {
        let last = (rows.saturating_sub(1)) * self.rs + (cols.saturating_sub(1)) * self.cs;
        assert!(
            rows == 0 || cols == 0 || last < self.data.len(),
            "tacpalm_conv: GEMM operand out of bounds"
        );
    }
}

/// The length of the blocks `k` is summed in for an `[m, k] × [k, n]` product: `k` itself
/// where `gemm` sums it in blocks that do not depend on the host (`k` ≤ [`K_BLOCK`]; at most
/// 64 × 64 outputs, blocks of 512 then the rest; a dot-product layout with at most 256
/// outputs, blocks of 1 024; a matrix-vector product), else `k` split evenly into
/// `⌈k / K_BLOCK⌉` blocks.
fn k_block(m: usize, n: usize, k: usize, lhs: View<'_>, rhs: View<'_>) -> usize {
    let dot_product_layout = lhs.cs == 1 && rhs.rs == 1 && m * n <= 16 * 16;
    let cache_blocked = m > 1 && n > 1 && (m > 64 || n > 64) && !dot_product_layout;
    if cache_blocked && k > K_BLOCK {
        k.div_ceil(k.div_ceil(K_BLOCK))
    } else {
        k
    }
}

/// `dst[m, n] (row-major) = (accumulate ? dst : 0) + lhs[m, k] × rhs[k, n]`, `k` summed in
/// host-independent blocks ([`k_block`]).
pub(crate) fn sgemm(
    (m, n, k): (usize, usize, usize),
    dst: &mut [f32],
    accumulate: bool,
    lhs: View<'_>,
    rhs: View<'_>,
    par: Parallelism,
) {
    assert!(
        dst.len() >= m * n,
        "tacpalm_conv: GEMM destination too small"
    );
    lhs.check(m, k);
    rhs.check(k, n);
    if m == 0 || n == 0 {
        return;
    }
    if k == 0 {
        if !accumulate {
            dst[..m * n].fill(0.0);
        }
        return;
    }
    let block = k_block(m, n, k, lhs, rhs);
    for start in (0..k).step_by(block) {
        let len = block.min(k - start);
        let (lhs, rhs) = (lhs.cols_from(start), rhs.rows_from(start));
        lhs.check(m, len);
        rhs.check(len, n);
        // SAFETY: the bounds of every operand were checked above (the largest offset each
        // view touches is inside its slice, `dst` holds m × n row-major elements), `dst` is a
        // unique borrow that cannot alias the shared `lhs`/`rhs` borrows, and `T = f32` is
        // supported.
        unsafe {
            gemm::gemm(
                m,
                n,
                len,
                dst.as_mut_ptr(),
                1,
                n as isize,
                accumulate || start > 0,
                lhs.data.as_ptr(),
                lhs.cs as isize,
                lhs.rs as isize,
                rhs.data.as_ptr(),
                rhs.cs as isize,
                rhs.rs as isize,
                1.0f32,
                1.0f32,
                false,
                false,
                false,
                par,
            );
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn data(len: usize, seed: u32) -> Vec<f32> {
        let mut s = seed.wrapping_mul(2_654_435_761).wrapping_add(12_345);
        (0..len)
            .map(|_| {
                s ^= s << 13;
                s ^= s >> 17;
                s ^= s << 5;
                s as f32 / u32::MAX as f32 - 0.5
            })
            .collect()
    }

    /// `lhs × rhs` as the blocks of `block` promise: one fused multiply-add chain per block
    /// and output, the blocks added in order.
    fn blocked_reference(
        (m, n, k): (usize, usize, usize),
        lhs: View<'_>,
        rhs: View<'_>,
        block: usize,
    ) -> Vec<f32> {
        let mut out = vec![0.0f32; m * n];
        for i in 0..m {
            for j in 0..n {
                let mut total = 0.0f32;
                for start in (0..k).step_by(block) {
                    let chain = (start..(start + block).min(k)).fold(0.0f32, |acc, p| {
                        lhs.data[i * lhs.rs + p * lhs.cs]
                            .mul_add(rhs.data[p * rhs.rs + j * rhs.cs], acc)
                    });
                    total = if start == 0 { chain } else { total + chain };
                }
                out[i * n + j] = total;
            }
        }
        out
    }

    /// Whether `gemm` runs its fused multiply-add kernels here.
    fn fused_kernels() -> bool {
        #[cfg(target_arch = "x86_64")]
        return std::arch::is_x86_feature_detected!("fma");
        #[cfg(not(target_arch = "x86_64"))]
        false
    }

    /// The products a 64 × 64 and a 128 × 128 network make that `gemm` sums in cache-sized
    /// blocks come out as balanced blocks of at most 512 promise, bit for bit, whatever this
    /// host's L1 (`gemm`'s x86 kernels are fused multiply-add chains; elsewhere the check is
    /// skipped).
    #[test]
    fn large_products_sum_in_host_independent_blocks() {
        if !fused_kernels() {
            return;
        }
        // (m, n, k, rhs transposed): a second-layer kernel gradient at 64 × 64 (16 channels)
        // and a fourth-layer forward product at 128 × 128 (the paper's widths).
        for (m, n, k, transposed, block) in [
            (16, 144, 1024, true, 512),
            (64, 256, 576, false, 288),
            (32, 288, 4096, true, 512),
        ] {
            let (a, b) = (data(m * k, 1), data(k * n, 2));
            let lhs = View::row_major(&a, k);
            let rhs = if transposed {
                View::transposed(&b, k)
            } else {
                View::row_major(&b, n)
            };
            assert_eq!(k_block(m, n, k, lhs, rhs), block, "{m}×{k}×{n}");
            let mut dst = vec![f32::NAN; m * n];
            sgemm((m, n, k), &mut dst, false, lhs, rhs, Parallelism::None);
            let want = blocked_reference((m, n, k), lhs, rhs, block);
            let same = dst
                .iter()
                .zip(&want)
                .filter(|(a, b)| a.to_bits() == b.to_bits());
            assert_eq!(same.count(), m * n, "{m}×{k}×{n}");
        }
    }

    /// Products that `gemm` blocks the same way on every host are handed over whole.
    #[test]
    fn host_independent_products_are_not_split() {
        let (a, b) = (vec![0.0f32; 64 * 4096], vec![0.0f32; 4096 * 288]);
        let (row, col) = (View::row_major(&a, 4096), View::transposed(&b, 4096));
        assert_eq!(k_block(16, 9, 4096, row, col), 4096, "dot-product layout");
        assert_eq!(
            k_block(64, 16, 576, row, View::row_major(&b, 16)),
            576,
            "64 × 64 outputs"
        );
        assert_eq!(k_block(32, 288, 512, row, col), 512, "k within one block");
        assert_eq!(k_block(1, 288, 4096, row, col), 4096, "matrix-vector");
    }

    /// Splitting accumulates onto `dst` when asked, like one call.
    #[test]
    fn split_products_accumulate() {
        let (m, n, k) = (16, 144, 1024);
        let (a, b) = (data(m * k, 3), data(k * n, 4));
        let (lhs, rhs) = (View::row_major(&a, k), View::transposed(&b, k));
        let mut once = vec![0.0f32; m * n];
        sgemm((m, n, k), &mut once, false, lhs, rhs, Parallelism::None);
        let mut twice = once.clone();
        sgemm((m, n, k), &mut twice, true, lhs, rhs, Parallelism::None);
        for (t, o) in twice.iter().zip(&once) {
            assert!((t - 2.0 * o).abs() <= 1e-5 * o.abs().max(1.0));
        }
    }
}
