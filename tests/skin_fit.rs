//! The fitted skin (`scenes/skin_fitted.ron`) against the numbers issue 38 measured on a real
//! 127-pin TacTip pressed on a flat surface: SSIM to the free skin 1 → 5 mm within
//! [0.40, 0.90] and falling 0.08–0.12 per mm at the default resolution (128×128), a thin
//! bright ring of pins on dark (white fraction ≈ 0.11), small pins (diameter ÷ spacing ≈
//! 0.40, growing to the rim), little motion (0.014–0.019 disc radii outwards over 0 → 4 mm)
//! and little growth (≈ 4 %). Frame by frame against a fresh reference the fitted skin
//! misses the band at 1 mm; over a session against one old reference, as the real set was
//! taken, it lies in it (`docs/sim-model.md`, "Fitted skin"). Deterministic: the instant
//! figures render every frame at time 0 from the scene's seed, the sessions from drawn
//! sensors 1–6.

use std::path::Path;

use tacpalm::experiments::load_sim_scene;
use tacpalm::session_press::{SessionPress, session_flat_press};
use tacpalm::skin_response::{
    FLAT_PRESS_DEPTHS_MM, FlatPressResponse, flat_press_response, ssim_slope_per_mm,
};
use tacpalm_sim::instance::SensorInstance;

fn response(scene: &str) -> FlatPressResponse {
    let (scene, sim) = load_sim_scene(Path::new(scene)).expect("the scene loads");
    let r = flat_press_response(&sim, &scene.sensor.preprocessing, &FLAT_PRESS_DEPTHS_MM)
        .expect("a flat press renders");
    println!("{}:\n{r}", scene.name);
    r
}

/// Issue 38's band: every depth 1–5 mm in [0.40, 0.90], falling at every step, 0.08–0.12
/// per mm (least squares over 1–5 mm).
fn in_the_real_band(r: &FlatPressResponse) -> Result<(), String> {
    for (d, s) in r.depths_mm.iter().zip(&r.ssim) {
        if *d >= 1.0 && !(0.40..=0.90).contains(s) {
            return Err(format!("SSIM {s:.3} at {d} mm is outside [0.40, 0.90]"));
        }
    }
    if r.ssim.windows(2).any(|p| p[1] >= p[0]) {
        return Err(format!("SSIM turns back up: {:?}", r.ssim));
    }
    let slope = ssim_slope_per_mm(&r.depths_mm, &r.ssim, 1.0, 5.0);
    if !(-0.12..=-0.08).contains(&slope) {
        return Err(format!("falls {:.3}/mm, not 0.08–0.12", -slope));
    }
    Ok(())
}

#[test]
fn the_fitted_skin_falls_gently_and_never_turns_back_up() {
    // What the fit gives today, tighter than the default's 0.18/mm and its turn at 4 mm. It
    // misses the band only at 1 mm (0.964 > 0.90) and by its slope (0.124/mm).
    let r = response("scenes/skin_fitted.ron");
    assert!(r.ssim.windows(2).all(|p| p[1] < p[0]), "{:?}", r.ssim);
    let slope = ssim_slope_per_mm(&r.depths_mm, &r.ssim, 1.0, 5.0);
    assert!((-0.13..=-0.08).contains(&slope), "falls {:.3}/mm", -slope);
    let at = |d: f64| r.ssim[r.depths_mm.iter().position(|&x| x == d).expect("pressed")];
    assert!((0.40..=0.60).contains(&at(5.0)), "{:?}", r.ssim);
    assert!(at(4.0) > 0.438, "below every real frame: {:?}", r.ssim);
}

#[test]
fn the_fitted_skin_looks_like_the_real_one_after_thresholding() {
    let r = response("scenes/skin_fitted.ron");
    let (g, m) = (r.geometry, r.motion);
    assert_eq!(g.pins, 127, "every pin shows as its own blob: {g:?}");
    assert!(
        r.white_fraction < 0.25,
        "white fraction {:.3}",
        r.white_fraction
    );
    assert!((0.40..=0.50).contains(&g.ratio_centre), "{g:?}; real 0.40");
    assert!(
        g.diameter_rim > 1.2 * g.diameter_centre,
        "pins grow to the rim: {g:?}"
    );
    assert!((0.014..=0.019).contains(&m.outward_mean), "{m:?}");
    assert!(
        (0.0..=0.06).contains(&m.growth_in_contact),
        "{m:?}; real ≈ 4 %"
    );
}

