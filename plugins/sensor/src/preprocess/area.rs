//! The area resize of the Bristol preprocessing, bit-identical to OpenCV's `INTER_AREA`
//! (coverage weights in f32, horizontal pass first, OpenCV's summation order). On AVX2 the
//! horizontal pass computes eight destination columns at once, their source pixels picked out
//! of two loaded registers by lane permutes: the same products summed in the same order.

use super::Rows;
use tacpalm_core::VectorUnit;

/// Zero pixels after a converted source row, so that a group's two 8-lane loads stay inside it.
const ROW_PADDING: usize = 16;

/// One source contribution of an area resize along one axis.
#[derive(Debug, Clone, Copy, Default)]
struct Tap {
    /// Destination index.
    dst: usize,
    /// Source index.
    src: usize,
    /// Coverage weight (the taps of one destination sum to 1).
    alpha: f32,
}

/// Horizontal area taps regrouped per destination column: `k` consecutive
/// source columns from `start[d]`, weights `weight[d·k ..][..k]`, zero-padded.
/// Zero terms leave OpenCV's left-to-right f32 sums bit-identical.
#[derive(Debug, Clone, Default)]
struct RowTaps {
    k: usize,
    start: Vec<usize>,
    weight: Vec<f32>,
    /// The same taps for whole groups of eight destination columns, for the vector pass.
    groups: Vec<TapGroup>,
}

/// Eight consecutive destination columns whose taps all lie within 16 source columns of the
/// first one's window start: `k` weights per column, stored tap-major.
#[derive(Debug, Clone, Default)]
struct TapGroup {
    /// Source column of the group's first window start.
    base: usize,
    /// Each column's window start, from `base`.
    offset: [i32; 8],
    /// `weight[j][lane]`: tap `j` of each column (`k` rows).
    weight: Vec<[f32; 8]>,
}

impl RowTaps {
    /// Regroups `taps` (sorted by destination, consecutive sources) for `ssize` source columns.
    fn build(&mut self, taps: &[Tap], ssize: usize, dsize: usize) {
        let mut count = vec![0usize; dsize];
        for t in taps {
            count[t.dst] += 1;
        }
        self.k = count.iter().copied().max().unwrap_or(1).min(ssize);
        self.start.clear();
        self.start.resize(dsize, usize::MAX);
        self.weight.clear();
        self.weight.resize(dsize * self.k, 0.0);
        for t in taps {
            self.start[t.dst] = self.start[t.dst].min(t.src);
        }
        for d in 0..dsize {
            // keep the window inside the row; the padding becomes leading zeros
            self.start[d] = self.start[d].min(ssize - self.k);
        }
        for t in taps {
            self.weight[t.dst * self.k + (t.src - self.start[t.dst])] += t.alpha;
        }
        self.build_groups(dsize);
    }

    /// Groups of eight destination columns for the vector pass, from the first column on, for
    /// as long as each group's taps fit in 16 source columns (the columns after them are left
    /// to the scalar pass).
    fn build_groups(&mut self, dsize: usize) {
        self.groups.clear();
        for first in (0..dsize / 8).map(|g| 8 * g) {
            let base = self.start[first];
            let reach = self.start[first + 7] - base + self.k;
            if reach > ROW_PADDING {
                break;
            }
            let mut group = TapGroup {
                base,
                weight: vec![[0.0; 8]; self.k],
                ..TapGroup::default()
            };
            for lane in 0..8 {
                let d = first + lane;
                group.offset[lane] = (self.start[d] - base) as i32;
                for (j, w) in group.weight.iter_mut().enumerate() {
                    w[lane] = self.weight[d * self.k + j];
                }
            }
            self.groups.push(group);
        }
    }

    /// `out[d] = Σ_k line[start[d] + k] · weight[d][k]`, summed left to right in f32;
    /// `line` is the source row followed by [`ROW_PADDING`] zeros.
    #[inline(always)]
    fn apply(&self, line: &[f32], out: &mut [f32], unit: VectorUnit) {
        let mut done = 0;
        #[cfg(target_arch = "x86_64")]
        if unit != VectorUnit::Portable {
            // SAFETY: the CPU has AVX2 (`unit` is not portable), and `line` has the padding.
            done = unsafe { self.apply_groups_avx2(line, out) };
        }
        #[cfg(not(target_arch = "x86_64"))]
        let _ = unit;
        self.apply_from(done, line, out);
    }

