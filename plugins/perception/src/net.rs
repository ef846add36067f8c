//! The paper's network (after Bristol's tactile CNN): five blocks of 3×3 convolution (padding 1)
//! → batch norm → activation → 2×2 max-pool, then a dense layer and a linear head. ELU for the
//! surface models, ReLU for the edge models. Input: one gray channel, values in [0, 1]. The
//! convolutions are `tacpalm_conv`'s (im2col + GEMM, forward and backward), and so is each
//! block's batch norm → activation → pool (one fused op each way); in training each whole
//! block is one op (`tacpalm_conv::ConvBlock`).

use candle_core::{DType, Device, Module, Result, Tensor};
use candle_nn::{Linear, VarBuilder, VarMap};
use serde::{Deserialize, Serialize};
use tacpalm_conv::{BatchNormActPool, Conv2dConfig, ConvBlock};

/// The activation after each convolution and the dense layer.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Activation {
    /// Exponential linear unit (α = 1): the surface models.
    Elu,
    /// Rectified linear unit: the edge models.
    Relu,
}

impl Activation {
    fn fused(self) -> tacpalm_conv::Activation {
        match self {
            Activation::Elu => tacpalm_conv::Activation::Elu,
            Activation::Relu => tacpalm_conv::Activation::Relu,
        }
    }
}

/// Largest input side a network may take, pixels.
pub const MAX_INPUT_PX: usize = 1024;
/// Largest channel count of a convolution, and width of the dense layer.
pub const MAX_WIDTH: usize = 1024;
/// Most outputs a network may have.
pub const MAX_OUTPUTS: usize = 1024;

/// The shape of a network.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NetConfig {
    /// Side of the square input, pixels (a multiple of 32: 32, 64 or 128).
    pub input_px: usize,
    /// Output channels of the five convolutions.
    pub channels: [usize; 5],
    /// Width of the dense layer.
    pub dense: usize,
    /// Activation.
    pub activation: Activation,
    /// Network outputs (classes, or regression targets).
    pub outputs: usize,
}

impl NetConfig {
    /// The paper's widths (32, 32, 64, 64, 64; dense 64) at `input_px`.
    pub fn paper(input_px: usize, activation: Activation, outputs: usize) -> Self {
        Self {
            input_px,
            channels: [32, 32, 64, 64, 64],
            dense: 64,
            activation,
            outputs,
        }
    }

    /// Checks the input size divides down through five pools and every width lies within
    /// [`MAX_INPUT_PX`], [`MAX_WIDTH`] and [`MAX_OUTPUTS`] (far beyond any network of the
    /// paper's, small enough that a network's size cannot overflow or exhaust memory).
    pub fn validate(&self) -> Result<()> {
        if self.input_px < 32
            || !self.input_px.is_multiple_of(32)
            || self.input_px > MAX_INPUT_PX
            || self.outputs == 0
            || self.outputs > MAX_OUTPUTS
        {
            candle_core::bail!(
                "network input must be a multiple of 32 pixels up to {MAX_INPUT_PX} (got {}) \
                 and have 1 to {MAX_OUTPUTS} outputs (got {})",
                self.input_px,
                self.outputs
            );
        }
        let widths = self.channels.iter().chain(std::iter::once(&self.dense));
        if widths.clone().any(|&w| w == 0 || w > MAX_WIDTH) {
            candle_core::bail!(
                "network channels {:?} and dense width {} must each lie in 1..={MAX_WIDTH}",
                self.channels,
                self.dense
            );
        }
        Ok(())
    }
}

/// The network, its weights living in a [`VarMap`].
#[derive(Debug, Clone)]
pub struct TactileNet {
    blocks: Vec<ConvBlock>,
    dense: Linear,
    head: Linear,
    activation: Activation,
}

