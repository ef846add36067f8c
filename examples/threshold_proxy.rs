//! Diagnostic: the two SSIM thresholds' protocols in miniature, without the strategy. On every
//! training object, the mean SSIM of contacts 3 mm deep at random Table 1 poses (`calibrate
//! contact`'s protocol) and at the grasp pose (the contact centred, yaw 0: what `calibrate
//! loss-of-contact` measures once the adjustment has converged).
//!
//! `cargo run --release --example threshold_proxy -- SCENE [CONTACTS]`.

use std::path::PathBuf;

use tacpalm::experiments::{load_objects, load_sim_scene};
use tacpalm::trials::{SsimProbe, random_feature};
use tacpalm_core::Pose;
use tacpalm_sim::SimConfig;
use tacpalm_sim::objects::{ObjectSpec, Pose2, Split};
use tacpalm_sim::rng::SimRng;

const DEPTH_MM: f64 = 3.0;

/// SSIM of a contact `DEPTH_MM` deep at `feature` to the free frame 10 mm above first touch.
fn ssim_at(
    sim: &SimConfig,
    probe: &mut SsimProbe,
    spec: ObjectSpec,
    feature: Pose2,
    seed: u64,
) -> anyhow::Result<f64> {
    let (mut world, touch) = probe.reference_above(sim, spec, feature, seed, (10.0, 0.2))?;
    let pressed = Pose {
        z: touch - DEPTH_MM,
        ..sim.arm_start
    };
    probe.measure(&mut world, &pressed, 2.0)
}

fn main() -> anyhow::Result<()> {
    let mut args = std::env::args().skip(1);
    let path = args
        .next()
        .map_or_else(|| PathBuf::from("scenes/default.ron"), PathBuf::from);
    let contacts: usize = args.next().map_or(Ok(20), |a| a.parse())?;
    let (scene, sim) = load_sim_scene(&path)?;
    let mut probe = SsimProbe::new(scene.sensor.preprocessing.clone())?;
    let objects = load_objects(None)?.split(Split::Train);
    let mut rng = SimRng::new(1);
    let (mut random_all, mut grasp_all) = (0.0, 0.0);
    for spec in &objects {
        let mut random = 0.0;
        for _ in 0..contacts {
            let f = random_feature(spec, &mut rng);
            random += ssim_at(&sim, &mut probe, *spec, f, rng.next_u64())?;
        }
        random /= contacts as f64;
        let centred = match spec.family.is_edged() {
            true => Pose2 {
                x: spec.size_mm / 2.0,
                y: 0.0,
                yaw_deg: 0.0,
            },
            false => Pose2 {
                x: 0.0,
                y: 0.0,
                yaw_deg: 0.0,
            },
        };
        let grasp = ssim_at(&sim, &mut probe, *spec, centred, 7)?;
        println!("{:<22} random {random:.3} grasp {grasp:.3}", spec.name());
        random_all += random;
        grasp_all += grasp;
    }
    let n = objects.len() as f64;
    println!(
        "{}: contact {:.3} grasp {:.3}",
        path.display(),
        random_all / n,
        grasp_all / n
    );
    Ok(())
}