    /// The vector pass over [`RowTaps::groups`]: per group, the 16 source pixels from its
    /// `base` in two registers, and per tap each lane's pixel permuted out of them; products
    /// and sums rounded one by one as in the scalar pass. Returns the columns done.
    ///
    /// # Safety
    /// The CPU must have AVX2.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn apply_groups_avx2(&self, line: &[f32], out: &mut [f32]) -> usize {
        use std::arch::x86_64::{
            __m256i, _mm256_add_epi32, _mm256_add_ps, _mm256_blendv_ps, _mm256_castsi256_ps,
            _mm256_cmpgt_epi32, _mm256_loadu_ps, _mm256_loadu_si256, _mm256_mul_ps,
            _mm256_permutevar8x32_ps, _mm256_set1_epi32, _mm256_setzero_ps, _mm256_storeu_ps,
        };
        let seven = _mm256_set1_epi32(7);
        for (g, group) in self.groups.iter().enumerate() {
            let (pixels, lanes) = (&line[group.base..][..ROW_PADDING], &mut out[8 * g..][..8]);
            // SAFETY: the loads and the store are within the slices just taken (16 and 8
            // lanes); the rest are register operations on AVX2, which the caller guarantees.
            unsafe {
                let lo = _mm256_loadu_ps(pixels.as_ptr());
                let hi = _mm256_loadu_ps(pixels[8..].as_ptr());
                let offset = _mm256_loadu_si256(group.offset.as_ptr().cast::<__m256i>());
                let mut acc = _mm256_setzero_ps();
                for (j, w) in group.weight.iter().enumerate() {
                    let at = _mm256_add_epi32(offset, _mm256_set1_epi32(j as i32));
                    // `permutevar` reads the low three bits of each index
                    let high = _mm256_castsi256_ps(_mm256_cmpgt_epi32(at, seven));
                    let v = _mm256_blendv_ps(
                        _mm256_permutevar8x32_ps(lo, at),
                        _mm256_permutevar8x32_ps(hi, at),
                        high,
                    );
                    acc = _mm256_add_ps(acc, _mm256_mul_ps(v, _mm256_loadu_ps(w.as_ptr())));
                }
                _mm256_storeu_ps(lanes.as_mut_ptr(), acc);
            }
        }
        8 * self.groups.len()
    }

    /// The columns from `first` on, one at a time.
    #[inline(always)]
    fn apply_from(&self, first: usize, line: &[f32], out: &mut [f32]) {
        let (start, weight) = (&self.start[first..], &self.weight[first * self.k..]);
        let out = &mut out[first..];
        match self.k {
            1 => apply_k::<1>(1, start, weight, line, out),
            2 => apply_k::<2>(2, start, weight, line, out),
            3 => apply_k::<3>(3, start, weight, line, out),
            4 => apply_k::<4>(4, start, weight, line, out),
            5 => apply_k::<5>(5, start, weight, line, out),
            6 => apply_k::<6>(6, start, weight, line, out),
            k => apply_k::<0>(k, start, weight, line, out),
        }
    }
}

/// [`RowTaps::apply_from`] for `K` taps, fully unrolled; `K = 0` means `k`.
#[inline(always)]
fn apply_k<const K: usize>(
    k: usize,
    start: &[usize],
    weight: &[f32],
    line: &[f32],
    out: &mut [f32],
) {
    let k = if K == 0 { k } else { K };
    for ((o, &st), w) in out.iter_mut().zip(start).zip(weight.chunks_exact(k)) {
        let mut acc = 0.0f32;
        for (&v, &wt) in line[st..st + k].iter().zip(w) {
            acc += v * wt;
        }
        *o = acc;
    }
}