impl TactileNet {
    /// Builds the network, creating (or reusing) its variables under `vb`.
    pub fn new(config: &NetConfig, vb: VarBuilder) -> Result<Self> {
        config.validate()?;
        let conv = Conv2dConfig {
            padding: 1,
            ..Default::default()
        };
        let mut blocks = Vec::new();
        let mut c_in = 1;
        for (i, &c_out) in config.channels.iter().enumerate() {
            let c = tacpalm_conv::nn::conv2d(c_in, c_out, 3, conv, vb.pp(format!("conv{i}")))?;
            let bn = BatchNormActPool::new(
                c_out,
                1e-5,
                config.activation.fused(),
                vb.pp(format!("bn{i}")),
            )?;
            blocks.push(ConvBlock::new(c, bn));
            c_in = c_out;
        }
        let side = config.input_px / 32;
        let flat = c_in * side * side;
        Ok(Self {
            blocks,
            dense: candle_nn::linear(flat, config.dense, vb.pp("dense"))?,
            head: candle_nn::linear(config.dense, config.outputs, vb.pp("head"))?,
            activation: config.activation,
        })
    }

    /// Builds a network of shape `config` with the weights in the safetensors file `path`;
    /// fails if the file is missing or lacks a tensor of the shape, or has one of the wrong
    /// size. The weights are the file's tensors themselves (nothing is initialised first and
    /// then overwritten), for inference: a network to train comes from a [`VarMap`].
    /// Every weight must be finite: a tensor holding NaN or an infinity is refused, named.
    pub fn load(config: &NetConfig, path: &std::path::Path) -> Result<Self> {
        let tensors = candle_core::safetensors::load(path, &Device::Cpu)?;
        let mut names: Vec<&String> = tensors.keys().collect();
        names.sort();
        for name in names {
            if let Some(i) = first_non_finite(&tensors[name])? {
                candle_core::bail!(
                    "tensor {name} holds a non-finite weight (NaN or infinite) at index {i}; \
                     the weights are damaged or training diverged: train the set again"
                );
            }
        }
        TactileNet::new(
            config,
            VarBuilder::from_tensors(tensors, DType::F32, &Device::Cpu),
        )
    }

    fn act(&self, x: &Tensor) -> Result<Tensor> {
        match self.activation {
            Activation::Elu => x.elu(1.0),
            Activation::Relu => x.relu(),
        }
    }

    /// Outputs for a batch `[n, 1, px, px]`, `train` selecting batch statistics.
    pub fn forward_t(&self, x: &Tensor, train: bool) -> Result<Tensor> {
        let mut x = x.clone();
        for block in &self.blocks {
            x = block.forward_t(&x, train)?;
        }
        let x = self.act(&self.dense.forward(&x.flatten_from(1)?)?)?;
        self.head.forward(&x)
    }
}

/// Index (in row-major order) of the first NaN or infinite value of `t`, if any.
fn first_non_finite(t: &Tensor) -> Result<Option<usize>> {
    if !t.dtype().is_float() {
        return Ok(None);
    }
    let values = t.flatten_all()?.to_dtype(DType::F64)?.to_vec1::<f64>()?;
    Ok(values.iter().position(|v| !v.is_finite()))
}

