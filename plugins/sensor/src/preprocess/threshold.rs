//! The adaptive mean threshold of the Bristol preprocessing (OpenCV
//! `adaptiveThreshold(ADAPTIVE_THRESH_MEAN_C, THRESH_BINARY)`), in exact integer arithmetic.

use std::ops::{Add, Mul, Sub};

use super::{AdaptiveThreshold, Rows};

/// Adaptive mean threshold of `src` into `dst` (`width × height`, packed), O(1) per pixel:
/// running column sums over `block` rows, then per row a prefix sum over the
/// edge-replicated column sums gives every `block`-wide box sum by one subtraction. The sums
/// are kept in 32-bit integers when every one of them fits (twice the lanes per vector
/// instruction), else in 64-bit ones: the same integers either way.
#[inline(always)]
pub(super) fn adaptive_threshold(
    src: Rows<'_>,
    dst: &mut [u8],
    t: AdaptiveThreshold,
    sc: &mut ThresholdScratch,
) {
    let block = i64::from(t.block);
    let n = block * block;
    // src − round(sum/n) > −idelta  ⇔  round(sum/n) < s + idelta  ⇔  sum/n < s + idelta − ½
    // (n is odd: no ties)  ⇔  2·sum < (2·(s + idelta) − 1)·n, all in integers
    let idelta = i64::from(f64::from(t.offset).ceil().clamp(-1024.0, 1024.0) as i32);
    // white where 2·sum < (2·(s + idelta) − 1)·n = 2n·s + k0 (a multiply, not a table
    // look-up, so that it vectorises)
    let (two_n, k0) = (2 * n, (2 * idelta - 1) * n);
    let widest_prefix = (src.width as i64 + block) * block * 255;
    let fits_32 = [widest_prefix, 2 * n * 255, two_n * 255 + k0.abs()]
        .iter()
        .all(|&v| v <= i64::from(i32::MAX));
    let (sums, col) = ((two_n, k0), &mut sc.col);
    if fits_32 {
        threshold_with(src, dst, t.block, sums, col, &mut sc.prefix32);
    } else {
        threshold_with(src, dst, t.block, sums, col, &mut sc.prefix64);
    }
}

/// An unsigned integer type for the prefix sums, with the signed one its comparisons use.
trait BoxSum: Copy + Default + Add<Output = Self> + Sub<Output = Self> + From<u32> {
    /// The signed type of the same width.
    type Signed: Copy + Add<Output = Self::Signed> + Mul<Output = Self::Signed> + PartialOrd;
    /// `self` as signed (the caller keeps it in range).
    fn signed(self) -> Self::Signed;
    /// `v` as signed (the caller keeps it in range).
    fn signed_from(v: i64) -> Self::Signed;
    /// A grey level as signed.
    fn level(v: u8) -> Self::Signed;
}

impl BoxSum for u32 {
    type Signed = i32;
    fn signed(self) -> i32 {
        self as i32
    }
    fn signed_from(v: i64) -> i32 {
        v as i32
    }
    fn level(v: u8) -> i32 {
        i32::from(v)
    }
}

impl BoxSum for u64 {
    type Signed = i64;
    fn signed(self) -> i64 {
        self as i64
    }
    fn signed_from(v: i64) -> i64 {
        v
    }
    fn level(v: u8) -> i64 {
        i64::from(v)
    }
}

/// [`adaptive_threshold`] with its prefix sums in `P`; white where `2·sum < two_n·s + k0`.
/// `col` and `prefix` are the scratch buffers.
#[inline(always)]
fn threshold_with<P: BoxSum>(
    src: Rows<'_>,
    dst: &mut [u8],
    block: u32,
    (two_n, k0): (i64, i64),
    col: &mut Vec<u32>,
    prefix: &mut Vec<P>,
) {
    let (w, h) = (src.width, src.height);
    let r = (block / 2) as usize;
    let clamp = |i: isize, len: usize| i.clamp(0, len as isize - 1) as usize;
    let (two, two_n, k0) = (P::signed_from(2), P::signed_from(two_n), P::signed_from(k0));
    col.clear();
    col.resize(w, 0);
    for dy in -(r as isize)..=(r as isize) {
        let line = src.row(clamp(dy, h));
        for (c, &v) in col.iter_mut().zip(line) {
            *c += u32::from(v);
        }
    }
    prefix.clear();
    prefix.resize(w + 2 * r + 1, P::default());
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
        let mut acc = P::default();
        for p in head {
            acc = acc + P::from(col[0]);
            *p = acc;
        }
        for (p, &c) in body.iter_mut().zip(col.iter()) {
            acc = acc + P::from(c);
            *p = acc;
        }
        for p in tail {
            acc = acc + P::from(col[w - 1]);
            *p = acc;
        }
        let line = src.row(y);
        let out = &mut dst[y * w..][..w];
        let (lo, hi) = (&prefix[..w], &prefix[2 * r + 1..2 * r + 1 + w]);
        for (((o, &s), &l), &u) in out.iter_mut().zip(line).zip(lo).zip(hi) {
            let sum = (u - l).signed();
            *o = if two * sum < two_n * P::level(s) + k0 {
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
    /// Prefix sums of the edge-replicated column sums of one row, when they fit 32 bits.
    prefix32: Vec<u32>,
    /// The same when they do not.
    prefix64: Vec<u64>,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_32_and_64_bit_sums_give_the_same_image() {
        let (w, h) = (97, 83);
        let pixels = super::super::test_pixels(w * h, 11);
        let src = Rows {
            data: &pixels,
            width: w,
            height: h,
            stride: w,
        };
        for (block, offset) in [(3, 0.0), (11, 5.0), (61, 5.0), (61, -7.5), (201, 2.0)] {
            let n = i64::from(block) * i64::from(block);
            let idelta = f64::ceil(offset) as i64;
            let k = (2 * n, (2 * idelta - 1) * n);
            let (mut narrow, mut wide) = (vec![0; w * h], vec![0; w * h]);
            let (mut col, mut p32, mut p64) = (Vec::new(), Vec::new(), Vec::new());
            threshold_with::<u32>(src, &mut narrow, block, k, &mut col, &mut p32);
            threshold_with::<u64>(src, &mut wide, block, k, &mut col, &mut p64);
            assert_eq!(narrow, wide, "block {block}, offset {offset}");
            assert!(narrow.contains(&0) && narrow.contains(&255));
        }
    }
}
