//! `tacpalm_conv::Conv2d` as a drop-in for `candle_nn::Conv2d`, and training through it.

mod common;

use candle_core::{D, DType, Device, Result, Tensor, Var};
use candle_nn::{AdamW, Conv2dConfig, Module, Optimizer, ParamsAdamW, VarBuilder, VarMap};
use common::{randn, rel_err};

fn cfg(padding: usize) -> Conv2dConfig {
    Conv2dConfig {
        padding,
        ..Default::default()
    }
}

#[test]
fn same_init_names_and_output_as_candle_nn() -> Result<()> {
    let varmap = VarMap::new();
    let vb = VarBuilder::from_varmap(&varmap, DType::F32, &Device::Cpu);
    // Built first, so it creates (and initialises) the variables ...
    let theirs = candle_nn::conv2d(3, 8, 3, cfg(1), vb.pp("c"))?;
    // ... which ours then picks up by the same names.
    let ours = tacpalm_conv::nn::conv2d(3, 8, 3, cfg(1), vb.pp("c"))?;
    assert_eq!(varmap.all_vars().len(), 2);
    assert_eq!(ours.weight().dims(), &[8, 3, 3, 3]);
    assert_eq!(ours.bias().map(|b| b.dims().to_vec()), Some(vec![8]));
    let x = randn(&[2, 3, 12, 12])?;
    assert!(ours.uses_fast_path(&x));
    let (y_ours, y_theirs) = (ours.forward(&x)?, theirs.forward(&x)?);
    assert!(rel_err(&y_ours, &y_theirs)? < 1e-4);
    // Same gradients for the shared weight and bias variables.
    let r = randn(y_ours.dims())?;
    let g_ours = (&y_ours * &r)?.sum_all()?.backward()?;
    let g_theirs = (&y_theirs * &r)?.sum_all()?.backward()?;
    for var in varmap.all_vars() {
        let (a, b) = (g_ours.get(&var), g_theirs.get(&var));
        assert!(rel_err(a.expect("our grad"), b.expect("candle_nn grad"))? < 1e-4);
    }

    // Fresh init has candle_nn's statistics: bias within ±1/sqrt(c_in).
    let fresh = VarMap::new();
    let vb = VarBuilder::from_varmap(&fresh, DType::F32, &Device::Cpu);
    let layer = tacpalm_conv::nn::conv2d_no_bias(16, 4, 3, cfg(0), vb.pp("n"))?;
    assert!(layer.bias().is_none());
    let std = layer.weight().flatten_all()?.sqr()?.mean_all()?.sqrt()?;
    // Kaiming normal, fan-in 16 * 9, ReLU gain: std = sqrt(2 / 144) ≈ 0.118.
    let std = std.to_scalar::<f32>()?;
    assert!((std - 0.118).abs() < 0.03, "weight std {std}");
    Ok(())
}

#[test]
fn unsupported_configs_fall_back_to_candle() -> Result<()> {
    let varmap = VarMap::new();
    let vb = VarBuilder::from_varmap(&varmap, DType::F32, &Device::Cpu);
    let c = Conv2dConfig {
        padding: 1,
        groups: 2,
        dilation: 2,
        ..Default::default()
    };
    let theirs = candle_nn::conv2d(4, 6, 3, c, vb.pp("g"))?;
    let ours = tacpalm_conv::Conv2d::from(&theirs);
    let x = randn(&[2, 4, 9, 9])?;
    assert!(!ours.uses_fast_path(&x));
    assert!(rel_err(&ours.forward(&x)?, &theirs.forward(&x)?)? < 1e-6);
    Ok(())
}

/// Deterministic values in [−1, 1) (a 64-bit LCG from `seed`): candle's CPU RNG cannot be
/// seeded, and a random start made the training test below fail now and then.
fn seeded(shape: &[usize], seed: u64) -> Result<Tensor> {
    let mut state = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
    let n = shape.iter().product();
    let values: Vec<f32> = (0..n)
        .map(|_| {
            state = state
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            ((state >> 40) as f32 / (1u64 << 24) as f32) * 2.0 - 1.0
        })
        .collect();
    Tensor::from_vec(values, shape, &Device::Cpu)
}

/// Two conv layers (1→4→2, padding 1), ReLU, global mean pool; regress a fixed target
/// with AdamW from a seeded start. The loss must fall.
#[test]
fn toy_model_trains_with_adamw() -> Result<()> {
    // candle_nn's initial ranges: ±1/sqrt(fan in), fan in 9 and 36.
    let vars = [
        Var::from_tensor(&(seeded(&[4, 1, 3, 3], 1)? / 3.0)?)?,
        Var::from_tensor(&(seeded(&[4], 2)? / 3.0)?)?,
        Var::from_tensor(&(seeded(&[2, 4, 3, 3], 3)? / 6.0)?)?,
        Var::from_tensor(&(seeded(&[2], 4)? / 6.0)?)?,
    ];
    let layer = |w: &Var, b: &Var| {
        tacpalm_conv::Conv2d::new(w.as_tensor().clone(), Some(b.as_tensor().clone()), cfg(1))
    };
    let (c1, c2) = (layer(&vars[0], &vars[1]), layer(&vars[2], &vars[3]));
    let model = |x: &Tensor| -> Result<Tensor> {
        let h = c1.forward(x)?.relu()?;
        c2.forward(&h)?.mean(D::Minus1)?.mean(D::Minus1)
    };
    let x = seeded(&[8, 1, 16, 16], 5)?;
    let target = seeded(&[8, 2], 6)?;
    let params = ParamsAdamW {
        lr: 1e-2,
        ..Default::default()
    };
    let mut opt = AdamW::new(vars.to_vec(), params)?;
    let mut losses = Vec::new();
    for _ in 0..30 {
        let loss = candle_nn::loss::mse(&model(&x)?, &target)?;
        opt.backward_step(&loss)?;
        losses.push(loss.to_scalar::<f32>()?);
    }
    let (first, last) = (losses[0], losses[losses.len() - 1]);
    assert!(last < 0.8 * first, "loss did not fall: {losses:?}");
    Ok(())
}
