//! Pose targets and how a regressor's outputs encode them (mm, degrees, palm frame): X and Y
//! scaled to [−1, 1]; periodic yaw as (sin, cos) of its phase, as the paper's degrees
//! (`train --yaw-encoding degrees`, M1 and M2) or, for M3's signed classes, as |yaw| — a
//! number scaled to [−1, 1] or (sin, cos) of its phase (`train --magnitude-encoding`) — with
//! the sign from the class. A one-shape set's targets ([`Target::Linear`], [`Target::Turn`])
//! carry their own training range: any of the six coordinates, scaled to [−1, 1] over it, or a
//! rotation spanning half a turn or more as (sin, cos).

use crate::dataset::{PoseAxis, Sample};
use crate::model_sets::{Class, FIELD_MM, Shape};

/// One regression target of a class.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub enum Target {
    /// X, mm, in [−12, 12]; one output.
    X,
    /// Y, mm, in [−12, 12]; one output.
    Y,
    /// Yaw with this period (degrees), encoded as (sin, cos) of its phase; two outputs.
    Yaw {
        /// 180 for curved tops, 360 for edges.
        period_deg: f64,
    },
    /// |yaw| in [0, half period], degrees, scaled to [−1, 1]; one output (sign from the class).
    YawMagnitude {
        /// 180 for curved tops, 360 for edges.
        period_deg: f64,
    },
    /// |yaw| in [0, half period], degrees, encoded as (sin, cos) of its phase, as
    /// [`Target::Yaw`] encodes a signed yaw (the range a half turn of phase); two outputs (sign
    /// from the class; `train --magnitude-encoding sin-cos`).
    YawMagnitudeSinCos {
        /// 180 for curved tops, 360 for edges.
        period_deg: f64,
    },
    /// Yaw with this period in degrees, wrapped into [−period/2, period/2): one output, the
    /// paper's M1/M2 target (`train --yaw-encoding degrees`), which aliases across the wrap.
    YawDegrees {
        /// 180 for curved tops, 360 for edges.
        period_deg: f64,
    },
    /// A one-shape set's coordinate (mm or degrees) scaled from its training range
    /// [`low`, `high`] to [−1, 1]; one output ([`Target::for_range`]).
    Linear {
        /// The coordinate.
        axis: PoseAxis,
        /// Least value in training, mm or degrees.
        low: f64,
        /// Greatest value in training, mm or degrees (above `low`).
        high: f64,
    },
    /// A one-shape set's rotation whose training range spans half a turn or more, as (sin,
    /// cos) of the angle (period 360°); two outputs, scored modulo 360°.
    Turn {
        /// The rotation: Rx, Ry or Rz.
        axis: PoseAxis,
    },
}

impl Target {
    /// Network outputs this target takes.
    pub fn width(self) -> usize {
        match self {
            Target::Yaw { .. } | Target::YawMagnitudeSinCos { .. } | Target::Turn { .. } => 2,
            _ => 1,
        }
    }

    /// This target as `encoding` writes it: a (sin, cos) yaw becomes [`Target::YawDegrees`]
    /// under [`YawEncoding::Degrees`]; every other target stays as it is.
    pub fn encoded(self, encoding: YawEncoding) -> Target {
        match (self, encoding) {
            (Target::Yaw { period_deg }, YawEncoding::Degrees) => Target::YawDegrees { period_deg },
            _ => self,
        }
    }

    /// This target as `encoding` writes an M3 class's |yaw|: [`Target::YawMagnitude`]
    /// becomes [`Target::YawMagnitudeSinCos`] under [`MagnitudeEncoding::SinCos`]; every other
    /// target stays as it is.
    pub fn with_magnitude(self, encoding: MagnitudeEncoding) -> Target {
        match (self, encoding) {
            (Target::YawMagnitude { period_deg }, MagnitudeEncoding::SinCos) => {
                Target::YawMagnitudeSinCos { period_deg }
            }
            _ => self,
        }
    }

    /// A one-shape set's target for `axis` whose training values run from `low` to `high`:
    /// a rotation spanning 180° or more turns ([`Target::Turn`]), any other coordinate is
    /// scaled ([`Target::Linear`]). `None` unless `low < high`, both finite: a constant
    /// coordinate teaches nothing.
    pub fn for_range(axis: PoseAxis, low: f64, high: f64) -> Option<Target> {
        if !(low.is_finite() && high.is_finite() && low < high) {
            return None;
        }
        Some(match axis.is_rotation() && high - low >= 180.0 {
            true => Target::Turn { axis },
            false => Target::Linear { axis, low, high },
        })
    }

