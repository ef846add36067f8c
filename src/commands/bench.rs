//! `tacpalm bench cnn`: times the paper's network as the perception crate builds it — training
//! steps (forward, mean-squared-error, backward, Adam update) in images/s and single-frame
//! inference latency — and writes the numbers as JSON. `bench/cnn_vs_pytorch.py` runs it next
//! to the same network in PyTorch and reports the ratios.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, Result};
use candle_core::{Device, Tensor};
use candle_nn::{AdamW, Optimizer, ParamsAdamW};
use serde::Serialize;
use tacpalm_perception::net::{Activation, NetConfig, seeded_net};

use crate::commands::host::cpu_description;
use crate::output::write_json;

/// Options of `bench cnn`.
#[derive(Debug, Clone, clap::Args)]
pub struct CnnBenchArgs {
    /// Network input side, pixels (a multiple of 32).
    #[arg(long, default_value_t = 64)]
    pub input: usize,
    /// Channels of the five convolutions, comma-separated (the paper's: 32,32,64,64,64).
    #[arg(long, value_delimiter = ',', default_value = "32,32,64,64,64")]
    pub channels: Vec<usize>,
    /// Training mini-batch size.
    #[arg(long, default_value_t = 32)]
    pub batch: usize,
    /// Timed training steps (after 2 warm-up steps).
    #[arg(long, default_value_t = 20)]
    pub steps: usize,
    /// Timed single-frame inferences (after 5 warm-up ones).
    #[arg(long, default_value_t = 200)]
    pub frames: usize,
    /// Write the result here as JSON (stdout always gets a summary).
    #[arg(long)]
    pub json: Option<PathBuf>,
}

/// What `bench cnn` measured.
#[derive(Debug, Clone, Serialize)]
pub struct CnnBench {
    /// Implementation measured.
    pub implementation: &'static str,
    /// Input side, pixels.
    pub input_px: usize,
    /// Convolution channels.
    pub channels: Vec<usize>,
    /// Training batch size.
    pub batch: usize,
    /// Threads candle used.
    pub threads: usize,
    /// The CPU, in words ([`cpu_description`]).
    pub cpu: String,
    /// Training throughput, images/s (mean over the timed steps).
    pub train_images_per_s: f64,
    /// Mean per training step, ms: forward pass and loss.
    pub step_forward_ms: f64,
    /// Mean per training step, ms: candle's backward pass (all gradients).
    pub step_backward_ms: f64,
    /// Mean per training step, ms: the Adam update.
    pub step_optimizer_ms: f64,
    /// Single-frame inference latency, median, ms.
    pub infer_ms_median: f64,
    /// Single-frame inference latency, 90th percentile, ms.
    pub infer_ms_p90: f64,
}

/// Runs the benchmark.
pub fn bench_cnn(args: &CnnBenchArgs) -> Result<CnnBench> {
    let channels: [usize; 5] =
        args.channels.as_slice().try_into().with_context(|| {
            format!("--channels needs five numbers, got {}", args.channels.len())
        })?;
    let config = NetConfig {
        channels,
        ..NetConfig::paper(args.input, Activation::Elu, 3)
    };
    let (vars, net) = seeded_net(&config, 1)?;
    let dev = Device::Cpu;
    let px = args.input;
    let x = Tensor::rand(0f32, 1.0, (args.batch.max(2), 1, px, px), &dev)?.ge(0.5)?;
    let x = x.to_dtype(candle_core::DType::F32)?;
    let y = Tensor::rand(-1f32, 1.0, (args.batch.max(2), 3), &dev)?;
    let mut opt = AdamW::new(
        vars.all_vars(),
        ParamsAdamW {
            lr: 1e-4,
            weight_decay: 0.0,
            ..Default::default()
        },
    )?;
    // One training step, as `opt.backward_step(&loss)` but timed by phase (seconds).
    let mut step = || -> Result<[f64; 3]> {
        let t = Instant::now();
        let loss = candle_nn::loss::mse(&net.forward_t(&x, true)?, &y)?;
        let forward = t.elapsed().as_secs_f64();
        let grads = loss.backward()?;
        let backward = t.elapsed().as_secs_f64();
        opt.step(&grads)?;
        Ok([
            forward,
            backward - forward,
            t.elapsed().as_secs_f64() - backward,
        ])
    };
    for _ in 0..2 {
        step()?;
    }
    let steps = args.steps.max(1);
    let t = Instant::now();
    let mut phases = [0f64; 3];
    for _ in 0..steps {
        for (total, s) in phases.iter_mut().zip(step()?) {
            *total += s;
        }
    }
    let train_images_per_s = (steps * x.dim(0)?) as f64 / t.elapsed().as_secs_f64();
    let [step_forward_ms, step_backward_ms, step_optimizer_ms] =
        phases.map(|s| s * 1e3 / steps as f64);

    let frame = x.narrow(0, 0, 1)?;
    let mut times = Vec::with_capacity(args.frames);
    for i in 0..args.frames.max(1) + 5 {
        let t = Instant::now();
        let out = net.forward_t(&frame, false)?;
        let _ = out.to_vec2::<f32>()?;
        if i >= 5 {
            times.push(t.elapsed().as_secs_f64() * 1e3);
        }
    }
    times.sort_by(f64::total_cmp);
    let at = |q: f64| times[((times.len() - 1) as f64 * q).round() as usize];
    let result = CnnBench {
        implementation: "tacpalm (candle + tacpalm_conv)",
        input_px: px,
        channels: channels.to_vec(),
        batch: x.dim(0)?,
        threads: candle_core::utils::get_num_threads(),
        cpu: cpu_description(),
        train_images_per_s,
        step_forward_ms,
        step_backward_ms,
        step_optimizer_ms,
        infer_ms_median: at(0.5),
        infer_ms_p90: at(0.9),
    };
    if let Some(path) = &args.json {
        write_json(path, &result)?;
    }
    Ok(result)
}

impl std::fmt::Display for CnnBench {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "CNN {}×{} channels {:?}, {} threads: training {:.1} images/s (batch {}; per step: forward {:.1} ms, backward {:.1} ms, Adam {:.1} ms), inference {:.2} ms median / {:.2} ms p90 per frame",
            self.input_px,
            self.input_px,
            self.channels,
            self.threads,
            self.train_images_per_s,
            self.batch,
            self.step_forward_ms,
            self.step_backward_ms,
            self.step_optimizer_ms,
            self.infer_ms_median,
            self.infer_ms_p90
        )
    }
}
