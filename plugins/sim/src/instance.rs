//! One physical sensor out of many: no two TacTips are alike. Their skins are cast or printed
//! and their cameras mounted by hand, so a real sensor's pins sit a little off the nominal
//! grid and differ in size, its lens axis misses the skin's centre, its LEDs light one side
//! more than the other, and its gel creeps slowly over a session. A [`SensorInstance`]
//! states how strongly each of these varies and a seed; [`SensorInstance::draw`] draws the
//! one sensor that seed names. The nominal sensor (no instance) is the perfectly symmetric
//! skin and camera the shipped models were trained on.
//!
//! The strengths' defaults and their sources are in `docs/sim-model.md` ("Sensor
//! instances"). Frames: pin offsets in the palm frame, mm; the lens offset in frame pixels
//! (column, row); the lighting gradient per disc radius along a direction in the image.

use serde::{Deserialize, Serialize};

use crate::check::{self, BadSetting};
use crate::rng::SimRng;

/// How one physical sensor departs from the nominal skin and camera, as written in a scene
/// (`world: Sim((instance: Some((seed: 2))))`). Every strength 0 draws the nominal sensor.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SensorInstance {
    /// Which sensor: the seed its departures are drawn from (not the noise's seed). Outputs
    /// name the sensor by it (`drawn sensor 2`).
    pub seed: u64,
    /// Standard deviation of each pin's position off the nominal hexagonal grid, per axis,
    /// mm; in [0, 1].
    pub pin_jitter_mm: f64,
    /// Standard deviation of each pin's diameter over the nominal one (0.1 = ±10 %); in
    /// [0, 0.5].
    pub pin_size_spread: f64,
    /// Standard deviation of where the lens axis meets the frame, per axis, frame pixels at
    /// the frame's own resolution; in [0, 20].
    pub lens_offset_px: f64,
    /// Brightness change across the disc from the lit side to the other, over the disc's
    /// radius (0.1: ±10 % at the rim), along a drawn direction; in [0, 0.5].
    pub lighting_gradient: f64,
    /// How far the pins creep in the end over a session (the gel relaxing under the skin),
    /// mm: a shift of the whole pin field plus a radial spread, both drawn; in [0, 2].
    pub creep_mm: f64,
    /// Time constant of that creep, s: it has gone 63 % of the way this long after the
    /// session's start (1 − e^(−t/τ)); in (0, 1 000 000].
    pub creep_time_s: f64,
}

impl Default for SensorInstance {
    fn default() -> Self {
        Self {
            seed: 1,
            pin_jitter_mm: 0.12,
            pin_size_spread: 0.15,
            lens_offset_px: 0.3,
            lighting_gradient: 0.1,
            creep_mm: 0.3,
            creep_time_s: 1800.0,
        }
    }
}

impl SensorInstance {
    /// The sensor drawn from `seed` with the default strengths.
    pub fn drawn(seed: u64) -> Self {
        Self {
            seed,
            ..Self::default()
        }
    }

    /// Checks every strength is finite and in the range on its field; the error names it.
    pub fn validate(&self) -> Result<(), BadSetting> {
        check::closed("pin_jitter_mm", self.pin_jitter_mm, 0.0, 1.0, "mm")?;
        check::closed("pin_size_spread", self.pin_size_spread, 0.0, 0.5, "")?;
        check::closed("lens_offset_px", self.lens_offset_px, 0.0, 20.0, "pixels")?;
        check::closed("lighting_gradient", self.lighting_gradient, 0.0, 0.5, "")?;
        check::closed("creep_mm", self.creep_mm, 0.0, 2.0, "mm")?;
        check::above("creep_time_s", self.creep_time_s, 0.0, 1e6, "s")
    }

    /// Draws this sensor's departures for a skin of `pins` pins (in the nominal layout's
    /// order).
    pub fn draw(&self, pins: usize) -> DrawnSensor {
        let mut rng = SimRng::new(self.seed ^ 0x5e45_0a11_1e55_u64);
        let pair = |sd: f64, rng: &mut SimRng| [sd * rng.normal(), sd * rng.normal()];
        let lens_offset_px = pair(self.lens_offset_px, &mut rng);
        let angle = rng.uniform(0.0, std::f64::consts::TAU);
        let gradient = [
            self.lighting_gradient * angle.cos(),
            self.lighting_gradient * angle.sin(),
        ];
        // The creep: a shift of the field and a radial spread, the spread's share drawn.
        let shift = pair(1.0, &mut rng);
        let spread = rng.normal();
        let pins = (0..pins)
            .map(|_| PinDeparture {
                offset_mm: pair(self.pin_jitter_mm, &mut rng),
                scale: (1.0 + self.pin_size_spread * rng.normal()).max(0.25),
            })
            .collect();
        DrawnSensor {
            pins,
            lens_offset_px,
            lighting: Lighting { gradient },
            creep: Creep {
                amplitude_mm: self.creep_mm,
                time_s: self.creep_time_s,
                shift,
                spread,
            },
        }
    }
}

/// The name of the sensor a world renders with, for outputs: `nominal sensor` or `drawn
/// sensor N`.
pub fn sensor_name(instance: Option<&SensorInstance>) -> String {
    match instance {
        None => "nominal sensor".to_owned(),
        Some(i) => format!("drawn sensor {}", i.seed),
    }
}

/// How one pin of a drawn sensor departs from the nominal one.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PinDeparture {
    /// Offset of its undeformed position, palm frame, mm.
    pub offset_mm: [f64; 2],
    /// Its diameter over the nominal one.
    pub scale: f64,
}

