//! Sensor noise and 8-bit quantisation of a rendered palm frame.
//!
//! Each pixel gets triangular noise made of two uniform random bytes (variance
//! 2·(256² − 1)/12 ≈ 104.5², scaled to the camera's σ), is clamped to 0–255 and rounded half
//! up. Pixel `k` of each group of four takes bytes `2k` and `2k + 1` (little-endian) of one
//! 64-bit draw, so the frame's noise is fixed by the generator's stream alone. The draws are
//! made a block at a time so that the per-pixel arithmetic vectorises, and on x86-64 the
//! loop runs on the widest vector unit the CPU has (chosen at run time; every variant gives
//! the same bytes); on AVX2 four draws are made at once, one in each 64-bit lane.

use crate::rng::SimRng;
#[cfg(target_arch = "x86_64")]
use tacpalm_core::VectorUnit;

/// Pixels quantised per batch of noise draws (a multiple of 4).
const BLOCK: usize = 256;

/// The low byte of each 16-bit lane of a draw.
const LOW_BYTES: u64 = 0x00FF_00FF_00FF_00FF;

/// Writes `canvas · gain` plus noise of standard deviation `sigma` (grey levels), clamped and
/// rounded, into `out` (as long as `canvas`); one draw of `rng` per four pixels.
pub(crate) fn quantise(canvas: &[f32], gain: f32, sigma: f32, rng: &mut SimRng, out: &mut [u8]) {
    let scale = sigma / 104.5;
    #[cfg(target_arch = "x86_64")]
    match VectorUnit::detect() {
        // SAFETY: the CPU has AVX-512 F, DQ, BW and VL (`VectorUnit::Avx512`).
        VectorUnit::Avx512 => unsafe { quantise_avx512(canvas, gain, scale, rng, out) },
        // SAFETY: the CPU has AVX2 (`VectorUnit::Avx2Fma`).
        VectorUnit::Avx2Fma => unsafe { quantise_avx2(canvas, gain, scale, rng, out) },
        VectorUnit::Portable => quantise_with(canvas, gain, scale, rng, out, levels),
    }
    #[cfg(not(target_arch = "x86_64"))]
    quantise_with(canvas, gain, scale, rng, out, levels);
}

/// [`quantise_with`] compiled for AVX-512 (which multiplies 64-bit lanes natively).
///
/// # Safety
/// The CPU must support AVX-512 F, DQ, BW and VL.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512dq,avx512bw,avx512vl")]
unsafe fn quantise_avx512(canvas: &[f32], gain: f32, scale: f32, rng: &mut SimRng, out: &mut [u8]) {
    quantise_with(canvas, gain, scale, rng, out, levels);
}

/// [`quantise_with`] on AVX2: each whole block's draws by [`draw_block_avx2`], its grey
/// levels by [`levels_avx2`]; a last, partial block as [`quantise_with`] does.
///
/// # Safety
/// The CPU must support AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn quantise_avx2(canvas: &[f32], gain: f32, scale: f32, rng: &mut SimRng, out: &mut [u8]) {
    let n = out.len().min(canvas.len());
    let blocks = n / BLOCK;
    let mut noise = [0u16; BLOCK];
    for (block_out, block_in) in out[..n]
        .chunks_exact_mut(BLOCK)
        .zip(canvas.chunks_exact(BLOCK))
    {
        draw_block_avx2(rng.skip(BLOCK as u64 / 4), &mut noise);
        // SAFETY: the caller guarantees AVX2.
        unsafe { levels_avx2(block_in, &noise, gain, scale, block_out) };
    }
    let done = blocks * BLOCK;
    quantise_with(
        &canvas[done..n],
        gain,
        scale,
        rng,
        &mut out[done..n],
        |canvas, noise, gain, scale, out| {
            // SAFETY: the caller guarantees AVX2.
            unsafe { levels_avx2(canvas, noise, gain, scale, out) }
        },
    );
}

