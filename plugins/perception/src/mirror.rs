//! Mirrored estimates: the skin's pins are laid out symmetrically about the palm's x and y
//! axes, so a frame mirrored about either axis (or turned half a turn) is the frame of the
//! mirrored contact. Estimating the pose from the frame and its three mirror images, mapping
//! each estimate back and averaging them cancels much of a regressor's error that is not
//! itself symmetric (measured in `results/table2.md`). Plain functions on frames and
//! estimates; [`crate::PoseModel::estimate_batch_mirrored`] runs them.
//!
//! Only for a skin whose pin layout and camera are symmetric about both palm axes, as the
//! synthetic TacTip's are; check a real one's before turning it on.

use candle_core::Tensor;

use crate::dataset::{PoseAxis, Sample};
use crate::model_sets::{Estimate, wrap};

/// One of the four symmetries of the palm frame: the frame as it is, mirrored across the
/// palm's y axis (x → −x: image columns reversed), across its x axis (y → −y: rows
/// reversed), or both (half a turn).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mirror {
    /// The frame as it is.
    None,
    /// x → −x.
    X,
    /// y → −y.
    Y,
    /// x → −x and y → −y: half a turn about the palm centre.
    Both,
}

impl Mirror {
    /// All four, the identity first.
    pub const ALL: [Mirror; 4] = [Mirror::None, Mirror::X, Mirror::Y, Mirror::Both];

    /// The mirror images of a batch of frames `[n, 1, rows, columns]` (image columns along
    /// the palm's x axis, rows along its y).
    pub fn frames(self, frames: &Tensor) -> candle_core::Result<Tensor> {
        let reversed = |dim: usize| -> candle_core::Result<Tensor> {
            let len = frames.dim(dim)?;
            let order: Vec<u32> = (0..len as u32).rev().collect();
            Tensor::from_vec(order, len, frames.device())
        };
        match self {
            Mirror::None => Ok(frames.clone()),
            Mirror::X => frames.index_select(&reversed(3)?, 3),
            Mirror::Y => frames.index_select(&reversed(2)?, 2),
            Mirror::Both => frames
                .index_select(&reversed(3)?, 3)?
                .index_select(&reversed(2)?, 2),
        }
    }

    /// Which of a point's palm coordinates (x, y) the mirror negates.
    fn negates(self) -> (bool, bool) {
        match self {
            Mirror::None => (false, false),
            Mirror::X => (true, false),
            Mirror::Y => (false, true),
            Mirror::Both => (true, true),
        }
    }

    /// A direction at `yaw_deg` (palm frame, degrees from its x axis) after the mirror.
    pub fn yaw_deg(self, yaw_deg: f64) -> f64 {
        match self {
            Mirror::None => yaw_deg,
            Mirror::X => 180.0 - yaw_deg,
            Mirror::Y => -yaw_deg,
            Mirror::Both => yaw_deg + 180.0,
        }
    }

    /// The estimate made on the mirrored frame, mapped back to the frame as it is (the
    /// mirrors are their own inverses). A curved top's centre (x, y, mm) mirrors with the
    /// frame; an edge's signed distance from the palm centre does not change; depth is kept;
    /// tilts (Rx, Ry) are not mapped and are dropped for any mirror but [`Mirror::None`].
    pub fn unmirror(self, estimate: Estimate, edge: bool, period_deg: f64) -> Estimate {
        let flip = |v: Option<f64>, negate: bool| v.map(|v| if negate { -v } else { v });
        let (negate_x, negate_y) = self.negates();
        let tilt = |v: Option<f64>| v.filter(|_| self == Mirror::None);
        Estimate {
            x_mm: flip(estimate.x_mm, negate_x && !edge),
            y_mm: flip(estimate.y_mm, negate_y && !edge),
            yaw_deg: estimate
                .yaw_deg
                .map(|yaw| wrap(self.yaw_deg(yaw), period_deg)),
            z_mm: estimate.z_mm,
            rx_deg: tilt(estimate.rx_deg),
            ry_deg: tilt(estimate.ry_deg),
        }
    }
}