    /// The period of its yaw, degrees; `None` for X, Y and a one-shape set's targets but a
    /// turn of Rz (360).
    pub fn yaw_period_deg(self) -> Option<f64> {
        match self {
            Target::X | Target::Y | Target::Linear { .. } => None,
            Target::Turn { axis } => (axis == PoseAxis::Rz).then_some(360.0),
            Target::Yaw { period_deg }
            | Target::YawMagnitude { period_deg }
            | Target::YawMagnitudeSinCos { period_deg }
            | Target::YawDegrees { period_deg } => Some(period_deg),
        }
    }

    /// The pose coordinate it learns.
    pub fn axis(self) -> PoseAxis {
        match self {
            Target::X => PoseAxis::X,
            Target::Y => PoseAxis::Y,
            Target::Linear { axis, .. } | Target::Turn { axis } => axis,
            // every other target is a form of yaw
            _ => PoseAxis::Rz,
        }
    }

    /// Every form a card may name this class target in: as it is, or as `--yaw-encoding` and
    /// `--magnitude-encoding` rewrite it ([`Target::encoded`], [`Target::with_magnitude`]).
    pub fn written_forms(self) -> [Target; 3] {
        [
            self,
            self.encoded(YawEncoding::Degrees),
            self.with_magnitude(MagnitudeEncoding::SinCos),
        ]
    }
}

/// How M1's and M2's regressors learn yaw (`train --yaw-encoding`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum YawEncoding {
    /// (sin, cos) of its phase: no wrap-around to alias (the shipped sets).
    #[default]
    SinCos,
    /// Degrees, wrapped into the period ([`Target::YawDegrees`]): the paper's target, whose
    /// wrap-around M3's split by yaw sign avoids. For the aliasing comparison only.
    Degrees,
}

impl std::str::FromStr for YawEncoding {
    type Err = String;

    /// `sin-cos` or `degrees` (the command line's spelling).
    fn from_str(text: &str) -> Result<Self, String> {
        match text {
            "sin-cos" => Ok(Self::SinCos),
            "degrees" => Ok(Self::Degrees),
            other => Err(format!(
                "unknown yaw encoding '{other}': use sin-cos or degrees"
            )),
        }
    }
}

/// How M3's signed classes learn |yaw| (`train --magnitude-encoding`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum MagnitudeEncoding {
    /// One output, |yaw| scaled to [−1, 1] ([`Target::YawMagnitude`]; the shipped M3).
    #[default]
    Number,
    /// (sin, cos) of its phase ([`Target::YawMagnitudeSinCos`]): the resolution and the share
    /// of the loss that M1's and M2's (sin, cos) yaw has.
    SinCos,
}

impl std::str::FromStr for MagnitudeEncoding {
    type Err = String;

    /// `number` or `sin-cos` (the command line's spelling).
    fn from_str(text: &str) -> Result<Self, String> {
        match text {
            "number" => Ok(Self::Number),
            "sin-cos" => Ok(Self::SinCos),
            other => Err(format!(
                "unknown magnitude encoding '{other}': use number or sin-cos"
            )),
        }
    }
}

/// Wraps an angle (degrees) into [−period/2, period/2).
pub fn wrap(angle_deg: f64, period_deg: f64) -> f64 {
    tacpalm_core::wrap_deg(angle_deg, period_deg)
}

/// The smallest difference between two angles of the given period, degrees (≥ 0).
pub fn angle_error(a_deg: f64, b_deg: f64, period_deg: f64) -> f64 {
    wrap(a_deg - b_deg, period_deg).abs()
}

/// The network targets of `sample` for `class`: linear targets scaled to [−1, 1], periodic yaw
/// as its [`Target`] says ((sin, cos), |yaw| or degrees, each within [−1, 1]). `None` if the
/// sample lacks a coordinate the class needs.
pub fn encode(class: &Class, sample: &Sample) -> Option<Vec<f32>> {
    encode_targets(class.targets, sample)
}

/// [`encode`] for a chosen subset of a class's targets.
pub fn encode_targets(targets: &[Target], sample: &Sample) -> Option<Vec<f32>> {
    encode_for_sign(targets, None, sample)
}

