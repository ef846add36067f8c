//! SSIM of two 0/255 images — thresholded frames, the usual case — by table look-up.
//!
//! With pixel values `255·α`, `α ∈ {0, 1}`, every local moment follows from three filtered
//! maps in units of 255: `A = G∗α`, `B = G∗β`, `P = G∗(α∧β)` (since `α² = α`): μx = 255·A,
//! σx² = 255²·A(1 − A), σxy = 255²·(P − A·B), and the 255s cancel out of the SSIM formula.
//! The vertical pass of each map is one look-up per pixel in a table of the 11-tap Gaussian
//! over every 11-pixel bit pattern (each column's last 11 pixels slide through a 16-bit
//! word); the horizontal pass and the formula are as in the general kernel. The values stay
//! within [0, 1], so there is no cancellation to guard against: the result agrees with the
//! general kernel to ~1e-15. The second image is the reference frame, the same call after
//! call: its filtered map is kept and reused while its pixels are unchanged.

use super::{Fused, MulAdd, RADIUS, TAPS, filter11, gaussian_half_kernel, lane_sum};
#[cfg(target_arch = "x86_64")]
use tacpalm_core::VectorUnit;

/// Bit patterns of an 11-pixel window.
const PATTERNS: usize = 1 << TAPS;

/// Tables and buffers of the binary kernel; sized on first use, then reused.
#[derive(Debug, Clone, Default)]
pub(super) struct BinaryScratch {
    /// `table[m]`: the normalised 11-tap Gaussian summed over the set bits of `m`.
    table: Vec<f64>,
    /// Per column of each image, its last 11 pixels as bits: `[image][column]`.
    windows: Vec<u16>,
    /// Vertically filtered `A`, `B`, `P` of one row: `[map][column]`.
    vertical: Vec<f64>,
    /// `A` and `P` then horizontally filtered: `[map][output column]`.
    horizontal: Vec<f64>,
    /// The second image of the last call, its size, and its filtered map `B`
    /// (`[output row][output column]`).
    second: Vec<u8>,
    second_size: (usize, usize),
    second_filtered: Vec<f64>,
}

/// Whether every pixel of both images is 0 or 255.
pub(super) fn is_binary(a: &[u8], b: &[u8]) -> bool {
    let binary = |img: &[u8]| img.iter().fold(true, |ok, &v| ok & (v == 0 || v == 255));
    binary(a) && binary(b)
}

/// Sum of the SSIM map of two 0/255 images of `width × height` pixels (at least 11 each).
pub(super) fn ssim_sum(
    a: &[u8],
    b: &[u8],
    width: usize,
    height: usize,
    s: &mut BinaryScratch,
) -> f64 {
    #[cfg(target_arch = "x86_64")]
    match VectorUnit::detect() {
        // SAFETY: the CPU supports AVX-512 F and VL and FMA (`VectorUnit::Avx512`).
        VectorUnit::Avx512 => return unsafe { ssim_sum_avx512(a, b, width, height, s) },
        // SAFETY: the CPU supports AVX2 and FMA (`VectorUnit::Avx2Fma`).
        VectorUnit::Avx2Fma => return unsafe { ssim_sum_avx2_fma(a, b, width, height, s) },
        VectorUnit::Portable => {}
    }
    ssim_sum_with::<super::Unfused>(a, b, width, height, s, filter_row::<super::Unfused>)
}

/// [`ssim_sum`] compiled for AVX-512 (the same fused arithmetic as AVX2 + FMA, wider).
///
/// # Safety
/// The CPU must support AVX-512 F and VL and FMA.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512vl,avx2,fma")]
unsafe fn ssim_sum_avx512(
    a: &[u8],
    b: &[u8],
    width: usize,
    height: usize,
    s: &mut BinaryScratch,
) -> f64 {
    ssim_sum_with::<Fused>(a, b, width, height, s, |line, out, half| {
        // SAFETY: the CPU supports AVX2 and FMA (this function's contract).
        unsafe { filter_row_avx2_fma(line, out, half) }
    })
}

/// [`ssim_sum`] compiled for AVX2 + FMA.
///
/// # Safety
/// The CPU must support AVX2 and FMA.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn ssim_sum_avx2_fma(
    a: &[u8],
    b: &[u8],
    width: usize,
    height: usize,
    s: &mut BinaryScratch,
) -> f64 {
    ssim_sum_with::<Fused>(a, b, width, height, s, |line, out, half| {
        // SAFETY: the CPU supports AVX2 and FMA (this function's contract).
        unsafe { filter_row_avx2_fma(line, out, half) }
    })
}

