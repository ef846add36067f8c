//! Training's tests: a small network learns where a bright square is.

use super::*;
use crate::net::Activation;

/// Frames with one bright square whose column the network must find.
fn squares(n: usize, px: usize) -> (Tensor, Tensor, Vec<f32>) {
    let mut rng = SplitMix(9);
    let (mut pixels, mut targets) = (vec![0f32; n * px * px], Vec::new());
    for s in 0..n {
        let col = (rng.unit() * (px - 8) as f64) as usize;
        for r in px / 2 - 4..px / 2 + 4 {
            for c in col..col + 8 {
                pixels[s * px * px + r * px + c] = 1.0;
            }
        }
        targets.push((col as f32 / (px - 8) as f32) * 2.0 - 1.0);
    }
    let x = Tensor::from_vec(pixels, (n, 1, px, px), &Device::Cpu).unwrap();
    let y = Tensor::from_vec(targets.clone(), (n, 1), &Device::Cpu).unwrap();
    (x, y, targets)
}

/// A small net for [`squares`] and the settings that train it.
fn tiny_net() -> (NetConfig, TrainOptions) {
    let cfg = NetConfig {
        input_px: 32,
        channels: [4, 8, 8, 8, 8],
        dense: 16,
        activation: Activation::Elu,
        outputs: 1,
    };
    let opts = TrainOptions {
        epochs: 30,
        patience: 30,
        batch: 16,
        learning_rate: 3e-3,
        ..Default::default()
    };
    (cfg, opts)
}

/// The validation loss is well below the predict-the-mean baseline on the validation
/// samples.
fn assert_learned(t: &Trained, targets: &[f32]) {
    let val: Vec<f32> = t.val_indices.iter().map(|&i| targets[i]).collect();
    let mean = val.iter().sum::<f32>() / val.len() as f32;
    let baseline = val.iter().map(|v| (v - mean).powi(2)).sum::<f32>() / val.len() as f32;
    assert!(
        t.best_val_loss < 0.5 * f64::from(baseline),
        "val loss {} vs baseline {baseline}",
        t.best_val_loss
    );
}

#[test]
fn the_cosine_rate_falls_from_the_base_to_zero() {
    assert_eq!(cosine_learning_rate(1e-3, 0, 100), 1e-3);
    assert!((cosine_learning_rate(1e-3, 50, 100) - 5e-4).abs() < 1e-12);
    assert!(cosine_learning_rate(1e-3, 99, 100) < 1e-6);
    assert_eq!(cosine_learning_rate(1e-3, 100, 100), 0.0);
    assert_eq!(cosine_learning_rate(1e-3, 500, 100), 0.0);
    let rates: Vec<f64> = (0..=100)
        .map(|s| cosine_learning_rate(1.0, s, 100))
        .collect();
    assert!(rates.windows(2).all(|w| w[1] <= w[0]));
    assert_eq!("cosine".parse(), Ok(LrSchedule::Cosine));
    assert!(
        "linear"
            .parse::<LrSchedule>()
            .unwrap_err()
            .contains("plateau or cosine")
    );
}

#[test]
fn a_small_net_learns_with_the_cosine_schedule() {
    let (x, y, targets) = squares(96, 32);
    let (cfg, opts) = tiny_net();
    let opts = TrainOptions {
        lr_schedule: LrSchedule::Cosine,
        ..opts
    };
    let t = train(&cfg, Objective::Regression, &x, &y, &opts, |_| {}).unwrap();
    assert_learned(&t, &targets);
}

#[test]
fn a_small_net_learns_where_a_square_is() {
    let (x, y, targets) = squares(96, 32);
    let (cfg, opts) = tiny_net();
    let t = train(&cfg, Objective::Regression, &x, &y, &opts, |_| {}).unwrap();
    assert_learned(&t, &targets);
    assert!(t.history.len() <= 30 && t.best_epoch >= 1);
}

