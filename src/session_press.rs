//! A flat press measured over a whole session, as a real data set is taken: one free frame
//! at the session's start is the reference, and the taps that follow it, at depths taken in
//! turn, spread over the session. Against that old reference a drawn sensor's creep
//! ([`tacpalm_sim::instance::Creep`]) lowers every frame's SSIM as the session goes on, as
//! issue 38 measured on a real TacTip (the SSIM at one depth fell from 0.85 to 0.50 over a
//! session). [`crate::skin_response::flat_press_response`] is the same press with every frame
//! at the session's start.

use anyhow::{Result, bail};
use tacpalm_sensor::preprocess::Preprocessing;
use tacpalm_sim::SimConfig;

use crate::skin_response::{free_flat_top, palm_at_depth, ssim_slope_per_mm};

/// What a flat press gives over a session, by depth.
#[derive(Debug, Clone, PartialEq)]
pub struct SessionPress {
    /// The depths pressed, mm.
    pub depths_mm: Vec<f64>,
    /// Mean SSIM of each depth's taps over the whole session to the session-start reference.
    pub mean_ssim: Vec<f64>,
    /// SSIM of each depth at the session's start.
    pub start_ssim: Vec<f64>,
    /// SSIM of each depth at the session's end, to the same reference.
    pub end_ssim: Vec<f64>,
    /// The session's length, s.
    pub session_s: f64,
    /// Taps in it.
    pub taps: usize,
}

impl SessionPress {
    /// Least-squares fall of the session mean per mm between `from_mm` and `to_mm` (negative
    /// when it falls).
    pub fn mean_slope_per_mm(&self, from_mm: f64, to_mm: f64) -> f64 {
        ssim_slope_per_mm(&self.depths_mm, &self.mean_ssim, from_mm, to_mm)
    }

    /// Where the SSIM at one depth has drifted to by the session's end, interpolated at the
    /// depth whose start value is `start_ssim` (issue 38's real figure: from 0.85 to 0.50),
    /// or `None` when no pressed depth brackets it.
    pub fn drift_at_start_value(&self, start_ssim: f64) -> Option<f64> {
        let pairs = self.start_ssim.windows(2).zip(self.end_ssim.windows(2));
        for (s, e) in pairs {
            if (s[1]..=s[0]).contains(&start_ssim) && s[0] > s[1] {
                let f = (s[0] - start_ssim) / (s[0] - s[1]);
                return Some(e[0] + f * (e[1] - e[0]));
            }
        }
        None
    }
}

/// Presses a flat top on `sim`'s skin `taps` times over `session_s` s, tap k at
/// k·session_s/(taps − 1) s and at `depths_mm[k % len]` mm (each in [0, 5]), every frame
/// through `preprocessing` and compared with the free frame taken at the session's start
/// (5 mm above first touch). `sim.session_start_s` is where the session begins.
pub fn session_flat_press(
    sim: &SimConfig,
    preprocessing: &Preprocessing,
    depths_mm: &[f64],
    session_s: f64,
    taps: usize,
) -> Result<SessionPress> {
    if depths_mm.is_empty() || taps < 2 * depths_mm.len() {
        bail!("a session needs at least two taps at each depth");
    }
    if !(session_s > 0.0 && session_s.is_finite()) {
        bail!("the session's length must be a positive number of seconds, got {session_s}");
    }
    let (mut world, mut probe, _free) = free_flat_top(sim, preprocessing)?;
    let palm = sim.arm_start;
    let mut at = |depth: f64, t: f64| -> Result<f64> {
        let pose = palm_at_depth(&mut world, &palm, depth)?;
        probe.measure(&mut world, &pose, t)
    };
    let mut sums = vec![0.0; depths_mm.len()];
    let mut counts = vec![0usize; depths_mm.len()];
    let step = session_s / (taps - 1) as f64;
    for k in 0..taps {
        let i = k % depths_mm.len();
        sums[i] += at(depths_mm[i], k as f64 * step)?;
        counts[i] += 1;
    }
    let start_ssim = depths_mm
        .iter()
        .map(|&d| at(d, 0.0))
        .collect::<Result<Vec<_>>>()?;
    let end_ssim = depths_mm
        .iter()
        .map(|&d| at(d, session_s))
        .collect::<Result<Vec<_>>>()?;
    Ok(SessionPress {
        depths_mm: depths_mm.to_vec(),
        mean_ssim: sums
            .iter()
            .zip(&counts)
            .map(|(s, &n)| s / n as f64)
            .collect(),
        start_ssim,
        end_ssim,
        session_s,
        taps,
    })
}

impl std::fmt::Display for SessionPress {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(
            f,
            "{} taps over {:.0} s, to the session-start reference (depth mm: start / mean / end):",
            self.taps, self.session_s
        )?;
        for (((d, s), m), e) in self
            .depths_mm
            .iter()
            .zip(&self.start_ssim)
            .zip(&self.mean_ssim)
            .zip(&self.end_ssim)
        {
            write!(f, " {d:.0} mm {s:.3} / {m:.3} / {e:.3};")?;
        }
        write!(
            f,
            " mean falls {:.3}/mm over 1–5 mm",
            -self.mean_slope_per_mm(1.0, 5.0)
        )
    }
}