/// [`encode_targets`] as the regressor of the class with `yaw_sign` sees it: a frame of its
/// own sign has the target |yaw|, one of the other sign (`train --sign-margin`) the
/// continuation of |yaw| past the class's range ([`continued_magnitude_deg`]). `None`: |yaw|.
pub fn encode_for_sign(
    targets: &[Target],
    yaw_sign: Option<i8>,
    sample: &Sample,
) -> Option<Vec<f32>> {
    let mut out = Vec::new();
    for t in targets {
        match *t {
            Target::X => out.push((sample.get(PoseAxis::X)? / FIELD_MM) as f32),
            Target::Y => out.push((sample.get(PoseAxis::Y)? / FIELD_MM) as f32),
            Target::Yaw { period_deg } => {
                let phase = (sample.get(PoseAxis::Rz)? * 360.0 / period_deg).to_radians();
                out.push(phase.sin() as f32);
                out.push(phase.cos() as f32);
            }
            Target::YawMagnitude { period_deg } => {
                let m = magnitude_target_deg(sample, period_deg, yaw_sign)?;
                out.push((2.0 * m / (period_deg / 2.0) - 1.0) as f32);
            }
            Target::YawMagnitudeSinCos { period_deg } => {
                let m = magnitude_target_deg(sample, period_deg, yaw_sign)?;
                let phase = (m * 360.0 / period_deg).to_radians();
                out.push(phase.sin() as f32);
                out.push(phase.cos() as f32);
            }
            Target::YawDegrees { period_deg } => {
                let yaw = wrap(sample.get(PoseAxis::Rz)?, period_deg);
                out.push((yaw / (period_deg / 2.0)) as f32);
            }
            Target::Linear { axis, low, high } => {
                let v = sample.get(axis)?;
                out.push((2.0 * (v - low) / (high - low) - 1.0) as f32);
            }
            Target::Turn { axis } => {
                let (sin, cos) = sample.get(axis)?.to_radians().sin_cos();
                out.push(sin as f32);
                out.push(cos as f32);
            }
        }
    }
    Some(out)
}

/// The |yaw| target of `sample` for the class of `yaw_sign` ([`continued_magnitude_deg`]; its
/// own |yaw| without a sign), degrees; `None` without a yaw.
fn magnitude_target_deg(sample: &Sample, period_deg: f64, yaw_sign: Option<i8>) -> Option<f64> {
    let yaw = sample.get(PoseAxis::Rz)?;
    Some(match yaw_sign {
        Some(sign) => continued_magnitude_deg(yaw, period_deg, sign),
        None => wrap(yaw, period_deg).abs(),
    })
}

/// The |yaw| a class of sign `sign` regresses, continued past its range [0, period/2]: |yaw|
/// for a yaw of that sign; for one of the other sign, −|yaw| near 0 and period − |yaw|
/// near ±period/2 (where the two signs meet again), whichever is nearer the range — so the
/// target runs on smoothly across both ends of the range. Degrees.
pub fn continued_magnitude_deg(yaw_deg: f64, period_deg: f64, sign: i8) -> f64 {
    let w = wrap(yaw_deg, period_deg);
    let own = if sign < 0 { -w } else { w };
    if own >= 0.0 {
        w.abs()
    } else if own > -period_deg / 4.0 {
        own
    } else {
        own + period_deg
    }
}

/// `sample` (of `shape`, of the yaw sign other than `sign`) as the regressor of the class with
/// `sign` sees it past the end of its range where the two signs meet again at ±period/2
/// ([`continued_magnitude_deg`] above the half period): its yaw read half a period further,
/// which negates X and Y where they lie in the shape's axis frame
/// ([`Shape::xy_in_axis_frame`]). Any other sample is returned as it is.
pub fn continued_sample(shape: Shape, sample: &Sample, sign: i8) -> Sample {
    let mut out = sample.clone();
    let (Some(period), Some(yaw)) = (shape.yaw_period_deg(), sample.get(PoseAxis::Rz)) else {
        return out;
    };
    if shape.xy_in_axis_frame() && continued_magnitude_deg(yaw, period, sign) > period / 2.0 {
        for axis in [PoseAxis::X, PoseAxis::Y] {
            out.pose[axis as usize] = out.pose[axis as usize].map(|v| -v);
        }
    }
    out
}

/// A decoded pose estimate (palm frame); `None` for what the class does not estimate.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Estimate {
    /// X, mm.
    pub x_mm: Option<f64>,
    /// Y, mm.
    pub y_mm: Option<f64>,
    /// Yaw, degrees, wrapped into the class's period.
    pub yaw_deg: Option<f64>,
    /// Depth Z, mm (one-shape sets only).
    pub z_mm: Option<f64>,
    /// Rotation about x, degrees (one-shape sets only).
    pub rx_deg: Option<f64>,
    /// Rotation about y, degrees (one-shape sets only).
    pub ry_deg: Option<f64>,
}