/// [`ssim_sum`] with the multiply-adds of `M`; `filter` is the horizontal pass
/// ([`filter_row`] with the same `M`, or a kernel giving its bits).
#[inline(always)]
fn ssim_sum_with<M: MulAdd>(
    a: &[u8],
    b: &[u8],
    width: usize,
    height: usize,
    s: &mut BinaryScratch,
    filter: impl Fn(&[f64], &mut [f64], &[f64; RADIUS + 1]),
) -> f64 {
    let half = gaussian_half_kernel();
    if s.table.len() != PATTERNS {
        s.table = pattern_table(&half);
    }
    let out_w = width - 2 * RADIUS;
    s.windows.clear();
    s.windows.resize(2 * width, 0);
    s.vertical.resize(3 * width, 0.0);
    s.horizontal.resize(2 * out_w, 0.0);
    let pixels = width * height;
    let kept = s.second_size == (width, height) && s.second[..] == b[..pixels];
    s.second_filtered.resize((height - 2 * RADIUS) * out_w, 0.0);
    let (c1, c2) = (super::K1 * super::K1, super::K2 * super::K2);
    let mut total = 0.0;
    let rows = a
        .chunks_exact(width)
        .zip(b.chunks_exact(width))
        .take(height);
    for (r, (row_a, row_b)) in rows.enumerate() {
        let (wa, wb) = s.windows.split_at_mut(width);
        slide_windows(wa, row_a);
        slide_windows(wb, row_b);
        let Some(o) = r.checked_sub(2 * RADIUS) else {
            continue;
        };
        // vertical pass: one look-up a column and map (`B` only when not kept)
        let (va, rest) = s.vertical.split_at_mut(width);
        let (vb, vp) = rest.split_at_mut(width);
        // (a fixed-size table and masked indices: no bounds checks in the loops)
        let table: &[f64; PATTERNS] = s.table[..].try_into().expect("sized above");
        let look_up = |m: u16| table[usize::from(m) & (PATTERNS - 1)];
        for ((a, p), (&ma, &mb)) in va
            .iter_mut()
            .zip(vp.iter_mut())
            .zip(wa.iter().zip(wb.iter()))
        {
            *a = look_up(ma);
            *p = look_up(ma & mb);
        }
        let second = &mut s.second_filtered[o * out_w..(o + 1) * out_w];
        if !kept {
            for (v, &mb) in vb.iter_mut().zip(wb.iter()) {
                *v = look_up(mb);
            }
            filter(vb, second, &half);
        }
        // horizontal pass of `A` and `P`, and the formula
        let (ha, hp) = s.horizontal.split_at_mut(out_w);
        filter(va, ha, &half);
        filter(vp, hp, &half);
        total += formula_sum::<M>(ha, second, hp, c1, c2);
    }
    if !kept {
        s.second.clear();
        s.second.extend_from_slice(&b[..pixels]);
        s.second_size = (width, height);
    }
    total
}

/// The 11-tap Gaussian along `line` into `out` (`line.len() − 10` values).
#[inline(always)]
fn filter_row<M: MulAdd>(line: &[f64], out: &mut [f64], half: &[f64; RADIUS + 1]) {
    let taps: [&[f64]; TAPS] = std::array::from_fn(|k| &line[k..k + out.len()]);
    filter11::<M>(&taps, out, half);
}

