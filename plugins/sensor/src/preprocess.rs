//! Bristol-style TacTip frame preprocessing: crop → resize → adaptive threshold.
//!
//! Each step is optional and configured by [`Preprocessing`], which (de)serialises
//! with serde (it lives in RON scene files; missing fields take their defaults).
//! Frames are 8-bit grey; convert camera RGB frames first with [`rgb_to_gray`].
//!
//! The steps reproduce OpenCV, which the Bristol TacTip pipeline uses:
//!
//! * [`Resize`] is `cv2.resize(.., interpolation=INTER_AREA)` (within ±1 grey
//!   level when downscaling; identical on the test fixtures);
//! * [`AdaptiveThreshold`] is `cv2.adaptiveThreshold(.., 255, ADAPTIVE_THRESH_MEAN_C,
//!   THRESH_BINARY, block, offset)` with its `BORDER_REPLICATE` box mean rounded
//!   to a grey level, bit for bit;
//! * [`rgb_to_gray`] is `cv2.cvtColor(.., COLOR_RGB2GRAY)` bit for bit.
//!
//! [`Preprocessor`] holds the scratch buffers: in steady state (same raw frame
//! size) [`Preprocessor::process`] allocates nothing.

use image::{GrayImage, RgbImage};
use serde::{Deserialize, Serialize};

mod threshold;

use threshold::{ThresholdScratch, adaptive_threshold};

/// Which preprocessing steps to run, in the fixed order crop → resize → threshold.
///
/// `Preprocessing::default()` runs no step (the output is a copy of the input).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default)]
pub struct Preprocessing {
    /// Region of the raw frame to keep; `None` keeps all of it.
    pub crop: Option<Crop>,
    /// Output size after cropping; `None` keeps the cropped size.
    pub resize: Option<Resize>,
    /// Binarisation; `None` keeps grey levels.
    pub threshold: Option<AdaptiveThreshold>,
}

impl Preprocessing {
    /// The Bristol TacTip preset: optional `crop`, area-resize to 128×128, then
    /// adaptive mean threshold with a 61×61 block and offset 5.
    pub fn bristol(crop: Option<Crop>) -> Self {
        let (resize, threshold) = (
            Resize {
                width: 128,
                height: 128,
            },
            AdaptiveThreshold {
                block: 61,
                offset: 5.0,
            },
        );
        Self {
            crop,
            resize: Some(resize),
            threshold: Some(threshold),
        }
    }
}

/// A rectangle of the raw frame, in pixels; `(x, y)` is its top-left corner
/// (x right, y down, origin at the frame's top-left pixel).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(default)]
pub struct Crop {
    /// Left column, pixels.
    pub x: u32,
    /// Top row, pixels.
    pub y: u32,
    /// Width, pixels (> 0).
    pub width: u32,
    /// Height, pixels (> 0).
    pub height: u32,
}

/// Target size of an area-interpolated resize (OpenCV `INTER_AREA`), pixels.
///
/// Each output pixel is the average of the source area it covers, weighted by
/// coverage. OpenCV switches to a bilinear variant when enlarging; here
/// enlarging uses the same coverage rule, which differs from OpenCV.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(default)]
pub struct Resize {
    /// Output width, pixels (> 0).
    pub width: u32,
    /// Output height, pixels (> 0).
    pub height: u32,
}

/// Adaptive mean threshold (OpenCV `ADAPTIVE_THRESH_MEAN_C` + `THRESH_BINARY`).
///
/// A pixel becomes 255 where `src > mean − offset`, else 0, where `mean` is the
/// mean grey level of the `block × block` square centred on it (replicating
/// edge pixels outside the image), rounded to the nearest integer, and the
/// offset is rounded up to an integer (OpenCV's `cvCeil(delta)`).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(default)]
pub struct AdaptiveThreshold {
    /// Side of the averaging square, pixels; odd, ≥ 3 and ≤ [`Self::MAX_BLOCK`].
    pub block: u32,
    /// Subtracted from the local mean, grey levels (OpenCV's `C`); may be negative.
    pub offset: f32,
}

impl AdaptiveThreshold {
    /// Largest accepted block side, pixels (keeps the integer sums in range).
    pub const MAX_BLOCK: u32 = 65_535;
}