/// The byte-pair sums of a block's `BLOCK / 4` draws, the first made at the generator's state
/// `before` plus one step, four at a time in the lanes of [`mix_avx2`]: the same sums as
/// drawing them one by one. (What the compiler made of the one-by-one loop reloaded and
/// broadcast the state every four draws and took a sixth longer.)
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn draw_block_avx2(before: u64, noise: &mut [u16; BLOCK]) {
    use crate::rng::{GAMMA, mix_avx2};
    use std::arch::x86_64::{
        __m256i, _mm256_add_epi64, _mm256_and_si256, _mm256_set1_epi64x, _mm256_setr_epi64x,
        _mm256_srli_epi64, _mm256_storeu_si256,
    };
    // lane k draws at `before + (k + 1)·GAMMA`, then every lane steps four draws on
    let lane = |k: u64| before.wrapping_add(k.wrapping_mul(GAMMA)) as i64;
    let mut states = _mm256_setr_epi64x(lane(1), lane(2), lane(3), lane(4));
    let step = _mm256_set1_epi64x(GAMMA.wrapping_mul(4) as i64);
    let low_bytes = _mm256_set1_epi64x(LOW_BYTES as i64);
    for sums in noise.chunks_exact_mut(16) {
        let bits = mix_avx2(states);
        states = _mm256_add_epi64(states, step);
        // `byte_pair_sums` lane by lane: the 16 pixels' sums in order
        let pairs = _mm256_add_epi64(
            _mm256_and_si256(bits, low_bytes),
            _mm256_and_si256(_mm256_srli_epi64::<8>(bits), low_bytes),
        );
        // SAFETY: the store writes the 16 values of `sums`.
        unsafe { _mm256_storeu_si256(sums.as_mut_ptr().cast::<__m256i>(), pairs) };
    }
}

/// The quantisation loop; `scale` converts a byte-pair sum's spread to grey levels, and
/// `levels` turns a block's canvas values and noise into grey levels (as [`levels`] does).
#[inline(always)]
fn quantise_with(
    canvas: &[f32],
    gain: f32,
    scale: f32,
    rng: &mut SimRng,
    out: &mut [u8],
    levels: impl Fn(&[f32], &[u16], f32, f32, &mut [u8]),
) {
    let mut noise = [0u16; BLOCK];
    for (block_out, block_in) in out.chunks_mut(BLOCK).zip(canvas.chunks(BLOCK)) {
        let draws = block_out.len().div_ceil(4);
        for sums in noise.chunks_exact_mut(4).take(draws) {
            let pairs = byte_pair_sums(rng.next_u64());
            for (k, n) in sums.iter_mut().enumerate() {
                *n = (pairs >> (16 * k)) as u16;
            }
        }
        levels(block_in, &noise, gain, scale, block_out);
    }
}

/// `out[i]` = the grey level of `canvas[i] · gain` plus the noise of byte-pair sum `noise[i]`
/// (`out` no longer than `canvas` and `noise`).
#[inline(always)]
fn levels(canvas: &[f32], noise: &[u16], gain: f32, scale: f32, out: &mut [u8]) {
    for ((o, &v), &n) in out.iter_mut().zip(canvas).zip(noise) {
        *o = grey_half_up(v * gain + (f32::from(n) - 255.0) * scale);
    }
}

/// [`levels`] 32 pixels at a time on AVX2: the same f32 operations lane by lane (no fused
/// multiply-add), then the 32 integers packed to bytes in one store. What the compiler makes
/// of [`levels`] packs and stores eight pixels at a time, which took most of its time.
///
/// # Safety
/// The CPU must support AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn levels_avx2(canvas: &[f32], noise: &[u16], gain: f32, scale: f32, out: &mut [u8]) {
    use std::arch::x86_64::{
        __m128i, __m256i, _mm_loadu_si128, _mm256_add_ps, _mm256_cvtepi32_ps,
        _mm256_cvtepu16_epi32, _mm256_cvttps_epi32, _mm256_loadu_ps, _mm256_max_ps, _mm256_min_ps,
        _mm256_mul_ps, _mm256_packs_epi32, _mm256_packus_epi16, _mm256_permutevar8x32_epi32,
        _mm256_set1_ps, _mm256_setr_epi32, _mm256_setzero_ps, _mm256_storeu_si256, _mm256_sub_ps,
    };
    const GROUP: usize = 32;
    let n = out.len().min(canvas.len()).min(noise.len());
    let (canvas, noise) = (&canvas[..n], &noise[..n]);
    let (gain_v, scale_v) = (_mm256_set1_ps(gain), _mm256_set1_ps(scale));
    // (a byte-pair sum's mean is 255, as is the brightest grey level)
    let (zero, white, half, mean_sum) = (
        _mm256_setzero_ps(),
        _mm256_set1_ps(255.0),
        _mm256_set1_ps(0.5),
        _mm256_set1_ps(255.0),
    );
    // the packs interleave 128-bit lanes: this puts the 32 bytes back in pixel order
    let order = _mm256_setr_epi32(0, 4, 1, 5, 2, 6, 3, 7);
    let groups = n / GROUP;
    for g in 0..groups {
        let (c, z) = (&canvas[g * GROUP..][..GROUP], &noise[g * GROUP..][..GROUP]);
        let o = &mut out[g * GROUP..][..GROUP];
        // SAFETY: every load and the store are within the 32-element slices just taken; the
        // rest are register operations on AVX2, which the caller guarantees.
        unsafe {
            let level = |k: usize| {
                let sums =
                    _mm256_cvtepu16_epi32(_mm_loadu_si128(z[8 * k..].as_ptr().cast::<__m128i>()));
                let spread =
                    _mm256_mul_ps(_mm256_sub_ps(_mm256_cvtepi32_ps(sums), mean_sum), scale_v);
                let lit = _mm256_mul_ps(_mm256_loadu_ps(c[8 * k..].as_ptr()), gain_v);
                // `max` with the NaN first gives the second operand: NaN → 0, as `grey_half_up`
                let y = _mm256_min_ps(_mm256_max_ps(_mm256_add_ps(lit, spread), zero), white);
                _mm256_cvttps_epi32(_mm256_add_ps(y, half))
            };
            let (l0, l1, l2, l3) = (level(0), level(1), level(2), level(3));
            let bytes = _mm256_packus_epi16(_mm256_packs_epi32(l0, l1), _mm256_packs_epi32(l2, l3));
            let bytes = _mm256_permutevar8x32_epi32(bytes, order);
            _mm256_storeu_si256(o.as_mut_ptr().cast::<__m256i>(), bytes);
        }
    }
    let done = groups * GROUP;
    levels(
        &canvas[done..],
        &noise[done..],
        gain,
        scale,
        &mut out[done..n],
    );
}