#[test]
fn the_default_skin_still_answers_too_strongly() {
    // the fit is opt-in: today's skin keeps issue 38's numbers, and fails the band
    let r = response("scenes/default.ron");
    assert!(in_the_real_band(&r).is_err());
    let slope = ssim_slope_per_mm(&r.depths_mm, &r.ssim, 1.0, 4.0);
    assert!(slope < -0.2, "default falls {:.3}/mm", -slope);
    assert!(r.ssim[5] > r.ssim[4], "turns back up at 5 mm: {:?}", r.ssim);
    assert!(
        r.white_fraction > 0.35,
        "white fraction {:.3}",
        r.white_fraction
    );
    assert!(r.geometry.ratio_centre > 0.6, "{:?}", r.geometry);
    assert!(r.motion.outward_mean > 0.05, "{:?}", r.motion);
    assert!(r.motion.growth_in_contact > 0.1, "{:?}", r.motion);
}

/// The fitted skin on drawn sensors 1–6 with a creep of `creep_mm`, each pressed through a
/// session as a real set is taken: one free reference at its start, 600 taps over 10 000 s
/// (5 000 taps at `collect`'s 2 s each, sampled), the depths in turn.
fn sessions(creep_mm: f64) -> Vec<SessionPress> {
    let (scene, sim) = load_sim_scene(Path::new("scenes/skin_fitted.ron")).expect("loads");
    (1..=6)
        .map(|seed| {
            let mut sim = sim.clone();
            sim.instance = Some(SensorInstance {
                creep_mm,
                ..SensorInstance::drawn(seed)
            });
            let pre = &scene.sensor.preprocessing;
            let s = session_flat_press(&sim, pre, &FLAT_PRESS_DEPTHS_MM, 10_000.0, 600)
                .expect("a session renders");
            println!("sensor {seed}, creep {creep_mm} mm: {s}");
            s
        })
        .collect()
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    (v[(v.len() - 1) / 2] + v[v.len() / 2]) / 2.0
}

#[test]
fn over_a_session_to_one_old_reference_the_fitted_skin_lies_in_the_real_band() {
    // The real band is a session's: its frames were compared with one free frame. With the
    // default creep (0.3 mm, an assumption) every draw's session mean lies in [0.40, 0.90]
    // and the median draw falls within 0.08–0.12 per mm (draws: 0.05–0.11).
    let all = sessions(0.3);
    for s in &all {
        for (d, m) in s.depths_mm.iter().zip(&s.mean_ssim) {
            if *d >= 1.0 {
                assert!((0.40..=0.90).contains(m), "{m:.3} at {d} mm: {s}");
            }
        }
        assert!(s.mean_ssim.windows(2).all(|p| p[1] < p[0]), "{s}");
        // At the session's start the skin is the instantaneous one: above 0.95 at 1 mm.
        assert!(s.start_ssim[1] > 0.95, "{s}");
    }
    let slope = median(all.iter().map(|s| s.mean_slope_per_mm(1.0, 5.0)).collect());
    assert!((-0.12..=-0.08).contains(&slope), "median {slope:.3}/mm");
}

#[test]
fn a_creep_as_large_as_the_real_drift_leaves_too_little_depth_signal() {
    // Real: the SSIM at one depth fell from 0.85 to 0.50 over a session, and the set still
    // fell 0.08–0.10 per mm. The default creep drifts less (median 0.70); a creep that
    // drifts as far (0.8 mm: median 0.45) moves the pins off their reference, and the depth
    // signal goes (median 0.03 per mm).
    let end = |all: &[SessionPress]| {
        median(
            all.iter()
                .map(|s| s.drift_at_start_value(0.85).expect("bracketed"))
                .collect(),
        )
    };
    assert!(end(&sessions(0.3)) > 0.65);
    let large = sessions(0.8);
    assert!((0.40..=0.55).contains(&end(&large)), "{}", end(&large));
    let slope = median(
        large
            .iter()
            .map(|s| s.mean_slope_per_mm(1.0, 5.0))
            .collect(),
    );
    assert!(slope > -0.06, "median {slope:.3}/mm");
}