/// Area-resize tables and row buffers.
#[derive(Debug, Clone, Default)]
pub(super) struct AreaScratch {
    /// Key the tables were built for: (src w, src h, dst w, dst h).
    key: (usize, usize, usize, usize),
    xtaps: RowTaps,
    ytab: Vec<Tap>,
    /// One source row as f32.
    line: Vec<f32>,
    /// Horizontally resampled source row `hrow_src`.
    hrow: Vec<f32>,
    /// Weighted sum of resampled rows for the current destination row.
    acc: Vec<f32>,
}

/// OpenCV's `computeResizeAreaTab`: coverage of destination cells over source cells.
fn area_taps(ssize: usize, dsize: usize, tab: &mut Vec<Tap>) {
    tab.clear();
    let mut push = |dst, src, alpha: f64| {
        tab.push(Tap {
            dst,
            src,
            alpha: alpha as f32,
        })
    };
    let scale = ssize as f64 / dsize as f64;
    for dx in 0..dsize {
        let fsx1 = dx as f64 * scale;
        let fsx2 = fsx1 + scale;
        let cell = scale.min(ssize as f64 - fsx1);
        let sx2 = (fsx2.floor() as usize).min(ssize - 1);
        let sx1 = (fsx1.ceil() as usize).min(sx2);
        if sx1 as f64 - fsx1 > 1e-3 {
            push(dx, sx1 - 1, (sx1 as f64 - fsx1) / cell);
        }
        for sx in sx1..sx2 {
            push(dx, sx, 1.0 / cell);
        }
        if fsx2 - sx2 as f64 > 1e-3 {
            push(dx, sx2, (fsx2 - sx2 as f64).min(1.0).min(cell) / cell);
        }
    }
}

/// Area resize of a `sw × sh` grey image into `dst` (`dw × dh`), as OpenCV
/// `INTER_AREA`: integer factors average exactly, other factors use OpenCV's
/// f32 coverage weights, horizontal pass first, in OpenCV's summation order.
#[inline(always)]
pub(super) fn resize_area(
    src: Rows<'_>,
    dst: &mut [u8],
    (dw, dh): (usize, usize),
    s: &mut AreaScratch,
    unit: VectorUnit,
) {
    let (sw, sh) = (src.width, src.height);
    if (sw, sh) == (dw, dh) {
        for (r, line) in dst.chunks_exact_mut(dw).enumerate() {
            line.copy_from_slice(src.row(r));
        }
        return;
    }
    if sw.is_multiple_of(dw) && sh.is_multiple_of(dh) {
        resize_area_int(src, dst, dw, dh, sw / dw, sh / dh);
        return;
    }
    if s.key != (sw, sh, dw, dh) {
        let mut xtab = Vec::new();
        area_taps(sw, dw, &mut xtab);
        s.xtaps.build(&xtab, sw, dw);
        area_taps(sh, dh, &mut s.ytab);
        s.key = (sw, sh, dw, dh);
    }
    // (the padding stays zero: only the first `sw` values are overwritten)
    s.line.resize(sw + ROW_PADDING, 0.0);
    s.hrow.resize(dw, 0.0);
    s.acc.resize(dw, 0.0);
    s.acc.fill(0.0);
    let mut cur = 0; // destination row being accumulated
    let mut hrow_src = usize::MAX; // source row held in hrow
    for t in &s.ytab {
        if t.dst != cur {
            store_row(&s.acc, &mut dst[cur * dw..(cur + 1) * dw]);
            s.acc.fill(0.0);
            cur = t.dst;
        }
        if t.src != hrow_src {
            for (f, &v) in s.line.iter_mut().zip(src.row(t.src)) {
                *f = f32::from(v);
            }
            s.xtaps.apply(&s.line, &mut s.hrow, unit);
            hrow_src = t.src;
        }
        for (a, &v) in s.acc.iter_mut().zip(&s.hrow) {
            *a += v * t.alpha;
        }
    }
    store_row(&s.acc, &mut dst[cur * dw..(cur + 1) * dw]);
}