/// One drawn sensor: every departure, fixed for its life.
#[derive(Debug, Clone, PartialEq)]
pub struct DrawnSensor {
    /// Per pin, in the nominal layout's order.
    pub pins: Vec<PinDeparture>,
    /// Where the lens axis meets the frame, off the camera's stated place, pixels (column,
    /// row).
    pub lens_offset_px: [f64; 2],
    /// Its uneven lighting.
    pub lighting: Lighting,
    /// The slow creep of the pins over a session.
    pub creep: Creep,
}

impl DrawnSensor {
    /// The nominal sensor's (no departure) for `pins` pins.
    pub fn nominal(pins: usize) -> Self {
        Self {
            pins: vec![
                PinDeparture {
                    offset_mm: [0.0, 0.0],
                    scale: 1.0,
                };
                pins
            ],
            lens_offset_px: [0.0, 0.0],
            lighting: Lighting::default(),
            creep: Creep::default(),
        }
    }
}

/// A drawn sensor's uneven lighting: brighter on one side of the disc.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Lighting {
    /// Relative brightness change per disc radius along the image's column and row axes.
    pub gradient: [f64; 2],
}

impl Lighting {
    /// The relative gain at image offset (`dx`, `dy`) from the lens axis, in disc radii:
    /// 1 + gradient · offset.
    pub fn gain(&self, dx: f64, dy: f64) -> f64 {
        1.0 + self.gradient[0] * dx + self.gradient[1] * dy
    }
}

/// The slow creep of a drawn sensor's pins over a session (the gel relaxing under the skin).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Creep {
    /// The creep in the end, mm.
    pub amplitude_mm: f64,
    /// Its time constant, s.
    pub time_s: f64,
    /// Direction and share of the field's shift (standard normal per axis).
    pub shift: [f64; 2],
    /// Share of the radial spread (standard normal).
    pub spread: f64,
}

/// Creep is followed in steps of this much, mm: the pins are redrawn when it has moved on
/// by a step, not every frame.
pub const CREEP_STEP_MM: f64 = 0.005;

impl Creep {
    /// How far the creep has gone at `time_s` s into the session, as a whole number of
    /// [`CREEP_STEP_MM`] steps (0 at the start, and always for a sensor that does not creep).
    pub fn step_at(&self, time_s: f64) -> i64 {
        if self.amplitude_mm <= 0.0 || !time_s.is_finite() || time_s <= 0.0 {
            return 0;
        }
        let gone = 1.0 - (-time_s / self.time_s.max(1e-3)).exp();
        (self.amplitude_mm * gone / CREEP_STEP_MM).round() as i64
    }

    /// The creep of a pin whose undeformed place is `p` (palm frame, mm) on a skin of radius
    /// `radius_mm`, after `step` steps, mm.
    pub fn offset_mm(&self, step: i64, p: [f64; 2], radius_mm: f64) -> [f64; 2] {
        let gone = step as f64 * CREEP_STEP_MM;
        let r = radius_mm.max(1e-9);
        [
            gone * (self.shift[0] + self.spread * p[0] / r) / 2.0,
            gone * (self.shift[1] + self.spread * p[1] / r) / 2.0,
        ]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_seed_draws_one_sensor_and_another_seed_another() {
        let a = SensorInstance::drawn(2).draw(127);
        assert_eq!(a, SensorInstance::drawn(2).draw(127));
        assert_ne!(a, SensorInstance::drawn(3).draw(127));
        let sd = |v: &[f64]| (v.iter().map(|x| x * x).sum::<f64>() / v.len() as f64).sqrt();
        let xs: Vec<f64> = a.pins.iter().map(|p| p.offset_mm[0]).collect();
        assert!((0.08..0.16).contains(&sd(&xs)), "{}", sd(&xs));
    }

    #[test]
    fn no_strength_draws_the_nominal_sensor() {
        let none = SensorInstance {
            pin_jitter_mm: 0.0,
            pin_size_spread: 0.0,
            lens_offset_px: 0.0,
            lighting_gradient: 0.0,
            creep_mm: 0.0,
            ..SensorInstance::drawn(9)
        };
        let d = none.draw(19);
        assert_eq!(d.pins, DrawnSensor::nominal(19).pins);
        assert_eq!(
            (d.lens_offset_px, d.lighting.gradient),
            ([0.0; 2], [0.0; 2])
        );
        assert_eq!(d.creep.step_at(1800.0), 0);
    }

    #[test]
    fn creep_builds_up_over_a_session_and_settles() {
        let c = SensorInstance::drawn(4).draw(1).creep;
        assert_eq!(c.step_at(0.0), 0);
        assert_eq!(c.step_at(1800.0), 38, "63 % of 0.3 mm in 0.005 mm steps");
        assert!(c.step_at(900.0) > 0 && c.step_at(900.0) < 38);
        assert_eq!(c.step_at(1e6), 60, "all 0.3 mm in the end");
        let moved = c.offset_mm(60, [0.0, 0.0], 20.0);
        assert!(moved[0].hypot(moved[1]) > 0.0);
    }

    #[test]
    fn strengths_out_of_range_are_refused_by_name() {
        for (bad, name) in [
            (
                SensorInstance {
                    pin_jitter_mm: -0.1,
                    ..Default::default()
                },
                "pin_jitter_mm",
            ),
            (
                SensorInstance {
                    creep_time_s: 0.0,
                    ..Default::default()
                },
                "creep_time_s",
            ),
            (
                SensorInstance {
                    lighting_gradient: f64::NAN,
                    ..Default::default()
                },
                "lighting_gradient",
            ),
        ] {
            let e = bad.validate().unwrap_err().to_string();
            assert!(e.contains(name), "{e}");
        }
    }
}
