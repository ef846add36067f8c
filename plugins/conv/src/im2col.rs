//! im2col (image → column matrix) and its adjoint col2im, for one image.

use crate::geom::ConvGeom;

/// Output positions `o` in `0..out` whose input coordinate `o * stride + k - padding` falls
/// inside `0..len`, as a half-open range (empty when none does).
#[inline]
fn valid_range(out: usize, len: usize, k: usize, padding: usize, stride: usize) -> (usize, usize) {
    // lo = ceil((padding - k) / stride) when padding > k.
    let lo = if padding > k {
        (padding - k).div_ceil(stride)
    } else {
        0
    };
    // hi = floor((len - 1 + padding - k) / stride) + 1 when that coordinate is >= 0.
    let hi = if len + padding > k {
        (len - 1 + padding - k) / stride + 1
    } else {
        0
    };
    let hi = hi.min(out);
    (lo.min(hi), hi)
}

/// One im2col row of a stride-1 convolution whose output is as wide as its input (a 3×3
/// kernel with padding 1): the row is the input plane shifted by `(ki − padding) · w +
/// kj − padding`, so the valid positions form one span, apart from the columns that fell off
/// a side in each output row.
struct Shifted {
    /// Output positions `[start, end)` from the first valid one to the last.
    span: (usize, usize),
    /// Added to an output position to give the input position it reads.
    offset: isize,
    /// Output columns `[lo, hi)` of each row that read inside the image.
    columns: (usize, usize),
    /// Output rows `[lo, hi)` that read inside the image.
    rows: (usize, usize),
    ow: usize,
}

impl Shifted {
    /// The row of kernel tap `(ki, kj)` with valid output rows `oy` and columns `ox`, when
    /// the geometry is shifted (stride 1, `ow == w`) and some position is valid.
    #[inline]
    fn new(
        g: &ConvGeom,
        (ki, kj): (usize, usize),
        (oy_lo, oy_hi): (usize, usize),
        (ox_lo, ox_hi): (usize, usize),
    ) -> Option<Self> {
        if g.stride != 1 || g.ow != g.w || oy_lo >= oy_hi || ox_lo >= ox_hi {
            return None;
        }
        let offset =
            (ki as isize - g.padding as isize) * g.w as isize + kj as isize - g.padding as isize;
        Some(Self {
            span: (oy_lo * g.ow + ox_lo, (oy_hi - 1) * g.ow + ox_hi),
            offset,
            columns: (ox_lo, ox_hi),
            rows: (oy_lo, oy_hi),
            ow: g.ow,
        })
    }

    /// The input position output position `at` (within the span) reads.
    #[inline]
    fn source(&self, at: usize) -> usize {
        at.wrapping_add_signed(self.offset)
    }

    /// Zeroes, in each valid output row of `row`, the columns that read outside the image.
    #[inline]
    fn zero_off_columns(&self, row: &mut [f32]) {
        // Column by column down the rows: a column or two of a 3×3 kernel's taps, where
        // row by row each would be a call to `memset` for one element.
        let (lo, hi) = self.columns;
        let lines = &mut row[self.rows.0 * self.ow..self.rows.1 * self.ow];
        for ox in (0..lo).chain(hi..self.ow) {
            for v in lines[ox..].iter_mut().step_by(self.ow) {
                *v = 0.0;
            }
        }
    }
}