/// Re-initialises every trainable weight of `vars` from `seed`, since candle's CPU generator
/// cannot be seeded: PyTorch's defaults for `Conv2d` and `Linear` (weights and biases uniform in
/// ±1/√fan-in, fan-in the layer's inputs per output), batch norm at unit scale, zero shift and
/// fresh running statistics.
///
/// Until 2026-12 the weights were He-normal (σ = √(2/fan-in), 2.45× PyTorch's) and the biases
/// uniform in ±0.01: the dense layer and the head then start with outputs several times the
/// [−1, 1] targets (a first loss of ~6 where PyTorch's is ~0.5), and under batch norm Adam's
/// fixed-size steps move the larger convolution weights relatively less. On the stand-in of the
/// real 331-pin edge set (`tacpalm stand-in edge`) that learned the full-circle edge angle to 9°
/// after 8 epochs at 1e-3 and 25° at 1e-4, where these weights reach 4° (issue 36;
/// `tests/yaw_learning.rs`).
pub fn seed_weights(vars: &VarMap, seed: u64) -> Result<()> {
    let data = vars
        .data()
        .lock()
        .map_err(|_| candle_core::Error::Msg("variable map lock poisoned".into()))?;
    let mut names: Vec<&String> = data.keys().collect();
    names.sort();
    let mut rng = SplitMix(seed);
    for name in names {
        let var = &data[name];
        let dims = var.dims().to_vec();
        let n: usize = dims.iter().product();
        let (layer, part) = name.rsplit_once('.').unwrap_or(("", name.as_str()));
        // A batch norm is the layer with running statistics.
        let batch_norm = data.contains_key(&format!("{layer}.running_mean"));
        let values: Vec<f32> = match part {
            "running_mean" => vec![0.0; n],
            "running_var" => vec![1.0; n],
            "weight" if batch_norm => vec![1.0; n],
            "bias" if batch_norm => vec![0.0; n],
            _ => {
                // A weight's fan-in is all but its first dimension; a bias takes its weight's.
                let weight_dims = match part {
                    "bias" => data
                        .get(&format!("{layer}.weight"))
                        .map_or_else(|| dims.clone(), |w| w.dims().to_vec()),
                    _ => dims.clone(),
                };
                let fan_in: usize = weight_dims.iter().skip(1).product();
                let bound = 1.0 / (fan_in.max(1) as f64).sqrt();
                (0..n)
                    .map(|_| ((rng.unit() * 2.0 - 1.0) * bound) as f32)
                    .collect()
            }
        };
        var.set(&Tensor::from_vec(values, dims.as_slice(), var.device())?.to_dtype(var.dtype())?)?;
    }
    Ok(())
}

/// A fresh network with seeded weights on the CPU.
pub fn seeded_net(config: &NetConfig, seed: u64) -> Result<(VarMap, TactileNet)> {
    let vars = VarMap::new();
    let vb = VarBuilder::from_varmap(&vars, DType::F32, &Device::Cpu);
    let net = TactileNet::new(config, vb)?;
    seed_weights(&vars, seed)?;
    Ok((vars, net))
}

/// SplitMix64, for seeded weights and shuffles.
#[derive(Debug, Clone)]
pub(crate) struct SplitMix(pub(crate) u64);

impl SplitMix {
    pub(crate) fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    pub(crate) fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shapes_flow_through_at_both_resolutions() {
        for px in [64, 128] {
            let cfg = NetConfig::paper(px, Activation::Elu, 3);
            let (_, net) = seeded_net(&cfg, 1).unwrap();
            let x = Tensor::zeros((2, 1, px, px), DType::F32, &Device::Cpu).unwrap();
            assert_eq!(net.forward_t(&x, false).unwrap().dims(), [2, 3]);
        }
        assert!(
            NetConfig::paper(100, Activation::Relu, 2)
                .validate()
                .is_err()
        );
    }

    #[test]
    fn saved_weights_load_back_and_mismatches_are_refused() {
        let dir = tempfile::tempdir().unwrap();
        let cfg = NetConfig::paper(64, Activation::Elu, 3);
        let (vars, net) = seeded_net(&cfg, 3).unwrap();
        let path = dir.path().join("w.safetensors");
        vars.save(&path).unwrap();
        let x = Tensor::ones((1, 1, 64, 64), DType::F32, &Device::Cpu).unwrap();
        let loaded = TactileNet::load(&cfg, &path).unwrap();
        assert_eq!(
            net.forward_t(&x, false).unwrap().to_vec2::<f32>().unwrap(),
            loaded
                .forward_t(&x, false)
                .unwrap()
                .to_vec2::<f32>()
                .unwrap()
        );
        assert!(TactileNet::load(&NetConfig::paper(64, Activation::Elu, 4), &path).is_err());
        assert!(TactileNet::load(&cfg, &dir.path().join("none.safetensors")).is_err());
    }

    #[test]
    fn same_seed_same_weights() {
        let cfg = NetConfig::paper(64, Activation::Relu, 2);
        let x = Tensor::ones((1, 1, 64, 64), DType::F32, &Device::Cpu).unwrap();
        let out = |seed| {
            let (_, net) = seeded_net(&cfg, seed).unwrap();
            net.forward_t(&x, false).unwrap().to_vec2::<f32>().unwrap()
        };
        assert_eq!(out(5), out(5));
        assert_ne!(out(5), out(6));
    }
}