#[test]
fn masked_mse_counts_only_the_weighted_outputs() {
    let t = |rows: [[f32; 2]; 2]| Tensor::new(&rows, &Device::Cpu).unwrap();
    let (out, y) = (t([[1.0, 5.0], [2.0, -1.0]]), t([[0.0, 0.0], [0.0, 3.0]]));
    let mse = |w: &Tensor| masked_mse(&out, &y, w).unwrap().to_scalar::<f32>().unwrap();
    // (1² + (−1 − 3)²) / 2.
    assert_eq!(mse(&t([[1.0, 0.0], [0.0, 1.0]])), 8.5);
    assert_eq!(mse(&t([[0.0, 0.0], [0.0, 0.0]])), 0.0);
    let all = t([[1.0, 1.0], [1.0, 1.0]]);
    let plain = candle_nn::loss::mse(&out, &y).unwrap();
    assert_eq!(mse(&all), plain.to_scalar::<f32>().unwrap());
}

#[test]
fn each_head_learns_from_the_frames_weighted_for_it() {
    // Two heads: the first learns the square's column on the even frames, the second its
    // negation on the odd ones; each head's other entries hold the other head's target.
    // With the weights both learn; counted everywhere, the two contradict each other.
    let (x, _, targets) = squares(96, 32);
    let (cfg, opts) = tiny_net();
    let cfg = NetConfig { outputs: 2, ..cfg };
    let (mut rows, mut marks) = (Vec::new(), Vec::new());
    for (i, &t) in targets.iter().enumerate() {
        let even = i % 2 == 0;
        rows.extend(if even { [t, t] } else { [-t, -t] });
        marks.extend(if even { [1f32, 0.0] } else { [0.0, 1.0] });
    }
    let y = Tensor::from_vec(rows, (96, 2), &Device::Cpu).unwrap();
    let w = Tensor::from_vec(marks, (96, 2), &Device::Cpu).unwrap();
    let view = |weights| View {
        mirror: Mirror::None,
        targets: y.clone(),
        weights,
    };
    let headed = train_views(
        &cfg,
        Objective::Regression,
        &x,
        &[view(Some(w))],
        &opts,
        |_| {},
    );
    let headed = headed.unwrap();
    assert_learned(&headed, &targets);
    let mixed = train_views(
        &cfg,
        Objective::Regression,
        &x,
        &[view(None)],
        &opts,
        |_| {},
    );
    let mixed = mixed.unwrap();
    assert!(
        mixed.best_val_loss > 2.0 * headed.best_val_loss,
        "{} vs {}",
        mixed.best_val_loss,
        headed.best_val_loss
    );
    // Weights of another shape are refused.
    let bad = Tensor::ones((96, 1), DType::F32, &Device::Cpu).unwrap();
    assert!(
        train_views(
            &cfg,
            Objective::Regression,
            &x,
            &[view(Some(bad))],
            &opts,
            |_| {}
        )
        .is_err()
    );
}

#[test]
fn mirrored_views_teach_the_mirrored_targets() {
    // The square's column, mirrored across the frame, is at the negated target: a net that
    // sees half its batches mirrored with negated targets still learns where the square is
    // (validated on the frames as they are), and one told the unmirrored targets for the
    // mirrored frames does not.
    let (x, y, targets) = squares(96, 32);
    let (cfg, opts) = tiny_net();
    let view = |mirror, targets: &Tensor| View {
        mirror,
        targets: targets.clone(),
        weights: None,
    };
    let right = [view(Mirror::None, &y), view(Mirror::X, &y.neg().unwrap())];
    let wrong = [view(Mirror::None, &y), view(Mirror::X, &y)];
    let t = train_views(&cfg, Objective::Regression, &x, &right, &opts, |_| {}).unwrap();
    let w = train_views(&cfg, Objective::Regression, &x, &wrong, &opts, |_| {}).unwrap();
    assert_learned(&t, &targets);
    assert!(
        w.best_val_loss > 2.0 * t.best_val_loss,
        "{} vs {}",
        w.best_val_loss,
        t.best_val_loss
    );
    // The frames as they are come first.
    let flipped_first = [view(Mirror::X, &y)];
    assert!(
        train_views(
            &cfg,
            Objective::Regression,
            &x,
            &flipped_first,
            &opts,
            |_| {}
        )
        .is_err()
    );
}