/// Why a configuration or a frame was rejected.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PreprocessError {
    /// The crop rectangle has zero width or height.
    #[error("crop must be non-empty, got {width}x{height} pixels")]
    EmptyCrop {
        /// Configured crop width, pixels.
        width: u32,
        /// Configured crop height, pixels.
        height: u32,
    },
    /// The resize target has zero width or height.
    #[error("resize target must be non-empty, got {width}x{height} pixels")]
    EmptyResize {
        /// Configured width, pixels.
        width: u32,
        /// Configured height, pixels.
        height: u32,
    },
    /// The threshold block is even, smaller than 3 or larger than
    /// [`AdaptiveThreshold::MAX_BLOCK`].
    #[error("adaptive threshold block must be odd, >= 3 and <= 65535, got {block}")]
    BadBlock {
        /// Configured block side, pixels.
        block: u32,
    },
    /// The threshold offset is NaN or infinite.
    #[error("adaptive threshold offset must be finite, got {offset}")]
    BadOffset {
        /// Configured offset, grey levels.
        offset: f32,
    },
    /// The crop rectangle does not lie inside the frame.
    #[error(
        "crop {width}x{height} at ({x}, {y}) does not fit in the {frame_width}x{frame_height} frame"
    )]
    CropOutsideFrame {
        /// Crop left column, pixels.
        x: u32,
        /// Crop top row, pixels.
        y: u32,
        /// Crop width, pixels.
        width: u32,
        /// Crop height, pixels.
        height: u32,
        /// Frame width, pixels.
        frame_width: u32,
        /// Frame height, pixels.
        frame_height: u32,
    },
    /// The raw frame has no pixels.
    #[error("frame is empty ({width}x{height} pixels)")]
    EmptyFrame {
        /// Frame width, pixels.
        width: u32,
        /// Frame height, pixels.
        height: u32,
    },
}

/// Runs a validated [`Preprocessing`] on frames, reusing its buffers.
#[derive(Debug, Clone)]
pub struct Preprocessor {
    cfg: Preprocessing,
    /// Cropped frame.
    crop_buf: Vec<u8>,
    /// Resized frame.
    resize_buf: Vec<u8>,
    /// Area-resize state.
    area: AreaScratch,
    /// Threshold buffers.
    thr: ThresholdScratch,
}

impl Preprocessor {
    /// Validates `cfg`: threshold block odd and ≥ 3, finite offset, non-empty crop
    /// and resize sizes.
    ///
    /// # Errors
    /// The first invalid setting found.
    pub fn new(cfg: Preprocessing) -> Result<Self, PreprocessError> {
        if let Some(Crop { width, height, .. }) = cfg.crop
            && (width == 0 || height == 0)
        {
            return Err(PreprocessError::EmptyCrop { width, height });
        }
        if let Some(Resize { width, height }) = cfg.resize
            && (width == 0 || height == 0)
        {
            return Err(PreprocessError::EmptyResize { width, height });
        }
        if let Some(t) = cfg.threshold {
            if t.block < 3 || t.block.is_multiple_of(2) || t.block > AdaptiveThreshold::MAX_BLOCK {
                return Err(PreprocessError::BadBlock { block: t.block });
            }
            if !t.offset.is_finite() {
                return Err(PreprocessError::BadOffset { offset: t.offset });
            }
        }
        Ok(Self {
            cfg,
            crop_buf: Vec::new(),
            resize_buf: Vec::new(),
            area: AreaScratch::default(),
            thr: ThresholdScratch::default(),
        })
    }

    /// The configuration this preprocessor runs.
    pub fn config(&self) -> &Preprocessing {
        &self.cfg
    }

    /// Size of the output for a raw frame of `width × height` pixels.
    ///
    /// # Errors
    /// As [`Preprocessor::process`] for a frame of that size.
    pub fn output_size(&self, width: u32, height: u32) -> Result<(u32, u32), PreprocessError> {
        if width == 0 || height == 0 {
            return Err(PreprocessError::EmptyFrame { width, height });
        }
        let (frame_width, frame_height) = (width, height);
        let mut size = (width, height);
        if let Some(Crop {
            x,
            y,
            width,
            height,
        }) = self.cfg.crop
        {
            let fits = u64::from(x) + u64::from(width) <= u64::from(frame_width)
                && u64::from(y) + u64::from(height) <= u64::from(frame_height);
            if !fits {
                let (w, h) = (frame_width, frame_height);
                return Err(PreprocessError::CropOutsideFrame {
                    x,
                    y,
                    width,
                    height,
                    frame_width: w,
                    frame_height: h,
                });
            }
            size = (width, height);
        }
        if let Some(r) = self.cfg.resize {
            size = (r.width, r.height);
        }
        Ok(size)
    }

    /// Runs the configured steps on the grey frame `raw`, writing into `out`.
    ///
    /// `out` is reallocated only when its size differs from the output size
    /// ([`Preprocessor::output_size`]); otherwise it is overwritten in place.
    ///
    /// # Errors
    /// [`PreprocessError::EmptyFrame`] for a 0-pixel frame,
    /// [`PreprocessError::CropOutsideFrame`] if the crop does not fit.
    pub fn process(&mut self, raw: &GrayImage, out: &mut GrayImage) -> Result<(), PreprocessError> {
        let (out_w, out_h) = self.output_size(raw.width(), raw.height())?;
        if out.dimensions() != (out_w, out_h) {
            *out = GrayImage::new(out_w, out_h);
        }
        #[cfg(target_arch = "x86_64")]
        {
            use std::arch::is_x86_feature_detected as has;
            if has!("avx512f") && has!("avx512bw") && has!("avx512dq") && has!("avx512vl") {
                // SAFETY: the CPU has these features, checked just above.
                unsafe { self.run_avx512(raw, out) };
                return Ok(());
            }
            if has!("avx2") {
                // SAFETY: the CPU has AVX2, checked just above.
                unsafe { self.run_avx2(raw, out) };
                return Ok(());
            }
        }
        self.run(raw, out);
        Ok(())
    }

