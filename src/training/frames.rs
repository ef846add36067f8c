//! A dataset's frames as network inputs: each image read once, preprocessed if it needs it,
//! and resized to every input size asked for.

use anyhow::{Context, Result};
use candle_core::{Device, Tensor};
use image::GrayImage;
use tacpalm_perception::Inputs;
use tacpalm_perception::dataset::{Sample, Table, needs_preprocessing};
use tacpalm_sensor::preprocess::{Preprocessing, Preprocessor, Resize};

use crate::progress::progress_bar;

/// Loads every frame as `[n, 1, px, px]` f32 in [0, 1], preprocessing those that need it.
pub fn load_frames(table: &Table, scene_pre: &Preprocessing, px: usize) -> Result<Tensor> {
    let mut sizes = load_sizes(table, scene_pre, &[px])?;
    Ok(sizes.remove(0).1)
}

/// Loads every frame at each side in `sizes` (pixels; each image is read once).
pub fn load_inputs(table: &Table, scene_pre: &Preprocessing, sizes: &[usize]) -> Result<Inputs> {
    Ok(Inputs::new(load_sizes(table, scene_pre, sizes)?)?)
}

/// A dataset's frames at the sizes its networks take, read on first use: a training that
/// takes every network from other sets reads none.
pub(super) struct LazyInputs<'a> {
    table: &'a Table,
    scene_pre: &'a Preprocessing,
    sizes: Vec<usize>,
    loaded: std::cell::OnceCell<Inputs>,
}

impl<'a> LazyInputs<'a> {
    /// The frames of `table` at each side in `sizes` (pixels), not read yet.
    pub fn new(table: &'a Table, scene_pre: &'a Preprocessing, sizes: Vec<usize>) -> Self {
        Self {
            table,
            scene_pre,
            sizes,
            loaded: std::cell::OnceCell::new(),
        }
    }

    /// Every frame at side `px`, `[n, 1, px, px]` (all sizes are read the first time).
    pub fn at(&self, px: usize) -> Result<&Tensor> {
        if self.loaded.get().is_none() {
            let inputs = load_inputs(self.table, self.scene_pre, &self.sizes)?;
            // Set just above if it was empty; a second set cannot happen.
            let _ = self.loaded.set(inputs);
        }
        let inputs = self.loaded.get().context("frames not loaded")?;
        Ok(inputs.at(px)?)
    }
}

fn load_sizes(
    table: &Table,
    scene_pre: &Preprocessing,
    sizes: &[usize],
) -> Result<Vec<(usize, Tensor)>> {
    let mut raw_pre = Preprocessor::new(scene_pre.clone())?;
    let mut outputs = sizes
        .iter()
        .map(|&px| {
            let side = u32::try_from(px).context("input size too large")?;
            let to_input = Preprocessor::new(Preprocessing {
                resize: Some(Resize {
                    width: side,
                    height: side,
                }),
                ..Preprocessing::default()
            })?;
            Ok((
                side,
                to_input,
                Vec::with_capacity(table.samples.len() * px * px),
            ))
        })
        .collect::<Result<Vec<_>>>()?;
    let bar = progress_bar(table.samples.len() as u64, "loading frames");
    let (mut processed, mut sized) = (GrayImage::new(1, 1), GrayImage::new(1, 1));
    for sample in &table.samples {
        let frame = sample_frame(sample, &mut raw_pre, &mut processed)?;
        for (side, to_input, data) in &mut outputs {
            let input = if frame.dimensions() == (*side, *side) {
                frame
            } else {
                to_input.process(frame, &mut sized)?;
                &sized
            };
            data.extend(input.as_raw().iter().map(|&v| f32::from(v) / 255.0));
        }
        bar.inc(1);
    }
    bar.finish_and_clear();
    outputs
        .into_iter()
        .map(|(side, _, data)| {
            let px = side as usize;
            let frames = Tensor::from_vec(data, (table.samples.len(), 1, px, px), &Device::Cpu)?;
            Ok((px, frames))
        })
        .collect()
}

fn sample_frame<'a>(
    sample: &Sample,
    pre: &mut Preprocessor,
    buf: &'a mut GrayImage,
) -> Result<&'a GrayImage> {
    let image = sample.load_image()?;
    if needs_preprocessing(&image) {
        pre.process(&image, buf)
            .with_context(|| format!("preprocessing {}", sample.image.display()))?;
    } else {
        *buf = image;
    }
    Ok(buf)
}
