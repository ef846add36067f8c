//! The adaptive mean threshold of the Bristol preprocessing (OpenCV
//! `adaptiveThreshold(ADAPTIVE_THRESH_MEAN_C, THRESH_BINARY)`), in exact integer arithmetic.

use super::{AdaptiveThreshold, Rows};

/// Adaptive mean threshold of `src` into `dst` (`width × height`, packed), O(1) per pixel:
/// running column sums over `block` rows, then per row a prefix sum over the
/// edge-replicated column sums gives every `block`-wide box sum by one subtraction.
#[inline(always)]
pub(super) fn adaptive_threshold(
    src: Rows<'_>,
    dst: &mut [u8],
    t: AdaptiveThreshold,
    sc: &mut ThresholdScratch,
) {
    let (w, h) = (src.width, src.height);
    let r = (t.block / 2) as usize;
    let n = i64::from(t.block) * i64::from(t.block);
    // src − round(sum/n) > −idelta  ⇔  round(sum/n) < s + idelta  ⇔  sum/n < s + idelta − ½
    // (n is odd: no ties)  ⇔  2·sum < (2·(s + idelta) − 1)·n, all in integers
    let idelta = i64::from(f64::from(t.offset).ceil().clamp(-1024.0, 1024.0) as i32);
    let clamp = |i: isize, len: usize| i.clamp(0, len as isize - 1) as usize;
    // white where 2·sum < (2·(s + idelta) − 1)·n = 2n·s + k0 (a multiply, not a table
    // look-up, so that it vectorises)
    let (two_n, k0) = (2 * n, (2 * idelta - 1) * n);
    let col = &mut sc.col;
    col.clear();
    col.resize(w, 0);
    for dy in -(r as isize)..=(r as isize) {
        let line = src.row(clamp(dy, h));
        for (c, &v) in col.iter_mut().zip(line) {
            *c += u32::from(v);
        }
    }
    let prefix = &mut sc.prefix;
    prefix.clear();
    prefix.resize(w + 2 * r + 1, 0);
    for y in 0..h {
        if y > 0 {
            let add = src.row(clamp(y as isize + r as isize, h));
            let sub = src.row(clamp(y as isize - r as isize - 1, h));
            for ((c, &a), &s) in col.iter_mut().zip(add).zip(sub) {
                *c = *c + u32::from(a) - u32::from(s);
            }
        }
        // prefix[i] = Σ col[clamp(j − r)] for j < i: the first column r times, every column,
        // the last column r times
        let (head, rest) = prefix[1..].split_at_mut(r);
        let (body, tail) = rest.split_at_mut(w);
        let mut acc = 0u64;
        for p in head {
            acc += u64::from(col[0]);
            *p = acc;
        }
        for (p, &c) in body.iter_mut().zip(col.iter()) {
            acc += u64::from(c);
            *p = acc;
        }
        for p in tail {
            acc += u64::from(col[w - 1]);
            *p = acc;
        }
        let line = src.row(y);
        let out = &mut dst[y * w..][..w];
        let (lo, hi) = (&prefix[..w], &prefix[2 * r + 1..2 * r + 1 + w]);
        for x in 0..w {
            let sum = (hi[x] - lo[x]) as i64;
            out[x] = if 2 * sum < two_n * i64::from(line[x]) + k0 {
                255
            } else {
                0
            };
        }
    }
}

/// Buffers of [`adaptive_threshold`].
#[derive(Debug, Clone, Default)]
pub(super) struct ThresholdScratch {
    /// Column sums over the current `block` rows.
    col: Vec<u32>,
    /// Prefix sums of the edge-replicated column sums of one row.
    prefix: Vec<u64>,
}