/// Rounds an accumulated row to grey levels (OpenCV `saturate_cast<uchar>`:
/// nearest, ties to even).
#[inline(always)]
fn store_row(acc: &[f32], out: &mut [u8]) {
    // adding and removing 2^23 rounds a value in [0, 2^22) to an integer, ties
    // to even, in the default rounding mode (no SSE4.1 `roundss` needed)
    const MAGIC: f32 = 8_388_608.0;
    for (o, &v) in out.iter_mut().zip(acc) {
        // not `clamp`, which keeps NaN: `max` makes it 0
        #[allow(clippy::manual_clamp)]
        let level = (v.max(0.0).min(255.0) + MAGIC) - MAGIC;
        // SAFETY: `max` turns NaN into 0, so `level` is a whole number in 0–255, which fits
        // an i32 (an unchecked conversion vectorises; a saturating `as` is done lane by lane).
        *o = unsafe { level.to_int_unchecked::<i32>() } as u8;
    }
}

/// Area resize by integer factors `fx × fy`: mean of each block, rounded like
/// OpenCV's `resizeAreaFast` (half up for 2×2, its SIMD path; otherwise
/// `sum · (1/area)` in f32, rounded half to even).
#[inline(always)]
fn resize_area_int(src: Rows<'_>, dst: &mut [u8], dw: usize, dh: usize, fx: usize, fy: usize) {
    let area = (fx * fy) as u32;
    let scale = 1.0f32 / area as f32;
    let half_up = fx == 2 && fy == 2;
    for oy in 0..dh {
        let out = &mut dst[oy * dw..(oy + 1) * dw];
        for (ox, o) in out.iter_mut().enumerate() {
            let mut sum = 0u32;
            for y in oy * fy..(oy + 1) * fy {
                let at = ox * fx;
                sum += src.row(y)[at..at + fx]
                    .iter()
                    .map(|&v| u32::from(v))
                    .sum::<u32>();
            }
            *o = if half_up {
                ((sum + 2) >> 2) as u8
            } else {
                (sum as f32 * scale).round_ties_even().min(255.0) as u8
            };
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_vector_pass_gives_the_scalar_pass_bits() {
        if VectorUnit::detect() == VectorUnit::Portable {
            return; // nothing to compare on this CPU
        }
        let mut seed = 7u32;
        for (ssize, dsize) in [
            (222, 128),
            (480, 128),
            (100, 37),
            (90, 29),
            (256, 128),
            (40, 33),
        ] {
            let mut tab = Vec::new();
            area_taps(ssize, dsize, &mut tab);
            let mut taps = RowTaps::default();
            taps.build(&tab, ssize, dsize);
            // (a reduction by more than about 1.8 leaves its columns to the scalar pass)
            let vectorised = 8 * taps.groups.len();
            assert!(
                ssize > 2 * dsize || vectorised == dsize / 8 * 8,
                "{ssize}->{dsize}"
            );
            let mut line = vec![0.0f32; ssize + ROW_PADDING];
            for v in &mut line[..ssize] {
                seed = seed.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
                *v = f32::from((seed >> 24) as u8);
            }
            let (mut scalar, mut vector) = (vec![0.0; dsize], vec![0.0; dsize]);
            taps.apply(&line, &mut scalar, VectorUnit::Portable);
            taps.apply(&line, &mut vector, VectorUnit::Avx2Fma);
            let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&scalar), bits(&vector), "{ssize}->{dsize}");
        }
    }

    #[test]
    fn area_weights_cover_each_destination_once() {
        for (ssize, dsize) in [(480, 128), (100, 37), (90, 29), (7, 3), (3, 7), (128, 128)] {
            let mut tab = Vec::new();
            area_taps(ssize, dsize, &mut tab);
            let mut total = vec![0.0f64; dsize];
            for t in &tab {
                assert!(t.src < ssize && t.dst < dsize);
                total[t.dst] += f64::from(t.alpha);
            }
            for (d, w) in total.iter().enumerate() {
                assert!((w - 1.0).abs() < 1e-5, "{ssize}->{dsize}, dst {d}: {w}");
            }
        }
    }
}