/// Writes the im2col matrix of one image into `col`.
///
/// `image` is `[c_in, h, w]` contiguous, `col` is `[k_len, p_len]` row-major (see
/// [`ConvGeom`]); every element of `col` is overwritten.
pub(crate) fn im2col(g: &ConvGeom, image: &[f32], col: &mut [f32]) {
    let (h, w, oh, ow, s, pad) = (g.h, g.w, g.oh, g.ow, g.stride, g.padding);
    let p = g.p_len();
    debug_assert_eq!(image.len(), g.in_len());
    debug_assert_eq!(col.len(), g.k_len() * p);
    let mut rows = col.chunks_exact_mut(p);
    for plane in image.chunks_exact(h * w) {
        for ki in 0..g.kh {
            let (oy_lo, oy_hi) = valid_range(oh, h, ki, pad, s);
            for kj in 0..g.kw {
                let Some(row) = rows.next() else { return };
                let (ox_lo, ox_hi) = valid_range(ow, w, kj, pad, s);
                if let Some(shifted) = Shifted::new(g, (ki, kj), (oy_lo, oy_hi), (ox_lo, ox_hi)) {
                    // The row is the plane shifted: one copy, then the columns that fell
                    // off a side (and the rows above and below) zeroed.
                    let (start, end) = shifted.span;
                    row[..start].fill(0.0);
                    row[end..].fill(0.0);
                    row[start..end]
                        .copy_from_slice(&plane[shifted.source(start)..shifted.source(end)]);
                    shifted.zero_off_columns(row);
                    continue;
                }
                row[..oy_lo * ow].fill(0.0);
                row[oy_hi * ow..].fill(0.0);
                for oy in oy_lo..oy_hi {
                    let iy = oy * s + ki - pad;
                    let src = &plane[iy * w..(iy + 1) * w];
                    let dst = &mut row[oy * ow..(oy + 1) * ow];
                    dst[..ox_lo].fill(0.0);
                    dst[ox_hi..].fill(0.0);
                    if ox_lo == ox_hi {
                        continue;
                    }
                    let ix_lo = ox_lo * s + kj - pad;
                    if s == 1 {
                        dst[ox_lo..ox_hi].copy_from_slice(&src[ix_lo..ix_lo + (ox_hi - ox_lo)]);
                    } else {
                        for (d, &v) in dst[ox_lo..ox_hi]
                            .iter_mut()
                            .zip(src[ix_lo..].iter().step_by(s))
                        {
                            *d = v;
                        }
                    }
                }
            }
        }
    }
}