impl Estimate {
    /// The estimate of `axis` (mm or degrees), if made.
    pub fn get(&self, axis: PoseAxis) -> Option<f64> {
        match axis {
            PoseAxis::X => self.x_mm,
            PoseAxis::Y => self.y_mm,
            PoseAxis::Z => self.z_mm,
            PoseAxis::Rx => self.rx_deg,
            PoseAxis::Ry => self.ry_deg,
            PoseAxis::Rz => self.yaw_deg,
        }
    }

    fn slot(&mut self, axis: PoseAxis) -> &mut Option<f64> {
        match axis {
            PoseAxis::X => &mut self.x_mm,
            PoseAxis::Y => &mut self.y_mm,
            PoseAxis::Z => &mut self.z_mm,
            PoseAxis::Rx => &mut self.rx_deg,
            PoseAxis::Ry => &mut self.ry_deg,
            PoseAxis::Rz => &mut self.yaw_deg,
        }
    }
}

/// Turns a regressor's outputs for `class` back into a pose estimate.
pub fn decode(class: &Class, outputs: &[f32]) -> Estimate {
    decode_targets(class.targets, class.yaw_sign, outputs)
}

/// [`decode`] for a chosen subset of a class's targets and its yaw sign.
pub fn decode_targets(targets: &[Target], yaw_sign: Option<i8>, outputs: &[f32]) -> Estimate {
    let mut e = Estimate::default();
    let mut i = 0;
    let at = |k: usize| f64::from(outputs.get(k).copied().unwrap_or(0.0));
    for t in targets {
        match *t {
            Target::X => e.x_mm = Some(at(i) * FIELD_MM),
            Target::Y => e.y_mm = Some(at(i) * FIELD_MM),
            Target::Yaw { period_deg } => {
                let phase = at(i).atan2(at(i + 1)).to_degrees();
                e.yaw_deg = Some(wrap(phase * period_deg / 360.0, period_deg));
            }
            Target::YawMagnitude { period_deg } => {
                let half = period_deg / 2.0;
                let m = ((at(i) + 1.0) / 2.0 * half).clamp(0.0, half);
                let sign = f64::from(yaw_sign.unwrap_or(1));
                e.yaw_deg = Some(wrap(sign * m, period_deg));
            }
            Target::YawMagnitudeSinCos { period_deg } => {
                // The phase runs over [0°, 180°] for |yaw| in its range; a phase below 0° lies
                // past the range's near end if above −90°, past its far end otherwise.
                let phase = at(i).atan2(at(i + 1)).to_degrees();
                let phase = if phase < -90.0 { phase + 360.0 } else { phase };
                let half = period_deg / 2.0;
                let m = (phase * period_deg / 360.0).clamp(0.0, half);
                let sign = f64::from(yaw_sign.unwrap_or(1));
                e.yaw_deg = Some(wrap(sign * m, period_deg));
            }
            Target::YawDegrees { period_deg } => {
                let half = period_deg / 2.0;
                e.yaw_deg = Some(wrap(at(i).clamp(-1.0, 1.0) * half, period_deg));
            }
            Target::Linear { axis, low, high } => {
                *e.slot(axis) = Some(low + (at(i) + 1.0) / 2.0 * (high - low));
            }
            Target::Turn { axis } => {
                *e.slot(axis) = Some(wrap(at(i).atan2(at(i + 1)).to_degrees(), 360.0));
            }
        }
        i += t.width();
    }
    e
}

#[cfg(test)]
mod tests {
    use super::*;

    fn yawed(yaw: f64) -> Sample {
        Sample {
            image: "x.png".into(),
            label: String::new(),
            pose: [Some(1.0), None, Some(3.0), None, None, Some(yaw)],
        }
    }

    #[test]
    fn a_sin_cos_magnitude_decodes_to_the_signed_yaw_it_encoded() {
        for (period, sign, yaw) in [
            (360.0, 1, 0.0),
            (360.0, 1, 37.5),
            (360.0, 1, 179.0),
            (360.0, -1, -120.0),
            (180.0, 1, 89.0),
            (180.0, -1, -10.0),
        ] {
            let t = [Target::YawMagnitude { period_deg: period }
                .with_magnitude(MagnitudeEncoding::SinCos)];
            let out = encode_for_sign(&t, None, &yawed(yaw)).unwrap();
            assert_eq!(out.len(), 2);
            let back = decode_targets(&t, Some(sign), &out).yaw_deg.unwrap();
            assert!(
                angle_error(back, yaw, period) < 1e-4,
                "{period} {yaw} → {back}"
            );
        }
    }