/// A dataset sample as its frame's mirror image would be labelled (for mirror augmentation in
/// training): a curved top's centre (x, y, mm) mirrors with the frame, an edge's distance
/// does not, the yaw (Rz, degrees) is mapped by [`Mirror::yaw_deg`] and depth is kept.
/// Rx and Ry are dropped (not mapped: training with mirrors refuses them as targets).
pub fn mirrored_sample(mirror: Mirror, sample: &Sample, edge: bool) -> Sample {
    let mut m = sample.clone();
    let (negate_x, negate_y) = mirror.negates();
    let pose = &mut m.pose;
    for (axis, negate) in [(PoseAxis::X, negate_x), (PoseAxis::Y, negate_y)] {
        if negate && !edge {
            pose[axis as usize] = pose[axis as usize].map(|v| -v);
        }
    }
    pose[PoseAxis::Rz as usize] = pose[PoseAxis::Rz as usize].map(|yaw| mirror.yaw_deg(yaw));
    if mirror != Mirror::None {
        pose[PoseAxis::Rx as usize] = None;
        pose[PoseAxis::Ry as usize] = None;
    }
    m
}

/// The mean of estimates of one frame: x, y, depth and tilts arithmetically, yaw on the circle
/// of its period. A coordinate missing from any estimate is missing from the mean.
pub fn mean(estimates: &[Estimate], period_deg: f64) -> Estimate {
    let n = estimates.len() as f64;
    let all = |f: fn(&Estimate) -> Option<f64>| -> Option<Vec<f64>> {
        estimates.iter().map(f).collect::<Option<Vec<f64>>>()
    };
    let arithmetic = |v: Vec<f64>| v.iter().sum::<f64>() / n;
    let circular = |v: Vec<f64>| {
        let to_rad = std::f64::consts::TAU / period_deg;
        let (s, c) = v.iter().fold((0.0, 0.0), |(s, c), a| {
            let (sa, ca) = (a * to_rad).sin_cos();
            (s + sa, c + ca)
        });
        wrap(s.atan2(c) / to_rad, period_deg)
    };
    Estimate {
        x_mm: all(|e| e.x_mm).map(arithmetic),
        y_mm: all(|e| e.y_mm).map(arithmetic),
        yaw_deg: all(|e| e.yaw_deg).map(circular),
        z_mm: all(|e| e.z_mm).map(arithmetic),
        rx_deg: all(|e| e.rx_deg).map(arithmetic),
        ry_deg: all(|e| e.ry_deg).map(arithmetic),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn est(x: f64, y: f64, yaw: f64) -> Estimate {
        Estimate {
            x_mm: Some(x),
            y_mm: Some(y),
            yaw_deg: Some(yaw),
            ..Estimate::default()
        }
    }

    #[test]
    fn mirroring_twice_is_the_identity_and_the_frames_follow_the_axes() {
        // One 3×4 frame (rows × columns) with a bright pixel at row 2, column 3.
        let mut pixels = vec![0f32; 12];
        pixels[2 * 4 + 3] = 1.0;
        let frame = Tensor::from_vec(pixels, (1, 1, 3, 4), &candle_core::Device::Cpu).unwrap();
        let bright = |t: &Tensor| {
            let v = t.flatten_all().unwrap().to_vec1::<f32>().unwrap();
            let i = v.iter().position(|&p| p == 1.0).unwrap();
            (i / 4, i % 4)
        };
        for m in Mirror::ALL {
            let twice = m.frames(&m.frames(&frame).unwrap()).unwrap();
            assert_eq!(bright(&twice), (2, 3), "{m:?}");
            for yaw in [-170.0, -30.0, 0.0, 45.0, 120.0] {
                let back = m.yaw_deg(m.yaw_deg(yaw));
                assert!(wrap(back - yaw, 360.0).abs() < 1e-9, "{m:?} {yaw}");
            }
        }
        assert_eq!(bright(&Mirror::X.frames(&frame).unwrap()), (2, 0));
        assert_eq!(bright(&Mirror::Y.frames(&frame).unwrap()), (0, 3));
        assert_eq!(bright(&Mirror::Both.frames(&frame).unwrap()), (0, 0));
    }

    #[test]
    fn a_mirrored_estimate_maps_back_to_the_frames_pose() {
        // A curved top at (3, −2) mm, long axis at 30°: mirrored across the palm's y axis it
        // lies at (−3, −2) with its axis at 150° ≡ −30° (period 180).
        let seen = est(-3.0, -2.0, -30.0);
        let back = Mirror::X.unmirror(seen, false, 180.0);
        assert_eq!((back.x_mm, back.y_mm), (Some(3.0), Some(-2.0)));
        assert!((back.yaw_deg.unwrap() - 30.0).abs() < 1e-9);
        // An edge 5 mm away with its normal at 30°: across the x axis its normal is at −30°,
        // the distance the same.
        let back = Mirror::Y.unmirror(est(5.0, 0.0, -30.0), true, 360.0);
        assert_eq!(back.x_mm, Some(5.0));
        assert!((back.yaw_deg.unwrap() - 30.0).abs() < 1e-9);
        // Half a turn: normal at 30° seen at 210° ≡ −150°.
        let back = Mirror::Both.unmirror(est(5.0, 0.0, -150.0), true, 360.0);
        assert!((back.yaw_deg.unwrap() - 30.0).abs() < 1e-9);
    }

    #[test]
    fn a_mirrored_sample_is_labelled_as_its_estimate_maps_back() {
        let sample = Sample {
            image: "image_1.png".into(),
            label: "ellipsoid-70".into(),
            pose: [
                Some(3.0),
                Some(-2.0),
                Some(3.1),
                Some(1.0),
                Some(2.0),
                Some(30.0),
            ],
        };
        for m in Mirror::ALL {
            for (edge, period) in [(false, 180.0), (true, 360.0)] {
                let seen = mirrored_sample(m, &sample, edge);
                let get = |a: PoseAxis| seen.get(a);
                assert_eq!(get(PoseAxis::Z), Some(3.1));
                // What a perfect regressor says of the mirrored frame maps back to the pose.
                let back = m.unmirror(
                    Estimate {
                        x_mm: get(PoseAxis::X),
                        y_mm: get(PoseAxis::Y),
                        yaw_deg: get(PoseAxis::Rz),
                        ..Estimate::default()
                    },
                    edge,
                    period,
                );
                assert_eq!((back.x_mm, back.y_mm), (Some(3.0), Some(-2.0)), "{m:?}");
                let yaw = back.yaw_deg.unwrap();
                assert!(wrap(yaw - 30.0, period).abs() < 1e-9, "{m:?} {yaw}");
            }
        }
        assert_eq!(
            mirrored_sample(Mirror::None, &sample, false).pose,
            sample.pose
        );
        assert_eq!(
            mirrored_sample(Mirror::X, &sample, false).get(PoseAxis::Rx),
            None
        );
    }

    #[test]
    fn the_mean_of_yaws_is_taken_on_the_circle() {
        let m = mean(&[est(1.0, 0.0, 89.0), est(3.0, 2.0, -89.0)], 180.0);
        assert_eq!((m.x_mm, m.y_mm), (Some(2.0), Some(1.0)));
        let yaw = m.yaw_deg.unwrap();
        assert!(wrap(yaw - 90.0, 180.0).abs() < 1e-9, "{yaw}");
        let partial = mean(
            &[
                est(1.0, 0.0, 0.0),
                Estimate {
                    x_mm: None,
                    ..est(0.0, 0.0, 0.0)
                },
            ],
            180.0,
        );
        assert_eq!(partial.x_mm, None);
    }
}
