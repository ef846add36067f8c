//! Diagnostic: a flat press's response (SSIM against depth, pin size, motion, growth) and the
//! free skin's mirror SSIM, for each scene given.
//!
//! `cargo run --release --example skin_press -- SCENE…` (default `scenes/default.ron`).

use std::path::PathBuf;

use tacpalm::experiments::load_sim_scene;
use tacpalm::session_press::session_flat_press;
use tacpalm::skin_response::{
    FLAT_PRESS_DEPTHS_MM, flat_press_response, free_mirror_ssim, ssim_slope_per_mm,
};

/// The session the creep is seen over, s, and the taps in it.
const SESSION_S: f64 = 10_000.0;
const TAPS: usize = 600;

fn main() -> anyhow::Result<()> {
    let mut paths: Vec<PathBuf> = std::env::args().skip(1).map(PathBuf::from).collect();
    if paths.is_empty() {
        paths.push(PathBuf::from("scenes/default.ron"));
    }
    for path in paths {
        let (scene, sim) = load_sim_scene(&path)?;
        let pre = &scene.sensor.preprocessing;
        let r = flat_press_response(&sim, pre, &FLAT_PRESS_DEPTHS_MM)?;
        let slope = ssim_slope_per_mm(&r.depths_mm, &r.ssim, 1.0, 5.0);
        let mirror = free_mirror_ssim(&sim, pre)?;
        println!(
            "{}\n{r}\nslope 1–5 mm {slope:.3}/mm; mirror {mirror:.3?}",
            path.display()
        );
        if sim.instance.is_some() {
            let s = session_flat_press(&sim, pre, &FLAT_PRESS_DEPTHS_MM, SESSION_S, TAPS)?;
            let drift = s.drift_at_start_value(0.85);
            println!("{s}\nsame-depth drift: 0.85 → {drift:.3?}");
        }
        println!();
    }
    Ok(())
}
