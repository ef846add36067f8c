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
use tacpalm_core::VectorUnit;

mod area;
mod threshold;

use area::{AreaScratch, resize_area};
use threshold::{ThresholdScratch, adaptive_threshold};

/// Which preprocessing steps to run, in the fixed order crop → resize → threshold.
///
/// `Preprocessing::default()` runs no step (the output is a copy of the input).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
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
#[serde(default, deny_unknown_fields)]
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

/// Largest side of a resize target, pixels: eight times the Bristol pipeline's 128. The
/// output is thresholded and compared by SSIM every frame: at 1024 × 1024 that is some tens
/// of milliseconds, at 4096 × 4096 about a second a frame (a 20 s scene runs for ten minutes),
/// 65 535 takes minutes a frame and 2³² − 1 asks for hundreds of gigabytes.
pub const MAX_RESIZE_SIDE: u32 = 1024;

/// Target size of an area-interpolated resize (OpenCV `INTER_AREA`), pixels.
///
/// Each output pixel is the average of the source area it covers, weighted by
/// coverage. OpenCV switches to a bilinear variant when enlarging; here
/// enlarging uses the same coverage rule, which differs from OpenCV.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Resize {
    /// Output width, pixels; in [1, [`MAX_RESIZE_SIDE`]].
    pub width: u32,
    /// Output height, pixels; in [1, [`MAX_RESIZE_SIDE`]].
    pub height: u32,
}

/// Adaptive mean threshold (OpenCV `ADAPTIVE_THRESH_MEAN_C` + `THRESH_BINARY`).
///
/// A pixel becomes 255 where `src > mean − offset`, else 0, where `mean` is the
/// mean grey level of the `block × block` square centred on it (replicating
/// edge pixels outside the image), rounded to the nearest integer, and the
/// offset is rounded up to an integer (OpenCV's `cvCeil(delta)`).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct AdaptiveThreshold {
    /// Side of the averaging square, pixels; odd, ≥ 3 and ≤ [`Self::MAX_BLOCK`].
    pub block: u32,
    /// Subtracted from the local mean, grey levels (OpenCV's `C`); may be negative; finite
    /// and within ±[`Self::MAX_OFFSET`].
    pub offset: f32,
}

impl AdaptiveThreshold {
    /// Largest accepted block side, pixels (keeps the integer sums in range).
    pub const MAX_BLOCK: u32 = 65_535;
    /// Largest accepted offset magnitude, grey levels: beyond ±255 every pixel comes out the
    /// same.
    pub const MAX_OFFSET: f32 = 255.0;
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
    /// The resize target is larger than [`MAX_RESIZE_SIDE`] a side.
    #[error(
        "resize.width and resize.height must be at most {MAX_RESIZE_SIDE} pixels, got {width}x{height}"
    )]
    ResizeTooLarge {
        /// Configured width, pixels.
        width: u32,
        /// Configured height, pixels.
        height: u32,
    },
    /// The threshold offset is NaN, infinite or beyond [`AdaptiveThreshold::MAX_OFFSET`].
    #[error("adaptive threshold offset must be finite and within ±255 grey levels, got {offset}")]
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
    /// Resized frame.
    resize_buf: Vec<u8>,
    /// Area-resize state.
    area: AreaScratch,
    /// Threshold buffers.
    thr: ThresholdScratch,
}

impl Preprocessing {
    /// Checks the steps: threshold block odd and ≥ 3, offset finite and within ±255,
    /// non-empty crop and resize sizes, resize sides at most [`MAX_RESIZE_SIDE`].
    ///
    /// # Errors
    /// The first invalid setting found.
    pub fn validate(&self) -> Result<(), PreprocessError> {
        if let Some(Crop { width, height, .. }) = self.crop
            && (width == 0 || height == 0)
        {
            return Err(PreprocessError::EmptyCrop { width, height });
        }
        if let Some(Resize { width, height }) = self.resize {
            if width == 0 || height == 0 {
                return Err(PreprocessError::EmptyResize { width, height });
            }
            if width > MAX_RESIZE_SIDE || height > MAX_RESIZE_SIDE {
                return Err(PreprocessError::ResizeTooLarge { width, height });
            }
        }
        if let Some(t) = self.threshold {
            if t.block < 3 || t.block.is_multiple_of(2) || t.block > AdaptiveThreshold::MAX_BLOCK {
                return Err(PreprocessError::BadBlock { block: t.block });
            }
            if !(t.offset.is_finite() && t.offset.abs() <= AdaptiveThreshold::MAX_OFFSET) {
                return Err(PreprocessError::BadOffset { offset: t.offset });
            }
        }
        Ok(())
    }
}

