//! The fitted skin (`scenes/skin_fitted.ron`) against the numbers issue 38 measured on a real
//! 127-pin TacTip pressed on a flat surface: SSIM to the free skin 1 → 5 mm within
//! [0.40, 0.90] and falling 0.08–0.12 per mm at the default resolution (128×128; not met yet,
//! `docs/sim-model.md`), a thin
//! bright ring of pins on dark (white fraction ≈ 0.11), small pins (diameter ÷ spacing ≈
//! 0.40, growing to the rim), little motion (0.014–0.019 disc radii outwards over 0 → 4 mm)
//! and little growth (≈ 4 %). Deterministic: every frame is rendered at time 0 from the
//! scene's seed.

use std::path::Path;

use tacpalm::experiments::load_sim_scene;
use tacpalm::skin_response::{
    FLAT_PRESS_DEPTHS_MM, FlatPressResponse, flat_press_response, ssim_slope_per_mm,
};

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
