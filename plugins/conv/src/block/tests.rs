use candle_core::{DType, Device, Tensor, Var};
use candle_nn::{Conv2dConfig, VarBuilder, VarMap};

use super::ConvBlock;
use crate::{Activation, BatchNormActPool, Conv2d};

/// Conv → bn layers of `c_in → c_out` channels on a fresh variable map, with random weights,
/// biases, scales and shifts.
fn layers(c_in: usize, c_out: usize, act: Activation) -> (VarMap, Conv2d, BatchNormActPool) {
    let vars = VarMap::new();
    let vb = VarBuilder::from_varmap(&vars, DType::F32, &Device::Cpu);
    let config = Conv2dConfig {
        padding: 1,
        ..Default::default()
    };
    let conv = crate::nn::conv2d(c_in, c_out, 3, config, vb.pp("conv")).unwrap();
    let bn = BatchNormActPool::new(c_out, 1e-5, act, vb.pp("bn")).unwrap();
    for (name, var) in vars.data().lock().unwrap().iter() {
        if name.contains("running") {
            continue;
        }
        let mean = if name == "bn.weight" { 1.0 } else { 0.0 };
        let t = Tensor::randn(mean, 0.5f32, var.dims(), &Device::Cpu).unwrap();
        var.set(&t).unwrap();
    }
    (vars, conv, bn)
}

/// The same variables in a second map, so that two paths can each update running statistics.
fn copy_of(vars: &VarMap, c_in: usize, c_out: usize, act: Activation) -> (VarMap, ConvBlock) {
    let (copy, conv, bn) = layers(c_in, c_out, act);
    for (name, var) in vars.data().lock().unwrap().iter() {
        copy.data().lock().unwrap()[name]
            .set(var.as_tensor())
            .unwrap();
    }
    (copy, ConvBlock::new(conv, bn))
}

fn bits(t: &Tensor) -> Vec<u32> {
    let v: Vec<f32> = t.flatten_all().unwrap().to_vec1().unwrap();
    v.iter().map(|f| f.to_bits()).collect()
}

/// Output, every gradient and the running statistics equal the separate layers' bit for bit,
/// with and without an input gradient, on an odd size (dropped last row and column) too.
#[test]
fn fused_block_equals_the_separate_layers() {
    for act in [Activation::Elu, Activation::Relu] {
        for (n, c_in, c_out, h, w, input_grad) in [
            (3, 2, 4, 8, 8, true),
            (2, 1, 3, 7, 9, false),
            (1, 3, 2, 6, 6, true),
        ] {
            let (vars, conv, bn) = layers(c_in, c_out, act);
            let (fused_vars, block) = copy_of(&vars, c_in, c_out, act);
            let x = Var::randn(0f32, 1.0, (n, c_in, h, w), &Device::Cpu).unwrap();
            let xt = if input_grad {
                x.as_tensor().clone()
            } else {
                x.as_tensor().detach()
            };
            let g = Tensor::randn(0f32, 1.0, (n, c_out, h / 2, w / 2), &Device::Cpu).unwrap();
            let y_sep = bn.forward_t(&candle_core::Module::forward(&conv, &xt).unwrap(), true);
            let y_sep = y_sep.unwrap();
            let y_fused = block.forward_t(&xt, true).unwrap();
            let case = format!("{act:?} {n}×{c_in}→{c_out} {h}×{w}");
            assert_eq!(bits(&y_sep), bits(&y_fused), "{case}: output");
            let loss = |y: &Tensor| (y * &g).unwrap().sum_all().unwrap();
            let grads_sep = loss(&y_sep).backward().unwrap();
            let grads_fused = loss(&y_fused).backward().unwrap();
            for name in ["conv.weight", "conv.bias", "bn.weight", "bn.bias"] {
                let a = vars.data().lock().unwrap()[name].clone();
                let b = fused_vars.data().lock().unwrap()[name].clone();
                let (ga, gb) = (grads_sep.get(&a).unwrap(), grads_fused.get(&b).unwrap());
                assert_eq!(bits(ga), bits(gb), "{case}: gradient of {name}");
            }
            let (gx_sep, gx_fused) = (grads_sep.get(&xt), grads_fused.get(&xt));
            assert_eq!(gx_sep.is_some(), input_grad, "{case}");
            if let (Some(a), Some(b)) = (gx_sep, gx_fused) {
                assert_eq!(bits(a), bits(b), "{case}: input gradient");
            }
            for name in ["bn.running_mean", "bn.running_var"] {
                let a = vars.data().lock().unwrap()[name].as_tensor().clone();
                let b = fused_vars.data().lock().unwrap()[name].as_tensor().clone();
                assert_eq!(bits(&a), bits(&b), "{case}: {name}");
            }
            let e_sep = bn.forward_t(&candle_core::Module::forward(&conv, &xt).unwrap(), false);
            assert_eq!(
                bits(&e_sep.unwrap()),
                bits(&block.forward_t(&xt, false).unwrap())
            );
        }
    }
}
