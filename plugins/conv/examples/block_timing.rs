//! Times one training step of a trunk of [`ConvBlock`]s (convolution 3×3 pad 1 with bias →
//! batch norm → activation → 2×2 max-pool, five of them) — the shipped networks' layers — and
//! prints a checksum of the gradients, so that two builds can be compared for speed and for
//! the same bits.
//!
//! `cargo run --release -p tacpalm_conv --example block_timing -- SIZE BATCH REPS CHANNELS ACT`
//! (defaults `64 32 20 16,16,32,32,32 relu`: M3's edge network; `ACT` is `relu` or `elu`).
//! Run it under `RAYON_NUM_THREADS=1` to time one training job's thread, and with
//! `GLIBC_TUNABLES=glibc.malloc.trim_threshold=4000000000:glibc.malloc.mmap_max=0`, which keeps
//! freed memory in the process as `tacpalm` itself does (`keep_freed_memory` in its main):
//! without it page faults take a quarter of the step.

use std::time::Instant;

use candle_core::{DType, Device, Result, Tensor};
use candle_nn::{VarBuilder, VarMap};
use tacpalm_conv::{Activation, BatchNormActPool, Conv2dConfig, ConvBlock};

fn arg(i: usize) -> Option<String> {
    std::env::args().nth(i)
}

fn main() -> Result<()> {
    let size: usize = arg(1).and_then(|s| s.parse().ok()).unwrap_or(64);
    let batch: usize = arg(2).and_then(|s| s.parse().ok()).unwrap_or(32);
    let reps: usize = arg(3).and_then(|s| s.parse().ok()).unwrap_or(20);
    let channels: Vec<usize> = arg(4)
        .unwrap_or_else(|| "16,16,32,32,32".into())
        .split(',')
        .filter_map(|c| c.parse().ok())
        .collect();
    let act = match arg(5).as_deref() {
        Some("elu") => Activation::Elu,
        _ => Activation::Relu,
    };
    let dev = Device::Cpu;
    let vars = VarMap::new();
    let vb = VarBuilder::from_varmap(&vars, DType::F32, &dev);
    let config = Conv2dConfig {
        padding: 1,
        ..Default::default()
    };
    let mut blocks = Vec::new();
    let mut c_in = 1;
    for (i, &c_out) in channels.iter().enumerate() {
        let conv = tacpalm_conv::nn::conv2d(c_in, c_out, 3, config, vb.pp(format!("conv{i}")))?;
        let bn = BatchNormActPool::new(c_out, 1e-5, act, vb.pp(format!("bn{i}")))?;
        blocks.push(ConvBlock::new(conv, bn));
        c_in = c_out;
    }
    // Every variable set from its name's place in name order (candle initialises at random),
    // so that the checksum depends on the code alone.
    let mut named: Vec<(String, candle_core::Var)> = vars
        .data()
        .lock()
        .map_err(|_| candle_core::Error::Msg("variables lock poisoned".into()))?
        .iter()
        .map(|(n, v)| (n.clone(), v.clone()))
        .collect();
    named.sort_by(|a, b| a.0.cmp(&b.0));
    for (k, (name, var)) in named.iter().enumerate() {
        let len = var.elem_count();
        let values: Vec<f32> = match name.rsplit('.').next() {
            Some("running_var") => vec![1.0; len],
            Some("running_mean") => vec![0.0; len],
            _ => (0..len)
                .map(|i| 0.2 * ((i * 31 + k * 17) as f32 * 0.113).sin() + 0.01)
                .collect(),
        };
        var.set(&Tensor::from_vec(values, var.shape(), &dev)?)?;
    }
    // A frame-like input: a thresholded pattern, 0 or 1, the same every run.
    let pixels: Vec<f32> = (0..batch * size * size)
        .map(|i| f32::from(((i * 7919) % 13) < 5))
        .collect();
    let x = Tensor::from_vec(pixels, (batch, 1, size, size), &dev)?;
    let upstream_values: Vec<f32> = (0..batch * c_in * (size / 32).pow(2))
        .map(|i| ((i as f32) * 0.37).sin())
        .collect();
    let upstream = Tensor::from_vec(upstream_values, (batch, c_in, size / 32, size / 32), &dev)?;
    let step = || -> Result<u64> {
        let mut h = x.clone();
        for b in &blocks {
            h = b.forward_t(&h, true)?;
        }
        let grads = (h * &upstream)?.sum_all()?.backward()?;
        let mut sum = 0u64;
        for (_, var) in &named {
            if let Some(g) = grads.get(var.as_tensor()) {
                for v in g.flatten_all()?.to_vec1::<f32>()? {
                    sum = sum.rotate_left(5) ^ u64::from(v.to_bits());
                }
            }
        }
        Ok(sum)
    };
    let checksum = step()?;
    let mut times = Vec::new();
    for _ in 0..reps.max(1) {
        let t = Instant::now();
        step()?;
        times.push(t.elapsed().as_secs_f64());
    }
    times.sort_by(f64::total_cmp);
    println!(
        "trunk {size}², channels {channels:?}, batch {batch}, {} threads: training step best {:.2} ms, median {:.2} ms ({:.0} images/s); gradient checksum {checksum:016x}",
        candle_core::utils::get_num_threads(),
        times[0] * 1e3,
        times[times.len() / 2] * 1e3,
        batch as f64 / times[times.len() / 2],
    );
    Ok(())
}