/// [`filter_row`] with fused multiply-adds, eight outputs at a time: their 18 inputs in 15
/// overlapping loads (two four-lane outputs share seven of their eleven), where the compiler's
/// loop loads each output's eleven. The same fused operations in the same order, so the same
/// bits as [`filter_row::<Fused>`].
///
/// # Safety
/// The CPU must support AVX2 and FMA.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn filter_row_avx2_fma(line: &[f64], out: &mut [f64], half: &[f64; RADIUS + 1]) {
    use std::arch::x86_64::{
        __m256d, _mm256_add_pd, _mm256_fmadd_pd, _mm256_loadu_pd, _mm256_mul_pd, _mm256_set1_pd,
        _mm256_storeu_pd,
    };
    const BLOCK: usize = 8;
    let n = out.len().min(line.len().saturating_sub(2 * RADIUS));
    let h = half.map(|w| _mm256_set1_pd(w));
    // the 11-tap sum of the four outputs whose first input is `x[0]`
    let taps = |x: &[__m256d]| {
        let mut acc = _mm256_mul_pd(h[0], x[5]);
        for d in 1..=RADIUS {
            acc = _mm256_fmadd_pd(h[d], _mm256_add_pd(x[5 - d], x[5 + d]), acc);
        }
        acc
    };
    let blocks = n / BLOCK;
    for k in 0..blocks {
        let input = &line[BLOCK * k..][..BLOCK + 2 * RADIUS];
        let o = &mut out[BLOCK * k..][..BLOCK];
        // SAFETY: the 15 four-lane loads end at `input`'s 18th value, the two stores at
        // `o`'s 8th; the rest are register operations on AVX2 and FMA (the contract).
        unsafe {
            let x: [__m256d; BLOCK + 2 * RADIUS - 3] =
                std::array::from_fn(|i| _mm256_loadu_pd(input[i..].as_ptr()));
            _mm256_storeu_pd(o.as_mut_ptr(), taps(&x[..]));
            _mm256_storeu_pd(o[4..].as_mut_ptr(), taps(&x[4..]));
        }
    }
    let done = BLOCK * blocks;
    filter_row::<Fused>(&line[done..], &mut out[done..n], half);
}

/// Adds image row `row` to the column windows: each window keeps its column's last 11
/// pixels as bits, the newest in bit 0, set when white.
#[inline(always)]
fn slide_windows(windows: &mut [u16], row: &[u8]) {
    let mask = (PATTERNS - 1) as u16;
    for (w, &v) in windows.iter_mut().zip(row) {
        *w = (*w << 1 | u16::from(v >> 7)) & mask;
    }
}

/// Sum of the SSIM of one output row from its `A`, `B`, `P`; overwrites `a` with the values.
#[inline(always)]
fn formula_sum<M: MulAdd>(a: &mut [f64], b: &[f64], p: &[f64], c1: f64, c2: f64) -> f64 {
    // a plain map first (vectorises, the division included) ...
    for ((a, &b), &p) in a.iter_mut().zip(b).zip(p) {
        *a = ssim_pixel::<M>(*a, b, p, c1, c2);
    }
    // ... then a reduction
    lane_sum(a)
}

/// `table[m]` = Σ over the set bits `k` of `m` of the Gaussian weight at distance |k − 5|.
fn pattern_table(half: &[f64; RADIUS + 1]) -> Vec<f64> {
    (0..PATTERNS)
        .map(|m| {
            (0..TAPS)
                .filter(|k| m >> k & 1 == 1)
                .map(|k| half[k.abs_diff(RADIUS)])
                .sum()
        })
        .collect()
}

