//! Diagnostic: SSIM to the free reference against true depth, for each family at a few poses.
//!
//! `cargo run --release --example ssim_curves -- [SCENE]` (default `scenes/default.ron`): uses
//! the scene's skin, camera and preprocessing. Handy when changing the synthetic world's model.

use std::path::PathBuf;

use tacpalm::experiments::load_sim_scene;
use tacpalm::trials::SsimProbe;
use tacpalm_core::Pose;
use tacpalm_sim::objects::{Family, ObjectSpec, Pose2};

const DEPTHS_MM: [f64; 9] = [0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 3.5, 4.0, 5.0];
const POSES: [(f64, f64, f64); 4] = [
    (0.0, 0.0, 0.0),
    (8.0, 8.0, 30.0),
    (12.0, 12.0, 60.0),
    (-8.0, 0.0, 30.0),
];

fn main() -> anyhow::Result<()> {
    let scene_path = std::env::args()
        .nth(1)
        .map_or_else(|| PathBuf::from("scenes/default.ron"), PathBuf::from);
    let (scene, sim) = load_sim_scene(&scene_path)?;
    let mut probe = SsimProbe::new(scene.sensor.preprocessing.clone())?;
    print!("{:<34}", "object (x, y, yaw) \\ depth mm");
    for d in DEPTHS_MM {
        print!("{d:>6}");
    }
    println!();
    for family in Family::ALL {
        let spec = ObjectSpec::new(family, 50.0)?;
        for (x, y, yaw) in POSES {
            let y = if family.is_edged() { 0.0 } else { y };
            let palm = sim.arm_start;
            let feature = Pose2 { x, y, yaw_deg: yaw };
            let (mut world, touch) = probe.reference_above(&sim, spec, feature, 3, (10.0, 0.2))?;
            print!("{:<34}", format!("{} ({x}, {y}, {yaw})", spec.name()));
            for d in DEPTHS_MM {
                let value = probe.measure(
                    &mut world,
                    &Pose {
                        z: touch - d,
                        ..palm
                    },
                    0.2,
                )?;
                print!("{value:>6.3}");
            }
            println!();
        }
    }
    Ok(())
}