/// Adds the column matrix `col` back into one image gradient (the adjoint of [`im2col`]),
/// overwriting the entries of `col` that fall outside the image with 0.
///
/// `col` is `[k_len, p_len]` row-major, `image` is `[c_in, h, w]` contiguous, starts at +0
/// (or holds no −0) and is accumulated into (callers zero it first when they want `col2im`
/// alone).
pub(crate) fn col2im_add(g: &ConvGeom, col: &mut [f32], image: &mut [f32]) {
    let (h, w, oh, ow, s, pad) = (g.h, g.w, g.oh, g.ow, g.stride, g.padding);
    let p = g.p_len();
    debug_assert_eq!(image.len(), g.in_len());
    debug_assert_eq!(col.len(), g.k_len() * p);
    let mut rows = col.chunks_exact_mut(p);
    for plane in image.chunks_exact_mut(h * w) {
        for ki in 0..g.kh {
            let (oy_lo, oy_hi) = valid_range(oh, h, ki, pad, s);
            for kj in 0..g.kw {
                let Some(row) = rows.next() else { return };
                let (ox_lo, ox_hi) = valid_range(ow, w, kj, pad, s);
                if let Some(shifted) = Shifted::new(g, (ki, kj), (oy_lo, oy_hi), (ox_lo, ox_hi)) {
                    // One add over the shifted span, the columns that fell off a side zeroed
                    // in `col` first. Adding +0 leaves every sum as it was: `image` starts
                    // at +0 and a sum that starts at +0 never becomes −0.
                    shifted.zero_off_columns(row);
                    let (start, end) = shifted.span;
                    let dst = &mut plane[shifted.source(start)..shifted.source(end)];
                    for (d, &v) in dst.iter_mut().zip(&row[start..end]) {
                        *d += v;
                    }
                    continue;
                }
                if ox_lo == ox_hi {
                    continue;
                }
                let ix_lo = ox_lo * s + kj - pad;
                for oy in oy_lo..oy_hi {
                    let iy = oy * s + ki - pad;
                    let dst = &mut plane[iy * w..(iy + 1) * w];
                    let src = &row[oy * ow + ox_lo..oy * ow + ox_hi];
                    if s == 1 {
                        for (d, &v) in dst[ix_lo..ix_lo + src.len()].iter_mut().zip(src) {
                            *d += v;
                        }
                    } else {
                        for (d, &v) in dst[ix_lo..].iter_mut().step_by(s).zip(src) {
                            *d += v;
                        }
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Calls `f(col_index, image_index)` for every entry of the im2col matrix that reads
    /// inside the image, row after row and in the order of the output positions: the
    /// definition both naive versions below are written from.
    fn for_each_tap(g: &ConvGeom, mut f: impl FnMut(usize, usize)) {
        let p = g.p_len();
        for ci in 0..g.c_in {
            for ki in 0..g.kh {
                for kj in 0..g.kw {
                    let r = (ci * g.kh + ki) * g.kw + kj;
                    for oy in 0..g.oh {
                        for ox in 0..g.ow {
                            let iy = (oy * g.stride + ki) as isize - g.padding as isize;
                            let ix = (ox * g.stride + kj) as isize - g.padding as isize;
                            if iy >= 0 && ix >= 0 && (iy as usize) < g.h && (ix as usize) < g.w {
                                let at = (ci * g.h + iy as usize) * g.w + ix as usize;
                                f(r * p + oy * g.ow + ox, at);
                            }
                        }
                    }
                }
            }
        }
    }

    /// Direct definition of the im2col matrix, element by element.
    fn naive_im2col(g: &ConvGeom, image: &[f32]) -> Vec<f32> {
        let mut col = vec![0.0; g.k_len() * g.p_len()];
        for_each_tap(g, |c, i| col[c] = image[i]);
        col
    }

    /// Direct definition of col2im onto a zeroed image: every valid entry of `col` added to
    /// its input pixel, in [`for_each_tap`]'s order.
    fn naive_col2im(g: &ConvGeom, col: &[f32]) -> Vec<f32> {
        let mut image = vec![0.0; g.in_len()];
        for_each_tap(g, |c, i| image[i] += col[c]);
        image
    }

    /// Both on the shifted path (stride 1, output as wide as the input: the 3×3 and 5×5
    /// cases with padding 1 and 2) and the general one, im2col equals its definition and
    /// col2im equals its own, bit for bit, and is im2col's adjoint.
    #[test]
    fn im2col_matches_definition_and_col2im_is_adjoint() {
        let cases = [
            (2, 5, 4, 3, 3, 1, 1),
            (1, 6, 7, 3, 2, 0, 1),
            (3, 7, 5, 3, 3, 1, 2),
            (2, 8, 9, 2, 3, 2, 3),
            (1, 4, 4, 1, 1, 0, 1),
            (1, 3, 3, 5, 5, 2, 1),
            (3, 8, 8, 3, 3, 1, 1),
            (2, 4, 6, 3, 3, 1, 1),
        ];
        for (c, h, w, kh, kw, pad, s) in cases {
            let g = ConvGeom::new((1, c, h, w), (2, c, kh, kw), pad, s).expect("geometry");
            let image: Vec<f32> = (0..g.in_len()).map(|i| (i as f32 * 0.37).sin()).collect();
            let mut col = vec![f32::NAN; g.k_len() * g.p_len()];
            im2col(&g, &image, &mut col);
            assert_eq!(
                col,
                naive_im2col(&g, &image),
                "case {c} {h} {w} {kh} {kw} {pad} {s}"
            );
            // <im2col(x), y> == <x, col2im(y)>
            let mut y: Vec<f32> = (0..col.len()).map(|i| (i as f32 * 0.11).cos()).collect();
            let naive_back = naive_col2im(&g, &y);
            let mut back = vec![0.0; g.in_len()];
            col2im_add(&g, &mut y, &mut back);
            let bits = |v: &[f32]| v.iter().map(|f| f.to_bits()).collect::<Vec<_>>();
            assert_eq!(
                bits(&back),
                bits(&naive_back),
                "col2im, case {c} {h} {w} {kh} {kw} {pad} {s}"
            );
            let lhs: f64 = col.iter().zip(&y).map(|(a, b)| f64::from(a * b)).sum();
            let rhs: f64 = image.iter().zip(&back).map(|(a, b)| f64::from(a * b)).sum();
            assert!(
                (lhs - rhs).abs() < 1e-4 * (1.0 + lhs.abs()),
                "{lhs} vs {rhs}"
            );
        }
    }
}