/// SSIM of one pixel from its local fractions of white `a`, `b` and of white in both `p`;
/// `c1`, `c2` are the stabilisers in units of the data range.
#[inline(always)]
fn ssim_pixel<M: MulAdd>(a: f64, b: f64, p: f64, c1: f64, c2: f64) -> f64 {
    let ab = a * b;
    let luminance = (M::madd(2.0, ab, c1), M::madd(a, a, M::madd(b, b, c1)));
    let contrast = (
        M::madd(2.0, p - ab, c2),
        M::madd(a, 1.0 - a, b * (1.0 - b)) + c2,
    );
    (luminance.0 * contrast.0) / (luminance.1 * contrast.1)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Deterministic 0/255 image with about `white` of its pixels white.
    fn binary_noise(w: usize, h: usize, seed: u64, white: f64) -> Vec<u8> {
        let mut s = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
        (0..w * h)
            .map(|_| {
                s ^= s << 13;
                s ^= s >> 7;
                s ^= s << 17;
                if ((s >> 11) as f64 / (1u64 << 53) as f64) < white {
                    255
                } else {
                    0
                }
            })
            .collect()
    }

    fn general(a: &[u8], b: &[u8], w: usize, h: usize) -> f64 {
        let img = |v: &[u8]| {
            image::GrayImage::from_raw(w as u32, h as u32, v.to_vec()).expect("size matches")
        };
        let (a, b) = (img(a), img(b));
        let mut s = super::super::SsimScratch::new();
        let job = s.job(&a, &b);
        super::super::run_kernel(&job, &mut s.buf)
    }

    #[test]
    fn agrees_with_the_general_kernel() {
        let mut s = BinaryScratch::default();
        for (w, h, white) in [
            (11, 11, 0.5),
            (128, 128, 0.3),
            (97, 33, 0.9),
            (40, 60, 0.02),
        ] {
            let (a, b) = (binary_noise(w, h, 1, white), binary_noise(w, h, 2, white));
            let count = ((w - 10) * (h - 10)) as f64;
            for (x, y) in [(&a, &b), (&a, &a), (&b, &a)] {
                let fast = ssim_sum(x, y, w, h, &mut s) / count;
                let slow = general(x, y, w, h) / count;
                assert!((fast - slow).abs() < 1e-12, "{w}×{h}: {fast} vs {slow}");
            }
        }
    }

    #[test]
    fn the_portable_build_agrees() {
        let (a, b) = (binary_noise(70, 50, 3, 0.4), binary_noise(70, 50, 4, 0.4));
        let mut s = BinaryScratch::default();
        let dispatched = ssim_sum(&a, &b, 70, 50, &mut s);
        let portable = ssim_sum_with::<super::super::Unfused>(
            &a,
            &b,
            70,
            50,
            &mut s,
            filter_row::<super::super::Unfused>,
        );
        assert!((dispatched - portable).abs() < 1e-10);
    }

    #[test]
    fn the_vector_units_agree_exactly() {
        #[cfg(target_arch = "x86_64")]
        if VectorUnit::detect() >= VectorUnit::Avx2Fma {
            let (a, b) = (
                binary_noise(128, 128, 5, 0.3),
                binary_noise(128, 128, 6, 0.3),
            );
            let mut s = BinaryScratch::default();
            let dispatched = ssim_sum(&a, &b, 128, 128, &mut s);
            // SAFETY: the CPU supports AVX2 and FMA, checked just above.
            let avx2 = unsafe { ssim_sum_avx2_fma(&a, &b, 128, 128, &mut s) };
            assert_eq!(dispatched.to_bits(), avx2.to_bits());
        }
    }

    #[test]
    fn the_blocked_filter_gives_the_fused_filters_bits() {
        #[cfg(target_arch = "x86_64")]
        if VectorUnit::detect() >= VectorUnit::Avx2Fma {
            let half = gaussian_half_kernel();
            let mut seed = 3u64;
            for len in [11, 18, 19, 26, 33, 128, 131] {
                let line: Vec<f64> = (0..len)
                    .map(|_| {
                        seed = seed.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1);
                        (seed >> 11) as f64 / (1u64 << 53) as f64
                    })
                    .collect();
                let (mut plain, mut blocked) = (vec![0.0; len - 10], vec![0.0; len - 10]);
                filter_row::<Fused>(&line, &mut plain, &half);
                // SAFETY: the CPU supports AVX2 and FMA, checked just above.
                unsafe { filter_row_avx2_fma(&line, &mut blocked, &half) };
                let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                assert_eq!(bits(&plain), bits(&blocked), "{len} inputs");
            }
        }
    }

    #[test]
    fn a_kept_reference_gives_the_same_sums() {
        let (a, b, c) = (
            binary_noise(60, 40, 7, 0.4),
            binary_noise(60, 40, 8, 0.4),
            binary_noise(60, 40, 9, 0.4),
        );
        let fresh = |x: &[u8], y: &[u8]| ssim_sum(x, y, 60, 40, &mut BinaryScratch::default());
        let mut s = BinaryScratch::default();
        for (x, y) in [(&a, &b), (&c, &b), (&a, &b), (&a, &c), (&b, &c), (&c, &a)] {
            let kept = ssim_sum(x, y, 60, 40, &mut s);
            assert_eq!(kept.to_bits(), fresh(x, y).to_bits());
        }
    }

    #[test]
    fn recognises_binary_images() {
        assert!(is_binary(&[0, 255, 255], &[255, 0, 0]));
        assert!(!is_binary(&[0, 255, 254], &[255, 0, 0]));
        assert!(!is_binary(&[0, 255], &[1, 0]));
    }

    #[test]
    fn table_sums_the_window() {
        let table = pattern_table(&gaussian_half_kernel());
        assert_eq!(table[0], 0.0);
        assert!((table[PATTERNS - 1] - 1.0).abs() < 1e-15);
        assert!((table[1 << RADIUS] - gaussian_half_kernel()[0]).abs() < 1e-18);
    }
}
