//! A batch of frames at every input size a model set's networks take. A set whose networks
//! all take one size (the usual case) has one tensor here; a set whose edge networks read a
//! finer frame than its surface networks (`train --edge-input 64`) has one per size, the same
//! frames in the same order.

use candle_core::{Result, Tensor, bail};

/// The same frames, `[n, 1, px, px]` f32 in [0, 1], at each input side `px` (pixels).
#[derive(Debug, Clone)]
pub struct Inputs {
    sizes: Vec<(usize, Tensor)>,
}

impl Inputs {
    /// The batch at one size.
    pub fn single(px: usize, frames: Tensor) -> Self {
        Self {
            sizes: vec![(px, frames)],
        }
    }

    /// The batch at several sizes; fails unless every tensor is `[n, 1, px, px]` with the same
    /// `n` and no size is given twice.
    pub fn new(mut sizes: Vec<(usize, Tensor)>) -> Result<Self> {
        sizes.sort_by_key(|(px, _)| *px);
        let Some((_, first)) = sizes.first() else {
            bail!("a batch of frames needs at least one input size");
        };
        let n = first.dim(0)?;
        for (i, (px, frames)) in sizes.iter().enumerate() {
            if frames.dims() != [n, 1, *px, *px] {
                bail!(
                    "frames at {px} px have shape {:?}; expected [{n}, 1, {px}, {px}]",
                    frames.dims()
                );
            }
            if i > 0 && sizes[i - 1].0 == *px {
                bail!("input size {px} px given twice");
            }
        }
        Ok(Self { sizes })
    }

    /// The frames at side `px`; fails naming the sizes there are if it is not one of them.
    pub fn at(&self, px: usize) -> Result<&Tensor> {
        match self.sizes.iter().find(|(p, _)| *p == px) {
            Some((_, frames)) => Ok(frames),
            None => bail!(
                "the model set needs frames at {px} px; the batch has {:?} px",
                self.input_sizes()
            ),
        }
    }

    /// The input sides, pixels, smallest first.
    pub fn input_sizes(&self) -> Vec<usize> {
        self.sizes.iter().map(|(px, _)| *px).collect()
    }

    /// Number of frames.
    pub fn len(&self) -> usize {
        self.sizes[0].1.dims()[0]
    }

    /// Whether the batch has no frames.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// `f` applied to the frames at every size (a slice, a selection, a mirror).
    pub fn map(&self, f: impl Fn(&Tensor) -> Result<Tensor>) -> Result<Self> {
        let sizes = self
            .sizes
            .iter()
            .map(|(px, frames)| Ok((*px, f(frames)?)))
            .collect::<Result<_>>()?;
        Ok(Self { sizes })
    }

    /// Frames `start .. start + len`.
    pub fn narrow(&self, start: usize, len: usize) -> Result<Self> {
        self.map(|frames| frames.narrow(0, start, len))
    }

    /// The batches one after the other (all at the same sizes).
    pub fn cat(parts: &[Inputs]) -> Result<Self> {
        let Some(first) = parts.first() else {
            bail!("nothing to concatenate");
        };
        let sizes = first
            .sizes
            .iter()
            .map(|(px, _)| {
                let at: Vec<&Tensor> = parts.iter().map(|p| p.at(*px)).collect::<Result<_>>()?;
                Ok((*px, Tensor::cat(&at, 0)?))
            })
            .collect::<Result<_>>()?;
        Ok(Self { sizes })
    }
}

#[cfg(test)]
mod tests {
    use candle_core::Device;

    use super::*;

    fn frames(n: usize, px: usize, value: f32) -> Tensor {
        Tensor::full(value, (n, 1, px, px), &Device::Cpu).unwrap()
    }

    #[test]
    fn each_size_is_found_and_a_missing_one_is_named() {
        let inputs = Inputs::new(vec![(64, frames(3, 64, 1.0)), (32, frames(3, 32, 0.5))]).unwrap();
        assert_eq!(inputs.input_sizes(), vec![32, 64]);
        assert_eq!(inputs.len(), 3);
        assert_eq!(inputs.at(64).unwrap().dims(), &[3, 1, 64, 64]);
        let err = inputs.at(128).unwrap_err().to_string();
        assert!(err.contains("128 px") && err.contains("[32, 64]"), "{err}");
    }

    #[test]
    fn mismatched_batches_are_refused() {
        assert!(Inputs::new(vec![(32, frames(3, 32, 0.0)), (64, frames(2, 64, 0.0))]).is_err());
        assert!(Inputs::new(vec![(32, frames(3, 64, 0.0))]).is_err());
        assert!(Inputs::new(vec![(32, frames(1, 32, 0.0)), (32, frames(1, 32, 0.0))]).is_err());
        assert!(Inputs::new(Vec::new()).is_err());
    }

    #[test]
    fn slices_and_concatenations_keep_every_size_in_step() {
        let inputs = Inputs::new(vec![(32, frames(4, 32, 0.5)), (64, frames(4, 64, 1.0))]).unwrap();
        let both =
            Inputs::cat(&[inputs.narrow(1, 2).unwrap(), inputs.narrow(0, 1).unwrap()]).unwrap();
        assert_eq!(both.len(), 3);
        assert_eq!(both.at(32).unwrap().dims(), &[3, 1, 32, 32]);
        assert_eq!(both.at(64).unwrap().dims(), &[3, 1, 64, 64]);
    }
}
