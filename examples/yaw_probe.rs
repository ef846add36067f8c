//! Investigation tool (issue 36 item 5): trains TacPalm's network (`tacpalm_perception::train`)
//! on a dataset in a published layout with the PyTorch reference's target encoding (each
//! target scaled to [−1, 1] by the training range, a rotation spanning ≥ 180° as (sin, cos)),
//! and prints after every epoch the held-out split's MAE of each target in mm / degrees.
//!
//! cargo run --release --example yaw_probe -- DATA PX EPOCHS LR DECAY PATIENCE ACT TARGETS
//!   e.g. data/stand-in 128 14 0.001 0.5 2 relu y,z,Rz
//! With `--models DIR` instead: scores an `edge` regressor `tacpalm train` wrote in DIR.

use std::path::Path;

use candle_core::{Device, Tensor};
use tacpalm_perception::dataset::{Dataset, PoseAxis, Table};
use tacpalm_perception::net::{Activation, NetConfig, TactileNet};
use tacpalm_perception::train::{Objective, TrainOptions, View, predict, train_views_inspect};
use tacpalm_sensor::preprocess::Preprocessing;

struct Enc {
    axes: Vec<PoseAxis>,
    parts: Vec<(bool, f64, f64)>,
}

impl Enc {
    fn new(axes: Vec<PoseAxis>, t: &Table) -> Self {
        let parts = axes
            .iter()
            .map(|&a| {
                let v: Vec<f64> = t.samples.iter().map(|s| s.get(a).unwrap()).collect();
                let lo = v.iter().cloned().fold(f64::MAX, f64::min);
                let hi = v.iter().cloned().fold(f64::MIN, f64::max);
                (a == PoseAxis::Rz && hi - lo >= 180.0, lo, hi)
            })
            .collect();
        Self { axes, parts }
    }
    fn width(&self) -> usize {
        self.parts.iter().map(|p| if p.0 { 2 } else { 1 }).sum()
    }
    fn encode(&self, t: &Table) -> Tensor {
        let mut v = Vec::new();
        for s in &t.samples {
            for (&a, &(circ, lo, hi)) in self.axes.iter().zip(&self.parts) {
                let y = s.get(a).unwrap();
                if circ {
                    v.push(y.to_radians().sin() as f32);
                    v.push(y.to_radians().cos() as f32);
                } else {
                    v.push((2.0 * (y - lo) / (hi - lo) - 1.0) as f32);
                }
            }
        }
        Tensor::from_vec(v, (t.samples.len(), self.width()), &Device::Cpu).unwrap()
    }
    fn mae(&self, out: &Tensor, t: &Table) -> Vec<f64> {
        let o = out.to_vec2::<f32>().unwrap();
        let mut sums = vec![0.0; self.axes.len()];
        for (row, s) in o.iter().zip(&t.samples) {
            let mut i = 0;
            for (j, (&a, &(circ, lo, hi))) in self.axes.iter().zip(&self.parts).enumerate() {
                let y = s.get(a).unwrap();
                let (p, d) = if circ {
                    i += 2;
                    let p = f64::from(row[i - 2])
                        .atan2(f64::from(row[i - 1]))
                        .to_degrees();
                    (p, ((p - y + 540.0) % 360.0 - 180.0).abs())
                } else {
                    i += 1;
                    let p = (f64::from(row[i - 1]) + 1.0) / 2.0 * (hi - lo) + lo;
                    (p, (p - y).abs())
                };
                let _ = p;
                sums[j] += d;
            }
        }
        sums.iter().map(|s| s / t.samples.len() as f64).collect()
    }
}

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let data = Path::new(&args[0]);
    let Dataset::Split { train, held_out } = Dataset::open(data)? else {
        anyhow::bail!("need a dataset with a held-out split");
    };
    let pre = Preprocessing::default();
    if args[1] == "--models" {
        // Score `tacpalm train`'s edge regressor (targets X / 12 mm and (sin, cos) of Rz).
        let dir = Path::new(&args[2]);
        let card = tacpalm_perception::card::ModelCard::load(dir)?;
        let n = card.networks.iter().find(|n| n.name == "edge").unwrap();
        let net = TactileNet::load(&n.config, &dir.join(&n.file))?;
        let x = tacpalm::training::load_frames(&held_out, &pre, n.config.input_px)?;
        let o = predict(&net, &x)?.to_vec2::<f32>()?;
        let (mut ex, mut ey) = (0.0, 0.0);
        for (row, s) in o.iter().zip(&held_out.samples) {
            ex += (f64::from(row[0]) * 12.0 - s.get(PoseAxis::X).unwrap()).abs();
            let p = f64::from(row[1]).atan2(f64::from(row[2])).to_degrees();
            ey += ((p - s.get(PoseAxis::Rz).unwrap() + 540.0) % 360.0 - 180.0).abs();
        }
        let k = held_out.samples.len() as f64;
        println!(
            "{}: best epoch {}/{} offset MAE {:.3} mm  yaw MAE {:.2} deg  ({:.0} s training)",
            dir.display(),
            n.best_epoch,
            n.epochs_run,
            ex / k,
            ey / k,
            n.train_seconds
        );
        return Ok(());
    }
    let px: usize = args[1].parse()?;
    let options = TrainOptions {
        epochs: args[2].parse()?,
        learning_rate: args[3].parse()?,
        lr_decay: args[4].parse()?,
        lr_patience: args[5].parse()?,
        patience: 100,
        ..TrainOptions::default()
    };
    let act = match args[6].as_str() {
        "elu" => Activation::Elu,
        _ => Activation::Relu,
    };
    let axes: Vec<PoseAxis> = args[7]
        .split(',')
        .map(PoseAxis::parse)
        .collect::<Result<_, _>>()?;
    let enc = Enc::new(axes.clone(), &train);
    let t0 = std::time::Instant::now();
    let x = tacpalm::training::load_frames(&train, &pre, px)?;
    let xt = tacpalm::training::load_frames(&held_out, &pre, px)?;
    println!(
        "{} training frames, {} held out, loaded in {:.1} s",
        train.samples.len(),
        held_out.samples.len(),
        t0.elapsed().as_secs_f64()
    );
    let views = [View {
        mirror: tacpalm_perception::mirror::Mirror::None,
        targets: enc.encode(&train),
        weights: None,
    }];
    let config = NetConfig::paper(px, act, enc.width());
    let mut t = std::time::Instant::now();
    let mut train_s = 0.0;
    let trained = train_views_inspect(
        &config,
        Objective::Regression,
        &x,
        &views,
        &options,
        |e, net| {
            let epoch_s = t.elapsed().as_secs_f64();
            train_s += epoch_s;
            let mae = enc.mae(&predict(net, &xt).unwrap(), &held_out);
            let maes: Vec<String> = axes
                .iter()
                .zip(&mae)
                .map(|(a, m)| format!("{} {m:.3}", a.column()))
                .collect();
            println!(
                "epoch {:2}  train {:.5}  val {:.5}  {:.0} s  held-out MAE: {}",
                e.epoch,
                e.train_loss,
                e.val_loss,
                epoch_s,
                maes.join(" ")
            );
            t = std::time::Instant::now();
        },
    )?;
    let mae = enc.mae(&predict(&trained.net, &xt)?, &held_out);
    println!(
        "kept epoch {}: held-out MAE {:?}; training {:.0} s",
        trained.best_epoch, mae, train_s
    );
    Ok(())
}