    /// [`Preprocessor::run`] compiled for AVX-512.
    ///
    /// # Safety
    /// The CPU must support AVX-512 F, BW, DQ and VL.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f,avx512bw,avx512dq,avx512vl")]
    unsafe fn run_avx512(&mut self, raw: &GrayImage, out: &mut GrayImage) {
        self.run(raw, out);
    }

    /// [`Preprocessor::run`] compiled for AVX2.
    ///
    /// # Safety
    /// The CPU must support AVX2.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn run_avx2(&mut self, raw: &GrayImage, out: &mut GrayImage) {
        self.run(raw, out);
    }

    /// The steps of [`Preprocessor::process`] on a checked frame and a sized `out`; inlined
    /// into each of its vector-unit variants (integer and unfused f32 arithmetic only, so
    /// every variant gives the same bytes).
    #[inline(always)]
    fn run(&mut self, raw: &GrayImage, out: &mut GrayImage) {
        let (out_w, out_h) = out.dimensions();
        // (an image's container may be longer than its pixels)
        let dst = &mut out.as_mut()[..out_w as usize * out_h as usize];
        let (mut w, mut h) = (raw.width() as usize, raw.height() as usize);
        let mut src = &raw.as_raw()[..w * h];
        if let Some(c) = self.cfg.crop {
            let (x, y, cw) = (c.x as usize, c.y as usize, c.width as usize);
            self.crop_buf.resize(cw * c.height as usize, 0);
            for (row, line) in self.crop_buf.chunks_exact_mut(cw).enumerate() {
                let at = (y + row) * w + x;
                line.copy_from_slice(&src[at..at + cw]);
            }
            (src, w, h) = (&self.crop_buf, cw, c.height as usize);
        }
        if let Some(r) = self.cfg.resize {
            let (rw, rh) = (r.width as usize, r.height as usize);
            self.resize_buf.resize(rw * rh, 0);
            resize_area(src, w, h, &mut self.resize_buf, rw, rh, &mut self.area);
            (src, w, h) = (&self.resize_buf, rw, rh);
        }
        match self.cfg.threshold {
            Some(t) => adaptive_threshold(src, w, h, dst, t, &mut self.thr),
            None => dst.copy_from_slice(src),
        }
    }
}

/// Grey level of an RGB image, as OpenCV's `cvtColor(COLOR_RGB2GRAY)`:
/// `0.299 R + 0.587 G + 0.114 B`, in OpenCV 4's 15-bit fixed point
/// (9798, 19235, 3735) / 2¹⁵, rounded half up.
pub fn rgb_to_gray(rgb: &RgbImage) -> GrayImage {
    let (w, h) = rgb.dimensions();
    let mut out = GrayImage::new(w, h);
    for (g, p) in out.iter_mut().zip(rgb.as_raw().chunks_exact(3)) {
        let v = 9798 * u32::from(p[0]) + 19235 * u32::from(p[1]) + 3735 * u32::from(p[2]);
        *g = ((v + (1 << 14)) >> 15) as u8;
    }
    out
}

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
struct AreaScratch {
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
fn resize_area(
    src: &[u8],
    sw: usize,
    sh: usize,
    dst: &mut [u8],
    dw: usize,
    dh: usize,
    s: &mut AreaScratch,
) {
    if (sw, sh) == (dw, dh) {
        dst.copy_from_slice(&src[..sw * sh]);
        return;
    }
    if sw.is_multiple_of(dw) && sh.is_multiple_of(dh) {
        resize_area_int(src, sw, dst, dw, dh, sw / dw, sh / dh);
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
            for (f, &v) in s.line.iter_mut().zip(&src[t.src * sw..(t.src + 1) * sw]) {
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
fn resize_area_int(
    src: &[u8],
    sw: usize,
    dst: &mut [u8],
    dw: usize,
    dh: usize,
    fx: usize,
    fy: usize,
) {
    let area = (fx * fy) as u32;
    let scale = 1.0f32 / area as f32;
    let half_up = fx == 2 && fy == 2;
    for oy in 0..dh {
        let out = &mut dst[oy * dw..(oy + 1) * dw];
        for (ox, o) in out.iter_mut().enumerate() {
            let mut sum = 0u32;
            for y in oy * fy..(oy + 1) * fy {
                let at = y * sw + ox * fx;
                sum += src[at..at + fx].iter().map(|&v| u32::from(v)).sum::<u32>();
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
