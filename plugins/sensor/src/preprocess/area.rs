//! The area resize of the Bristol preprocessing, bit-identical to OpenCV's `INTER_AREA`
//! (coverage weights in f32, horizontal pass first, OpenCV's summation order).

use super::Rows;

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
    }

    /// `out[d] = Σ_k line[start[d] + k] · weight[d][k]`, summed left to right in f32.
    #[inline(always)]
    fn apply(&self, line: &[f32], out: &mut [f32]) {
        match self.k {
            1 => self.apply_k::<1>(line, out),
            2 => self.apply_k::<2>(line, out),
            3 => self.apply_k::<3>(line, out),
            4 => self.apply_k::<4>(line, out),
            5 => self.apply_k::<5>(line, out),
            6 => self.apply_k::<6>(line, out),
            _ => self.apply_k::<0>(line, out),
        }
    }

    /// [`RowTaps::apply`] for `K` taps, fully unrolled; `K = 0` means `self.k`.
    #[inline(always)]
    fn apply_k<const K: usize>(&self, line: &[f32], out: &mut [f32]) {
        let k = if K == 0 { self.k } else { K };
        let rows = out
            .iter_mut()
            .zip(&self.start)
            .zip(self.weight.chunks_exact(k));
        for ((o, &st), w) in rows {
            let mut acc = 0.0f32;
            for (&v, &wt) in line[st..st + k].iter().zip(w) {
                acc += v * wt;
            }
            *o = acc;
        }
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
    dw: usize,
    dh: usize,
    s: &mut AreaScratch,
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
    s.line.resize(sw, 0.0);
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
            s.xtaps.apply(&s.line, &mut s.hrow);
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
