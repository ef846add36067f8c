//! Faults the synthetic world can inject, set in the scene (`world: Sim((faults: [...]))`), and
//! what each does to the camera, the skin, the object and the arm, as plain functions. The
//! pipeline is never told: it must notice (or survive) them from what it measures.

use serde::{Deserialize, Serialize};

use crate::rng::SimRng;

/// One injected fault. Times are application time, s.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub enum InjectedFault {
    /// From `from_s` until `until_s` the camera delivers no frame with probability `rate` at
    /// each frame (1.0: an outage).
    FrameDrops {
        /// Start, s.
        from_s: f64,
        /// End, s (`inf` for ever).
        until_s: f64,
        /// Probability a frame is lost, 0–1.
        rate: f64,
    },
    /// From `from_s` the camera keeps announcing frames but hands over the same image (a hung
    /// driver repeating its last buffer).
    FrozenCamera {
        /// Start, s.
        from_s: f64,
    },
    /// From `from_s` until `until_s` every pixel gets extra Gaussian noise of `sigma` grey
    /// levels (electrical interference).
    NoiseBurst {
        /// Start, s.
        from_s: f64,
        /// End, s.
        until_s: f64,
        /// Standard deviation, grey levels.
        sigma: f64,
    },
    /// From `from_s` the LEDs dim (or brighten): the image's gain changes by `gain_per_s`
    /// per second (−0.03: 3 % darker every second), never below zero.
    LightingDrift {
        /// Start, s.
        from_s: f64,
        /// Change of gain per second, 1/s.
        gain_per_s: f64,
    },
    /// A worn skin: this fraction of the pins has lost its white tip and no longer shows, from
    /// the start (which pins, drawn from the world's seed).
    PinLoss {
        /// Fraction of pins lost, 0–1.
        fraction: f64,
    },
    /// From `from_s` the object is slippery: the fingertips' friction on it is multiplied by
    /// `friction_factor` (a wet or oily surface).
    ObjectSlip {
        /// Start, s.
        from_s: f64,
        /// Multiplier of the fingertip friction coefficient, 0–1.
        friction_factor: f64,
    },
    /// At `at_s` the arm's controller goes into error mode: it stops where it is and refuses
    /// every motion after.
    ArmError {
        /// When, s.
        at_s: f64,
    },
}

impl InjectedFault {
    /// Its name in plain words, for tables.
    pub fn kind(&self) -> &'static str {
        match self {
            InjectedFault::FrameDrops { rate, .. } if *rate >= 1.0 => "camera outage",
            InjectedFault::FrameDrops { .. } => "frame drops",
            InjectedFault::FrozenCamera { .. } => "frozen camera",
            InjectedFault::NoiseBurst { .. } => "noise burst",
            InjectedFault::LightingDrift { .. } => "lighting drift",
            InjectedFault::PinLoss { .. } => "pin loss",
            InjectedFault::ObjectSlip { .. } => "object slip",
            InjectedFault::ArmError { .. } => "arm error",
        }
    }

    /// Checks the numbers; the error names the fault and the field.
    pub fn validate(&self) -> Result<(), String> {
        let unit = |name: &str, v: f64| {
            if (0.0..=1.0).contains(&v) {
                Ok(())
            } else {
                Err(format!("{}: {name} must be in 0–1, not {v}", self.kind()))
            }
        };
        let time = |name: &str, v: f64| {
            if v >= 0.0 {
                Ok(())
            } else {
                Err(format!("{}: {name} must be ≥ 0 s, not {v}", self.kind()))
            }
        };
        match *self {
            InjectedFault::FrameDrops {
                from_s,
                until_s,
                rate,
            } => time("from_s", from_s)
                .and(time("until_s", until_s))
                .and(unit("rate", rate)),
            InjectedFault::FrozenCamera { from_s } => time("from_s", from_s),
            InjectedFault::NoiseBurst {
                from_s,
                until_s,
                sigma,
            } => time("from_s", from_s).and(time("until_s", until_s)).and(
                if sigma >= 0.0 && sigma.is_finite() {
                    Ok(())
                } else {
                    Err(format!("noise burst: sigma must be ≥ 0, not {sigma}"))
                },
            ),
            InjectedFault::LightingDrift { from_s, gain_per_s } => {
                time("from_s", from_s).and(if gain_per_s.is_finite() {
                    Ok(())
                } else {
                    Err("lighting drift: gain_per_s must be finite".into())
                })
            }
            InjectedFault::PinLoss { fraction } => unit("fraction", fraction),
            InjectedFault::ObjectSlip {
                from_s,
                friction_factor,
            } => time("from_s", from_s).and(unit("friction_factor", friction_factor)),
            InjectedFault::ArmError { at_s } => time("at_s", at_s),
        }
    }
}

/// What the camera does with one frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum FrameFate {
    /// No frame this time.
    Dropped,
    /// A frame is announced, but it is the previous image again.
    Repeated,
    /// A fresh frame, its gain scaled and extra noise (grey levels, σ) added.
    Fresh {
        /// Multiplier of every pixel's value.
        gain: f64,
        /// Extra noise, grey levels.
        noise_sigma: f64,
    },
}