    #[test]
    fn a_one_shape_target_decodes_to_what_it_encoded_in_physical_units() {
        let sample = Sample {
            image: "x.png".into(),
            label: String::new(),
            pose: [None, Some(-4.5), Some(3.25), Some(7.0), None, Some(-170.0)],
        };
        let targets: Vec<Target> = [
            (PoseAxis::Y, -6.0, 6.0),
            (PoseAxis::Z, 3.0, 5.0),
            (PoseAxis::Rx, -15.0, 15.0),
            (PoseAxis::Rz, -179.5, 179.9),
        ]
        .iter()
        .map(|&(axis, low, high)| Target::for_range(axis, low, high).unwrap())
        .collect();
        assert_eq!(targets[3], Target::Turn { axis: PoseAxis::Rz });
        assert!(matches!(
            targets[1],
            Target::Linear {
                axis: PoseAxis::Z,
                ..
            }
        ));
        let out = encode_targets(&targets, &sample).unwrap();
        assert_eq!(out.len(), 5);
        assert!(out.iter().all(|v| (-1.0..=1.0).contains(v)), "{out:?}");
        let e = decode_targets(&targets, None, &out);
        for (got, want) in [
            (e.y_mm, -4.5),
            (e.z_mm, 3.25),
            (e.rx_deg, 7.0),
            (e.yaw_deg, -170.0),
        ] {
            assert!((got.unwrap() - want).abs() < 1e-4, "{e:?}");
        }
        assert_eq!((e.x_mm, e.ry_deg), (None, None));
        // A tilt of ±45° stays linear; a position never turns; nothing constant is a target.
        let narrow = Target::for_range(PoseAxis::Rz, -45.0, 45.0).unwrap();
        assert!(matches!(narrow, Target::Linear { .. }) && narrow.width() == 1);
        let wide_x = Target::for_range(PoseAxis::X, -200.0, 200.0).unwrap();
        assert!(matches!(wide_x, Target::Linear { .. }));
        assert_eq!(Target::for_range(PoseAxis::Z, 3.0, 3.0), None);
        assert_eq!(Target::for_range(PoseAxis::Z, f64::NAN, 3.0), None);
    }

    #[test]
    fn a_sin_cos_magnitude_past_its_range_clamps_to_the_nearer_end() {
        let t = [Target::YawMagnitudeSinCos { period_deg: 360.0 }];
        // The other sign's frames within the margin: continued to −5° and 185°.
        let near = encode_for_sign(&t, Some(1), &yawed(-5.0)).unwrap();
        let far = encode_for_sign(&t, Some(1), &yawed(-175.0)).unwrap();
        assert_eq!(decode_targets(&t, Some(1), &near).yaw_deg, Some(0.0));
        let end = decode_targets(&t, Some(1), &far).yaw_deg.unwrap();
        assert!(angle_error(end, 180.0, 360.0) < 1e-9, "{end}");
    }

    #[test]
    fn only_the_magnitude_changes_with_its_encoding() {
        let mag = Target::YawMagnitude { period_deg: 180.0 };
        assert_eq!(mag.with_magnitude(MagnitudeEncoding::Number), mag);
        assert_eq!(
            Target::X.with_magnitude(MagnitudeEncoding::SinCos),
            Target::X
        );
        let yaw = Target::Yaw { period_deg: 180.0 };
        assert_eq!(yaw.with_magnitude(MagnitudeEncoding::SinCos), yaw);
        assert_eq!(
            mag.with_magnitude(MagnitudeEncoding::SinCos)
                .yaw_period_deg(),
            Some(180.0)
        );
        assert_eq!("sin-cos".parse(), Ok(MagnitudeEncoding::SinCos));
        assert!(
            mag.written_forms()
                .contains(&Target::YawMagnitudeSinCos { period_deg: 180.0 })
        );
        assert!(
            yaw.written_forms()
                .contains(&Target::YawDegrees { period_deg: 180.0 })
        );
        assert_eq!(Target::Y.axis(), PoseAxis::Y);
        assert_eq!(
            Target::YawMagnitudeSinCos { period_deg: 360.0 }.axis(),
            PoseAxis::Rz
        );
        assert!("radians".parse::<MagnitudeEncoding>().is_err());
    }
}
