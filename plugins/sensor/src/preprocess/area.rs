//! The area resize of the Bristol preprocessing, bit-identical to OpenCV's `INTER_AREA`
//! (coverage weights in f32, horizontal pass first, OpenCV's summation order). On AVX2 the
//! horizontal pass computes eight destination columns at once: the 16 source pixels a group of
//! them reads are loaded into both halves of a register, and per tap one byte shuffle puts
//! each column's pixel into its own 32-bit lane, which converts exactly to f32: the same
//! products summed in the same order. It runs down every source row for one group of eight
//! columns before the next group, so that the group's shuffles and weights stay in registers;
//! then the vertical pass sums the rows.

use super::Rows;
use tacpalm_core::VectorUnit;

/// Source columns a group of eight destination columns may read: one 16-byte load (so a
/// group has at most this many taps).
const GROUP_REACH: usize = 16;

/// Source rows the vector pass resamples at once.
const ROWS: usize = 4;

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
            if reach > GROUP_REACH {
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

    /// The horizontal pass of every row of `src` into `out` (`src.height` rows of the
    /// destination width): `out[r][d] = Σ_k row_r[start[d] + k] · weight[d][k]`, summed left to
    /// right in f32. `line` is scratch for one row as f32.
    #[inline(always)]
    fn apply_rows(&self, src: Rows<'_>, out: &mut [f32], line: &mut Vec<f32>, unit: VectorUnit) {
        let dw = self.start.len();
        let mut done = 0;
        #[cfg(target_arch = "x86_64")]
        if unit != VectorUnit::Portable {
            // SAFETY: the CPU has AVX2 (`unit` is not portable).
            done = unsafe { self.apply_groups_avx2(src, out) };
        }
        #[cfg(not(target_arch = "x86_64"))]
        let _ = unit;
        if done == dw {
            return;
        }
        line.resize(src.width, 0.0);
        for (r, hrow) in out.chunks_exact_mut(dw).take(src.height).enumerate() {
            for (f, &v) in line.iter_mut().zip(src.row(r)) {
                *f = f32::from(v);
            }
            self.apply_from(done, line, hrow);
        }
    }

    /// The vector pass over [`RowTaps::groups`], for every row of `src` into `out` (rows of
    /// the destination width): per group and row, the 16 source pixels from the group's `base`
    /// in both halves of a register, and per tap each lane's pixel shuffled out of them;
    /// products and sums rounded one by one as in the scalar pass. Returns the columns done.
    ///
    /// # Safety
    /// The CPU must have AVX2.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn apply_groups_avx2(&self, src: Rows<'_>, out: &mut [f32]) -> usize {
        use std::arch::x86_64::{
            __m128i, __m256, __m256i, _mm_loadu_si128, _mm256_add_ps, _mm256_broadcastsi128_si256,
            _mm256_cvtepi32_ps, _mm256_loadu_ps, _mm256_loadu_si256, _mm256_mul_ps,
            _mm256_setzero_ps, _mm256_setzero_si256, _mm256_shuffle_epi8, _mm256_storeu_ps,
        };
        let dw = self.start.len();
        // per tap of a group: the byte shuffle that gives each lane its pixel, and the lanes'
        // weights (a group has at most `GROUP_REACH` taps)
        let mut taps = [(_mm256_setzero_si256(), _mm256_setzero_ps()); GROUP_REACH];
        for (g, group) in self.groups.iter().enumerate() {
            for ((j, w), tap) in group.weight.iter().enumerate().zip(taps.iter_mut()) {
                // lane `l` (bytes 4l..4l + 4): its pixel in the low byte, zeros above (a
                // shuffle index with its top bit set gives 0); the two 128-bit halves each
                // shuffle their own copy of the 16 pixels
                let mut index = [0x80u8; 32];
                for (lane, &offset) in group.offset.iter().enumerate() {
                    index[4 * lane] = (offset as usize + j) as u8;
                }
                // SAFETY: loads of the 32 indices and the 8 weights, on AVX2, which the caller
                // guarantees.
                *tap = unsafe {
                    (
                        _mm256_loadu_si256(index.as_ptr().cast::<__m256i>()),
                        _mm256_loadu_ps(w.as_ptr()),
                    )
                };
            }
            let taps: &[(__m256i, __m256)] = &taps[..group.weight.len()];
            // `ROWS` rows at a time: their sums are independent, so the additions of one row
            // wait on each other while the others' proceed
            for r in (0..src.height).step_by(ROWS) {
                let n = (src.height - r).min(ROWS);
                let mut bytes = [_mm256_setzero_si256(); ROWS];
                let mut padded = [0u8; GROUP_REACH];
                for (i, b) in bytes.iter_mut().enumerate().take(n) {
                    // the 16 pixels from `base` (past the row's end only where no tap reads
                    // them; near the end of the frame, copied out first)
                    let from = (r + i) * src.stride + group.base;
                    let pixels = match src.data.get(from..from + GROUP_REACH) {
                        Some(pixels) => pixels,
                        None => {
                            let have = &src.data[from..];
                            padded[..have.len()].copy_from_slice(have);
                            &padded[..]
                        }
                    };
                    // SAFETY: a load of the 16 pixels, on AVX2, which the caller guarantees.
                    *b = unsafe {
                        _mm256_broadcastsi128_si256(_mm_loadu_si128(
                            pixels.as_ptr().cast::<__m128i>(),
                        ))
                    };
                }
                let mut acc = [_mm256_setzero_ps(); ROWS];
                for &(index, w) in taps {
                    for (a, &b) in acc.iter_mut().zip(&bytes) {
                        let v = _mm256_cvtepi32_ps(_mm256_shuffle_epi8(b, index));
                        *a = _mm256_add_ps(*a, _mm256_mul_ps(v, w));
                    }
                }
                for (i, a) in acc.iter().enumerate().take(n) {
                    let lanes = &mut out[(r + i) * dw + 8 * g..][..8];
                    // SAFETY: a store within the 8 lanes just taken, on AVX2.
                    unsafe { _mm256_storeu_ps(lanes.as_mut_ptr(), *a) };
                }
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
    /// One source row as f32 (for the columns the vector pass leaves).
    line: Vec<f32>,
    /// Every source row horizontally resampled: `[source row][destination column]`.
    rows: Vec<f32>,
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
    s.rows.resize(sh * dw, 0.0);
    s.xtaps.apply_rows(src, &mut s.rows, &mut s.line, unit);
    s.acc.resize(dw, 0.0);
    s.acc.fill(0.0);
    let mut cur = 0; // destination row being accumulated
    for t in &s.ytab {
        if t.dst != cur {
            store_row(&s.acc, &mut dst[cur * dw..(cur + 1) * dw]);
            s.acc.fill(0.0);
            cur = t.dst;
        }
        let hrow = &s.rows[t.src * dw..][..dw];
        for (a, &v) in s.acc.iter_mut().zip(hrow) {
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
            // rows of a wider frame, the last one ending the frame's pixels (so that the
            // vector pass must not read past it)
            let (rows, stride) = (5, ssize + 3);
            seed += 1;
            let pixels = super::super::test_pixels((rows - 1) * stride + ssize, seed);
            let src = Rows {
                data: &pixels,
                width: ssize,
                height: rows,
                stride,
            };
            let (mut scalar, mut vector) = (vec![0.0; rows * dsize], vec![0.0; rows * dsize]);
            let mut line = Vec::new();
            taps.apply_rows(src, &mut scalar, &mut line, VectorUnit::Portable);
            taps.apply_rows(src, &mut vector, &mut line, VectorUnit::Avx2Fma);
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