impl Preprocessor {
    /// Validates `cfg` ([`Preprocessing::validate`]).
    ///
    /// # Errors
    /// The first invalid setting found.
    pub fn new(cfg: Preprocessing) -> Result<Self, PreprocessError> {
        cfg.validate()?;
        Ok(Self {
            cfg,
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
        match VectorUnit::detect() {
            // SAFETY: the CPU has AVX-512 F, BW, DQ and VL (`VectorUnit::Avx512`).
            VectorUnit::Avx512 => unsafe { self.run_avx512(raw, out) },
            // SAFETY: the CPU has AVX2 (`VectorUnit::Avx2Fma`).
            VectorUnit::Avx2Fma => unsafe { self.run_avx2(raw, out) },
            VectorUnit::Portable => self.run(raw, out, VectorUnit::Portable),
        }
        #[cfg(not(target_arch = "x86_64"))]
        self.run(raw, out, VectorUnit::Portable);
        Ok(())
    }

    /// [`Preprocessor::run`] compiled for AVX-512.
    ///
    /// # Safety
    /// The CPU must support AVX-512 F, BW, DQ and VL.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f,avx512bw,avx512dq,avx512vl")]
    unsafe fn run_avx512(&mut self, raw: &GrayImage, out: &mut GrayImage) {
        self.run(raw, out, VectorUnit::Avx512);
    }

    /// [`Preprocessor::run`] compiled for AVX2.
    ///
    /// # Safety
    /// The CPU must support AVX2.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn run_avx2(&mut self, raw: &GrayImage, out: &mut GrayImage) {
        self.run(raw, out, VectorUnit::Avx2Fma);
    }

    /// The steps of [`Preprocessor::process`] on a checked frame and a sized `out`; inlined
    /// into each of its vector-unit variants, `unit` the one it runs on (integer and unfused
    /// f32 arithmetic only, so every variant gives the same bytes).
    #[inline(always)]
    fn run(&mut self, raw: &GrayImage, out: &mut GrayImage, unit: VectorUnit) {
        let (out_w, out_h) = out.dimensions();
        // (an image's container may be longer than its pixels)
        let dst = &mut out.as_mut()[..out_w as usize * out_h as usize];
        let (w, h) = (raw.width() as usize, raw.height() as usize);
        let mut src = Rows {
            data: &raw.as_raw()[..w * h],
            width: w,
            height: h,
            stride: w,
        };
        if let Some(c) = self.cfg.crop {
            // read in place: the crop's rows stay a frame's width apart
            let (x, y, cw, ch) = (
                c.x as usize,
                c.y as usize,
                c.width as usize,
                c.height as usize,
            );
            src = Rows {
                data: &src.data[y * w + x..(y + ch - 1) * w + x + cw],
                width: cw,
                height: ch,
                stride: w,
            };
        }
        if let Some(r) = self.cfg.resize {
            let (rw, rh) = (r.width as usize, r.height as usize);
            self.resize_buf.resize(rw * rh, 0);
            resize_area(src, &mut self.resize_buf, (rw, rh), &mut self.area, unit);
            src = Rows {
                data: &self.resize_buf,
                width: rw,
                height: rh,
                stride: rw,
            };
        }
        match self.cfg.threshold {
            Some(t) => adaptive_threshold(src, dst, t, &mut self.thr),
            None => {
                for (r, line) in dst.chunks_exact_mut(src.width).enumerate() {
                    line.copy_from_slice(src.row(r));
                }
            }
        }
    }
}

/// A grey image's pixels whose rows lie `stride` bytes apart (a crop of a frame, in place).
#[derive(Debug, Clone, Copy)]
struct Rows<'a> {
    data: &'a [u8],
    width: usize,
    height: usize,
    stride: usize,
}

impl<'a> Rows<'a> {
    /// Row `r` (`width` pixels).
    #[inline(always)]
    fn row(&self, r: usize) -> &'a [u8] {
        &self.data[r * self.stride..r * self.stride + self.width]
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

/// `count` pseudo-random grey levels from `seed` (a linear congruential generator's top
/// bytes), for the step modules' tests.
#[cfg(test)]
fn test_pixels(count: usize, mut seed: u32) -> Vec<u8> {
    (0..count)
        .map(|_| {
            seed = seed.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
            (seed >> 24) as u8
        })
        .collect()
}
