use candle_core::{DType, Device, Tensor, Var};
use candle_nn::{ModuleT, VarBuilder, VarMap};

use super::{Activation, BatchNormActPool};

/// A layer pair (ours, candle's batch norm) with the same random scale and shift.
fn layers(c: usize, act: Activation) -> (VarMap, BatchNormActPool, VarMap, candle_nn::BatchNorm) {
    let dev = Device::Cpu;
    let (ours_vars, ref_vars) = (VarMap::new(), VarMap::new());
    let ours = BatchNormActPool::new(
        c,
        1e-5,
        act,
        VarBuilder::from_varmap(&ours_vars, DType::F32, &dev).pp("bn"),
    )
    .unwrap();
    let reference = candle_nn::batch_norm(
        c,
        1e-5,
        VarBuilder::from_varmap(&ref_vars, DType::F32, &dev).pp("bn"),
    )
    .unwrap();
    let gamma = Tensor::randn(1f32, 0.5, c, &dev).unwrap();
    let beta = Tensor::randn(0f32, 0.5, c, &dev).unwrap();
    for vars in [&ours_vars, &ref_vars] {
        let data = vars.data().lock().unwrap();
        data["bn.weight"].set(&gamma).unwrap();
        data["bn.bias"].set(&beta).unwrap();
    }
    (ours_vars, ours, ref_vars, reference)
}

fn reference_block(bn: &candle_nn::BatchNorm, x: &Tensor, act: Activation, train: bool) -> Tensor {
    let z = bn.forward_t(x, train).unwrap();
    let a = match act {
        Activation::Elu => z.elu(1.0).unwrap(),
        Activation::Relu => z.relu().unwrap(),
    };
    a.max_pool2d(2).unwrap()
}

fn max_diff(a: &Tensor, b: &Tensor) -> f32 {
    (a - b)
        .unwrap()
        .abs()
        .unwrap()
        .flatten_all()
        .unwrap()
        .max(0)
        .unwrap()
        .to_scalar::<f32>()
        .unwrap()
}

fn var(vars: &VarMap, name: &str) -> Var {
    vars.data().lock().unwrap()[name].clone()
}

#[test]
fn training_forward_backward_and_running_stats_match_candle() {
    for act in [Activation::Elu, Activation::Relu] {
        for (h, w) in [(8, 8), (6, 10)] {
            let (ours_vars, ours, ref_vars, reference) = layers(3, act);
            let x = Var::randn(0.3f32, 2.0, (4, 3, h, w), &Device::Cpu).unwrap();
            let g = Tensor::randn(0f32, 1.0, (4, 3, h / 2, w / 2), &Device::Cpu).unwrap();
            let y_ours = ours.forward_t(x.as_tensor(), true).unwrap();
            let y_ref = reference_block(&reference, x.as_tensor(), act, true);
            assert!(max_diff(&y_ours, &y_ref) < 1e-5, "{act:?} {h}×{w} forward");
            let grads_ours = (&y_ours * &g)
                .unwrap()
                .sum_all()
                .unwrap()
                .backward()
                .unwrap();
            let grads_ref = (&y_ref * &g)
                .unwrap()
                .sum_all()
                .unwrap()
                .backward()
                .unwrap();
            let pairs = [
                (x.as_tensor().clone(), x.as_tensor().clone()),
                (
                    var(&ours_vars, "bn.weight").as_tensor().clone(),
                    var(&ref_vars, "bn.weight").as_tensor().clone(),
                ),
                (
                    var(&ours_vars, "bn.bias").as_tensor().clone(),
                    var(&ref_vars, "bn.bias").as_tensor().clone(),
                ),
            ];
            for (i, (a, b)) in pairs.iter().enumerate() {
                // candle 0.11's max-pool backward multiplies the gradient by the fraction of
                // the 2×2 window that holds the maximum (¼ for a unique maximum) instead of
                // dividing by the number of maxima; ours follows the finite differences (see
                // the test below), so it is 4× candle's.
                let gb = (grads_ref.get(b).unwrap() * 4.0).unwrap();
                let (ga, gb) = (grads_ours.get(a).unwrap(), &gb);
                let scale = gb
                    .abs()
                    .unwrap()
                    .max_all()
                    .unwrap()
                    .to_scalar::<f32>()
                    .unwrap();
                assert!(
                    max_diff(ga, gb) <= 1e-4 * scale.max(1.0),
                    "{act:?} {h}×{w} gradient {i}: {}",
                    max_diff(ga, gb)
                );
            }
            for name in ["bn.running_mean", "bn.running_var"] {
                let d = max_diff(
                    var(&ours_vars, name).as_tensor(),
                    var(&ref_vars, name).as_tensor(),
                );
                assert!(d < 1e-5, "{name}: {d}");
            }
            // Inference mode uses the (now updated) running statistics.
            let e_ours = ours.forward_t(x.as_tensor(), false).unwrap();
            let e_ref = reference_block(&reference, x.as_tensor(), act, false);
            assert!(max_diff(&e_ours, &e_ref) < 1e-5, "{act:?} {h}×{w} eval");
        }
    }
}

#[test]
/// Also on an odd size (the last row is dropped by the pool), where candle's own max-pool
/// backward misplaces the gradient, so it cannot serve as the reference.
fn input_gradient_matches_finite_differences() {
    let (_, ours, _, _) = layers(2, Activation::Elu);
    // Distinct values 0.05 apart, so no ±eps step changes which pixel of a window is largest.
    let x0: Vec<f32> = (0..80)
        .map(|k| ((k * 37) % 80) as f32 * 0.05 - 2.0)
        .collect();
    let g: Vec<f32> = (0..16).map(|k| ((k * 7) % 16) as f32 / 8.0 - 1.0).collect();
    let g = Tensor::from_vec(g, (2, 2, 2, 2), &Device::Cpu).unwrap();
    let loss = |v: &[f32]| -> f64 {
        let x = Tensor::from_slice(v, (2, 2, 5, 4), &Device::Cpu).unwrap();
        let y = ours.forward_t(&x, true).unwrap();
        f64::from(
            (&y * &g)
                .unwrap()
                .sum_all()
                .unwrap()
                .to_scalar::<f32>()
                .unwrap(),
        )
    };
    let x = Var::from_slice(&x0, (2, 2, 5, 4), &Device::Cpu).unwrap();
    let y = ours.forward_t(x.as_tensor(), true).unwrap();
    let grads = (&y * &g).unwrap().sum_all().unwrap().backward().unwrap();
    let analytic: Vec<f32> = grads
        .get(x.as_tensor())
        .unwrap()
        .flatten_all()
        .unwrap()
        .to_vec1()
        .unwrap();
    let eps = 1e-3f32;
    for i in 0..x0.len() {
        let (mut up, mut down) = (x0.clone(), x0.clone());
        up[i] += eps;
        down[i] -= eps;
        let numeric = (loss(&up) - loss(&down)) / (2.0 * f64::from(eps));
        assert!(
            (numeric - f64::from(analytic[i])).abs() < 2e-3,
            "element {i}: numeric {numeric}, analytic {}",
            analytic[i]
        );
    }
}

#[test]
fn rejects_inputs_it_cannot_pool() {
    let (_, ours, _, _) = layers(2, Activation::Relu);
    let tiny = Tensor::zeros((1, 2, 1, 4), DType::F32, &Device::Cpu).unwrap();
    assert!(ours.forward_t(&tiny, true).is_err());
    let f64_input = Tensor::zeros((1, 2, 4, 4), DType::F64, &Device::Cpu).unwrap();
    assert!(ours.forward_t(&f64_input, false).is_err());
}
