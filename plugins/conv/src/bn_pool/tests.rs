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
    let (_, none, _, _) = layers(0, Activation::Relu);
    let no_channels = Tensor::zeros((1, 0, 4, 4), DType::F32, &Device::Cpu).unwrap();
    assert!(none.forward_t(&no_channels, true).is_err());
    assert!(none.forward_t(&no_channels, false).is_err());
}

/// The first, plain version of the kernels' reductions and gradient (one running sum per
/// channel, a branching argmax), kept to check the faster ones against; indexed loops on
/// purpose, to read like the formulas.
#[allow(clippy::needless_range_loop)]
mod plain {
    use super::super::{Activation, Affine, Dims};

    pub fn channel_stats(d: Dims, x: &[f32]) -> (Vec<f32>, Vec<f32>) {
        let plane = d.plane();
        let mut sums = vec![[0f64; 2]; d.c];
        for image in x.chunks_exact(d.c * plane) {
            for (a, p) in sums.iter_mut().zip(image.chunks_exact(plane)) {
                for &v in p {
                    a[0] += f64::from(v);
                    a[1] += f64::from(v) * f64::from(v);
                }
            }
        }
        let m = (d.n * plane) as f64;
        sums.iter()
            .map(|[s, ss]| {
                let mean = s / m;
                (mean as f32, (ss / m - mean * mean).max(0.0) as f32)
            })
            .unzip()
    }

    pub fn backward(
        d: Dims,
        x: &[f32],
        y: &[f32],
        dy: &[f32],
        a: &Affine,
        act: Activation,
    ) -> Vec<f32> {
        let (ph, pw) = d.pooled();
        let plane = d.plane();
        let mut dx = vec![0f32; d.n * d.c * plane];
        let mut sums = vec![[0f64; 2]; d.c];
        for i in 0..d.n {
            for c in 0..d.c {
                let base = (i * d.c + c) * plane;
                let pooled = (i * d.c + c) * ph * pw;
                let (s, b, mu, is) = (a.scale[c], a.shift[c], a.mean[c], a.invstd[c]);
                for r in 0..ph {
                    for q in 0..pw {
                        let corners = [
                            2 * r * d.w + 2 * q,
                            2 * r * d.w + 2 * q + 1,
                            (2 * r + 1) * d.w + 2 * q,
                            (2 * r + 1) * d.w + 2 * q + 1,
                        ];
                        let mut best = corners[0];
                        for &k in &corners[1..] {
                            if x[base + k] * s + b > x[base + best] * s + b {
                                best = k;
                            }
                        }
                        let xhat = (x[base + best] - mu) * is;
                        let o = pooled + r * pw + q;
                        let dz = dy[o] * act.slope_at_output(y[o]);
                        dx[base + best] = dz;
                        sums[c][0] += f64::from(dz);
                        sums[c][1] += f64::from(dz * xhat);
                    }
                }
            }
        }
        let m = (d.n * plane) as f64;
        for i in 0..d.n {
            for c in 0..d.c {
                let (k, mu, is) = (a.scale[c], a.mean[c], a.invstd[c]);
                let (mdz, mdzx) = ((sums[c][0] / m) as f32, (sums[c][1] / m) as f32);
                let base = (i * d.c + c) * plane;
                for j in base..base + plane {
                    let xhat = (x[j] - mu) * is;
                    dx[j] = k * (dx[j] - mdz - xhat * mdzx) + 0.0; // as 0 + g in candle
                }
            }
        }
        dx.extend(sums.iter().map(|s| s[1] as f32));
        dx.extend(sums.iter().map(|s| s[0] as f32));
        dx
    }
}

/// Every element of `f32` output equal, bit for bit: the fast kernels do the same `f32`
/// arithmetic per element as the plain ones and only sum the `f64` reductions in another
/// order, which here (as almost always) rounds to the same `f32`.
#[test]
fn fast_reductions_and_gradient_equal_the_plain_ones() {
    use super::kernels::channel_stats;
    use super::{Affine, Dims, backward, forward};
    // Values on a coarse grid, so that many pooling windows hold equal maxima.
    let pseudo = |k: usize, modulus: usize| ((k * 7919 + 13) % modulus) as f32;
    for act in [Activation::Elu, Activation::Relu] {
        for (n, c, h, w) in [(3, 4, 10, 9), (2, 3, 16, 16), (1, 2, 3, 5)] {
            let d = Dims { n, c, h, w };
            let x: Vec<f32> = (0..n * c * h * w)
                .map(|k| pseudo(k, 23) * 0.25 - 2.5)
                .collect();
            let (mean, var) = channel_stats(d, &x);
            assert_eq!((mean.clone(), var.clone()), plain::channel_stats(d, &x));
            let gamma: Vec<f32> = (0..c).map(|k| 0.5 + k as f32 * 0.3).collect();
            let beta: Vec<f32> = (0..c).map(|k| k as f32 * 0.2 - 0.3).collect();
            let affine = Affine::new(mean, &var, &gamma, &beta, 1e-5);
            let y = forward(d, &x, &affine.scale, &affine.shift, act);
            let dy: Vec<f32> = (0..y.len()).map(|k| pseudo(k, 17) / 8.0 - 1.0).collect();
            let fast = backward(d, &x, &y, &dy, &affine, act);
            let plain = plain::backward(d, &x, &y, &dy, &affine, act);
            let bits = |v: &[f32]| v.iter().map(|f| f.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&fast), bits(&plain), "{act:?} {n}×{c}×{h}×{w}");
        }
    }
}

/// The batch statistics and the gradient come out in the same bits on one thread and on
/// several (each image's sums are added in image order, not as rayon's work stealing split
/// the batch), on values whose `f64` sums round differently in another order.
#[test]
fn reductions_do_not_depend_on_the_thread_count() {
    use super::kernels::channel_stats;
    use super::{Affine, Dims, backward};
    let d = Dims {
        n: 32,
        c: 3,
        h: 8,
        w: 8,
    };
    // Small irregular values between a first image's +1e17 and a last one's −1e17 in every
    // channel: what survives their cancellation depends on which small sums met the large
    // ones (f64 steps by 16 near 1e17), so another grouping of the images shows in `f32`.
    let plane = d.h * d.w;
    let x: Vec<f32> = (0..d.n * d.c * plane)
        .map(|k| match (k / (d.c * plane), k % plane) {
            (0, 0) => 1e17,
            (last, 0) if last == d.n - 1 => -1e17,
            _ => (k as f32 * 0.618).sin() * 3.0,
        })
        .collect();
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .expect("thread pool");
        pool.install(|| {
            let (mean, var) = channel_stats(d, &x);
            let affine = Affine::new(mean.clone(), &var, &[1.0; 3], &[0.1; 3], 1e-5);
            let y = super::forward(d, &x, &affine.scale, &affine.shift, Activation::Elu);
            let dy: Vec<f32> = (0..y.len()).map(|k| (k as f32 * 0.37).cos()).collect();
            let dx = backward(d, &x, &y, &dy, &affine, Activation::Elu);
            let bits = |v: &[f32]| v.iter().map(|f| f.to_bits()).collect::<Vec<_>>();
            (bits(&mean), bits(&var), bits(&dx))
        })
    };
    let one = run(1);
    for threads in [2, 3, 5] {
        assert_eq!(run(threads), one, "{threads} threads");
    }
}