/// `v` clamped to 0–255 and rounded half up to a grey level (NaN gives 0). Written so that it
/// vectorises: `f32::round` is a library call on baseline x86-64, and a saturating `as` cast
/// is done lane by lane.
#[inline(always)]
fn grey_half_up(v: f32) -> u8 {
    // not `clamp`, which keeps NaN: `max` makes it 0
    #[allow(clippy::manual_clamp)]
    let y = v.max(0.0).min(255.0) + 0.5;
    // SAFETY: `max` turns NaN into 0, so `y` is finite and in [0.5, 255.5]: its integer part
    // fits an i32.
    unsafe { y.to_int_unchecked::<i32>() as u8 }
}

/// The sums of the byte pairs (0, 1), (2, 3), (4, 5), (6, 7) of `bits` as four 16-bit lanes
/// (each at most 510).
#[inline(always)]
fn byte_pair_sums(bits: u64) -> u64 {
    (bits & LOW_BYTES) + ((bits >> 8) & LOW_BYTES)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The definition, one pixel at a time.
    fn reference(canvas: &[f32], gain: f32, sigma: f32, rng: &mut SimRng) -> Vec<u8> {
        let scale = sigma / 104.5;
        let mut out = Vec::new();
        for chunk in canvas.chunks(4) {
            let bits = rng.next_u64();
            for (k, &v) in chunk.iter().enumerate() {
                let a = ((bits >> (16 * k)) & 0xFF) as f32;
                let b = ((bits >> (16 * k + 8)) & 0xFF) as f32;
                let noisy = v * gain + (a + b - 255.0) * scale;
                out.push((noisy.clamp(0.0, 255.0) + 0.5) as u8);
            }
        }
        out
    }

    #[test]
    fn every_variant_gives_the_definitions_bytes() {
        // odd length (a partial last group), values beyond both ends and a NaN
        let mut canvas: Vec<f32> = (0..1003).map(|i| (i % 300) as f32 - 20.0).collect();
        canvas[7] = f32::NAN;
        let mut defined = SimRng::new(9);
        let expected = reference(&canvas, 1.02, 3.0, &mut defined);
        // each variant must also leave the generator where the definition does
        let after = defined.next_u64();
        let mut rng = SimRng::new(9);
        let mut out = vec![0u8; canvas.len()];
        quantise(&canvas, 1.02, 3.0, &mut rng, &mut out);
        assert_eq!(out, expected);
        assert_eq!(rng.next_u64(), after);
        let mut rng = SimRng::new(9);
        let mut portable = vec![0u8; canvas.len()];
        quantise_with(&canvas, 1.02, 3.0 / 104.5, &mut rng, &mut portable, levels);
        assert_eq!(portable, expected);
        assert_eq!(rng.next_u64(), after);
    }

    #[test]
    fn byte_pairs_are_summed_per_lane() {
        let bits = u64::from_le_bytes([1, 2, 255, 255, 0, 7, 100, 0]);
        assert_eq!(byte_pair_sums(bits), 3 | 510 << 16 | 7 << 32 | 100 << 48);
    }
}
