//! 4-connected blobs of pixels: the pins of a frame, the skin's disc. Plain functions.

use image::GrayImage;

/// A 4-connected blob of pixels on one side of a level: its size, bounding box and centroid.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Blob {
    /// Area, pixels.
    pub pixels: usize,
    /// Smallest column and row it covers.
    pub min: (usize, usize),
    /// Largest column and row it covers.
    pub max: (usize, usize),
    /// Whether it reaches the frame's edge.
    pub touches_edge: bool,
    /// Sum of its pixels' centres (column, row), for the centroid.
    sum: (f64, f64),
}

impl Blob {
    /// The centre of its bounding box (column, row), pixels.
    pub fn centre(&self) -> (f64, f64) {
        (
            (self.min.0 + self.max.0 + 1) as f64 / 2.0,
            (self.min.1 + self.max.1 + 1) as f64 / 2.0,
        )
    }

    /// Its centroid (column, row), pixels (pixel centres at +0.5).
    pub fn centroid(&self) -> (f64, f64) {
        let n = self.pixels.max(1) as f64;
        (self.sum.0 / n, self.sum.1 / n)
    }
}

/// The 4-connected blobs of the pixels `inside` says belong, in the order of their first
/// pixel (row by row).
pub fn blobs(frame: &GrayImage, inside: impl Fn(u8) -> bool) -> Vec<Blob> {
    let (w, h) = (frame.width() as usize, frame.height() as usize);
    let px = frame.as_raw();
    let mut seen = vec![false; w * h];
    let mut stack = Vec::new();
    let mut out = Vec::new();
    for start in 0..w * h {
        if seen[start] || !inside(px[start]) {
            continue;
        }
        seen[start] = true;
        stack.push(start);
        let mut blob = Blob {
            pixels: 0,
            min: (usize::MAX, usize::MAX),
            max: (0, 0),
            touches_edge: false,
            sum: (0.0, 0.0),
        };
        while let Some(i) = stack.pop() {
            let (x, y) = (i % w, i / w);
            blob.pixels += 1;
            blob.min = (blob.min.0.min(x), blob.min.1.min(y));
            blob.max = (blob.max.0.max(x), blob.max.1.max(y));
            blob.touches_edge |= x == 0 || y == 0 || x + 1 == w || y + 1 == h;
            blob.sum = (blob.sum.0 + x as f64 + 0.5, blob.sum.1 + y as f64 + 0.5);
            let next = [
                (x > 0).then(|| i - 1),
                (x + 1 < w).then(|| i + 1),
                (y > 0).then(|| i - w),
                (y + 1 < h).then(|| i + w),
            ];
            for n in next.into_iter().flatten() {
                if !seen[n] && inside(px[n]) {
                    seen[n] = true;
                    stack.push(n);
                }
            }
        }
        out.push(blob);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn blobs_are_4_connected_with_their_box_and_centroid() {
        let mut frame = GrayImage::new(6, 4);
        for (x, y) in [(1, 1), (2, 1), (1, 2), (4, 2), (5, 3)] {
            frame.put_pixel(x, y, image::Luma([255]));
        }
        let found = blobs(&frame, |v| v >= 128);
        // (4, 2) and (5, 3) touch only at a corner: two blobs.
        assert_eq!(found.len(), 3);
        let first = found[0];
        assert_eq!((first.pixels, first.min, first.max), (3, (1, 1), (2, 2)));
        assert!(!first.touches_edge && found[2].touches_edge);
        let (cx, cy) = first.centroid();
        assert!((cx - 11.0 / 6.0).abs() < 1e-12 && (cy - 11.0 / 6.0).abs() < 1e-12);
        assert_eq!(first.centre(), (2.0, 2.0));
    }
}