/// What the camera does with the frame at `now_s` under `faults`; `rng` draws the drops.
pub fn frame_fate(faults: &[InjectedFault], now_s: f64, rng: &mut SimRng) -> FrameFate {
    let mut gain = 1.0;
    let mut noise_sigma: f64 = 0.0;
    let mut fate = None;
    for fault in faults {
        match *fault {
            // One draw per frame inside the window.
            InjectedFault::FrameDrops {
                from_s,
                until_s,
                rate,
            } if (from_s..until_s).contains(&now_s) && rng.uniform(0.0, 1.0) < rate => {
                fate = Some(FrameFate::Dropped);
            }
            InjectedFault::FrozenCamera { from_s } if now_s >= from_s => {
                fate.get_or_insert(FrameFate::Repeated);
            }
            InjectedFault::NoiseBurst {
                from_s,
                until_s,
                sigma,
            } if (from_s..until_s).contains(&now_s) => noise_sigma = noise_sigma.hypot(sigma),
            InjectedFault::LightingDrift { from_s, gain_per_s } if now_s >= from_s => {
                gain = (gain + gain_per_s * (now_s - from_s)).max(0.0);
            }
            _ => {}
        }
    }
    fate.unwrap_or(FrameFate::Fresh { gain, noise_sigma })
}

/// Scales every pixel of `pixels` by `gain` and adds Gaussian noise of `sigma` grey levels
/// drawn from `rng`, rounding and clamping to 0–255.
pub fn degrade(pixels: &mut [u8], gain: f64, sigma: f64, rng: &mut SimRng) {
    if gain == 1.0 && sigma == 0.0 {
        return;
    }
    for p in pixels {
        let noise = if sigma > 0.0 {
            sigma * rng.normal()
        } else {
            0.0
        };
        *p = (f64::from(*p) * gain + noise).round().clamp(0.0, 255.0) as u8;
    }
}

/// The fraction of pins lost to wear.
pub fn pins_lost(faults: &[InjectedFault]) -> f64 {
    faults
        .iter()
        .filter_map(|f| match f {
            InjectedFault::PinLoss { fraction } => Some(*fraction),
            _ => None,
        })
        .fold(0.0, f64::max)
}

/// The factor on the fingertips' friction at `now_s`.
pub fn friction_factor(faults: &[InjectedFault], now_s: f64) -> f64 {
    faults
        .iter()
        .filter_map(|f| match *f {
            InjectedFault::ObjectSlip {
                from_s,
                friction_factor,
            } if now_s >= from_s => Some(friction_factor),
            _ => None,
        })
        .fold(1.0, f64::min)
}

/// When the arm goes into error mode, if it does.
pub fn arm_error_at(faults: &[InjectedFault]) -> Option<f64> {
    faults
        .iter()
        .filter_map(|f| match f {
            InjectedFault::ArmError { at_s } => Some(*at_s),
            _ => None,
        })
        .reduce(f64::min)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_camera_faults_act_only_in_their_windows() {
        let mut rng = SimRng::new(1);
        let faults = [
            InjectedFault::FrameDrops {
                from_s: 1.0,
                until_s: 2.0,
                rate: 1.0,
            },
            InjectedFault::NoiseBurst {
                from_s: 3.0,
                until_s: 4.0,
                sigma: 20.0,
            },
            InjectedFault::LightingDrift {
                from_s: 5.0,
                gain_per_s: -0.1,
            },
            InjectedFault::FrozenCamera { from_s: 9.0 },
        ];
        let fresh = |gain: f64, noise_sigma: f64| FrameFate::Fresh { gain, noise_sigma };
        assert_eq!(frame_fate(&faults, 0.5, &mut rng), fresh(1.0, 0.0));
        assert_eq!(frame_fate(&faults, 1.5, &mut rng), FrameFate::Dropped);
        assert_eq!(frame_fate(&faults, 3.5, &mut rng), fresh(1.0, 20.0));
        let FrameFate::Fresh { gain, .. } = frame_fate(&faults, 7.0, &mut rng) else {
            panic!("fresh")
        };
        assert!((gain - 0.8).abs() < 1e-12);
        assert_eq!(frame_fate(&faults, 9.0, &mut rng), FrameFate::Repeated);
    }

    #[test]
    fn drops_follow_their_rate() {
        let mut rng = SimRng::new(7);
        let faults = [InjectedFault::FrameDrops {
            from_s: 0.0,
            until_s: f64::INFINITY,
            rate: 0.3,
        }];
        let dropped = (0..10_000)
            .filter(|_| frame_fate(&faults, 1.0, &mut rng) == FrameFate::Dropped)
            .count();
        assert!((2_800..3_200).contains(&dropped), "{dropped}");
    }

    #[test]
    fn degrading_scales_and_clamps() {
        let mut rng = SimRng::new(3);
        let mut px = [100u8, 200, 250];
        degrade(&mut px, 1.1, 0.0, &mut rng);
        assert_eq!(px, [110, 220, 255]);
        let mut flat = vec![128u8; 20_000];
        degrade(&mut flat, 1.0, 10.0, &mut rng);
        let mean = flat.iter().map(|&p| f64::from(p)).sum::<f64>() / flat.len() as f64;
        let var = flat
            .iter()
            .map(|&p| (f64::from(p) - mean).powi(2))
            .sum::<f64>()
            / flat.len() as f64;
        assert!((mean - 128.0).abs() < 0.3 && (var.sqrt() - 10.0).abs() < 0.3);
    }

    #[test]
    fn skin_object_and_arm_faults_are_read_from_the_list() {
        let faults = [
            InjectedFault::PinLoss { fraction: 0.2 },
            InjectedFault::ObjectSlip {
                from_s: 2.0,
                friction_factor: 0.5,
            },
            InjectedFault::ArmError { at_s: 4.0 },
        ];
        assert_eq!(pins_lost(&faults), 0.2);
        assert_eq!(friction_factor(&faults, 1.0), 1.0);
        assert_eq!(friction_factor(&faults, 2.0), 0.5);
        assert_eq!(arm_error_at(&faults), Some(4.0));
        assert_eq!(arm_error_at(&[]), None);
        let bad = InjectedFault::PinLoss { fraction: 1.5 };
        assert!(bad.validate().unwrap_err().contains("fraction"));
    }
}
