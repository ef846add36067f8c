//! The paper's model sets M1–M3 (§IV.C) as plain data: which classes a classifier
//! distinguishes, which pose targets each class's regressor learns, and how targets are
//! encoded for a network and decoded back (mm, degrees, palm frame).
//!
//! - **M1**, 2 classes: curved (X, Y, yaw ∈ [−90, 90)°) and edge (X, yaw ∈ [−180, 180)°).
//! - **M2**, 4 classes: sphere (X, Y), ellipsoid (X, Y, yaw), lateral cylinder (Y, yaw), edge
//!   (X, yaw).
//! - **M3**, 7 classes: sphere, and each yawed class split by the sign of yaw; the regressor
//!   learns |yaw| and the class gives the sign, against tactile aliasing at the range's ends.
//! - **Single**, no classifier: one network for a dataset of one shape (a real TacTip's
//!   published edge or surface set), learning the coordinates `train --targets` names, each
//!   with its training range (its card's `targets`).
//!
//! How targets are encoded for a network: [`crate::encoding`] (re-exported here).

pub use crate::encoding::{
    Estimate, MagnitudeEncoding, Target, YawEncoding, angle_error, continued_magnitude_deg,
    continued_sample, decode, decode_targets, encode, encode_for_sign, encode_targets, wrap,
};

/// Half-width of the perceptual field, mm: X, Y ∈ [−12, 12].
pub const FIELD_MM: f64 = 12.0;

/// The shape of a contacted top, as the classifier sees it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Shape {
    /// Hemisphere: X, Y defined, yaw not.
    Sphere,
    /// Egg-like ellipsoid: X, Y, yaw (period 180°).
    Ellipsoid,
    /// Cylinder lying on its side: Y and yaw (period 180°); X runs along the axis.
    LateralCylinder,
    /// An edge of a flat top (straight or curved): X (distance to the edge) and yaw (360°).
    Edge,
}

impl Shape {
    /// The shape of an object label such as `hemisphere-45` or `curved-edge-60`.
    pub fn from_label(label: &str) -> Option<Shape> {
        let l = label.to_ascii_lowercase();
        [
            ("hemisphere", Shape::Sphere),
            ("sphere", Shape::Sphere),
            ("ellipsoid", Shape::Ellipsoid),
            ("lateral-cylinder", Shape::LateralCylinder),
            ("curved-edge", Shape::Edge),
            ("cuboid", Shape::Edge),
            ("edge", Shape::Edge),
        ]
        .into_iter()
        .find(|(prefix, _)| l.starts_with(prefix))
        .map(|(_, s)| s)
    }

    /// The period of this shape's yaw, degrees (`None`: yaw undefined).
    pub fn yaw_period_deg(self) -> Option<f64> {
        match self {
            Shape::Sphere => None,
            Shape::Ellipsoid | Shape::LateralCylinder => Some(180.0),
            Shape::Edge => Some(360.0),
        }
    }

    /// Whether its X and Y lie in its long axis's frame (the lying cylinder's: along and
    /// across the axis), so that reading its yaw half a turn further negates them; the other
    /// shapes' X and Y are the palm frame's (an edge's X its distance).
    pub fn xy_in_axis_frame(self) -> bool {
        self == Shape::LateralCylinder
    }
}

/// A class of a model set: the shapes it holds, the yaw sign it stands for, its targets.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Class {
    /// Short name, e.g. `curved`, `edge+`.
    pub name: &'static str,
    /// Shapes that fall in this class.
    pub shapes: &'static [Shape],
    /// `Some(±1)` for classes split by the sign of yaw (M3).
    pub yaw_sign: Option<i8>,
    /// What its regressor learns.
    pub targets: &'static [Target],
}

impl Class {
    /// Whether it holds edges (its X is the distance to the edge, not a top's centre).
    pub fn is_edge(&self) -> bool {
        self.shapes.contains(&Shape::Edge)
    }

    /// The period of its yaw, degrees (360 where it has none: unused then).
    pub fn yaw_period_deg(&self) -> f64 {
        self.targets
            .iter()
            .find_map(|t| t.yaw_period_deg())
            .unwrap_or(360.0)
    }
}

const CURVED_SHAPES: &[Shape] = &[Shape::Sphere, Shape::Ellipsoid, Shape::LateralCylinder];
const YAW_180: Target = Target::Yaw { period_deg: 180.0 };
const YAW_360: Target = Target::Yaw { period_deg: 360.0 };
const MAG_180: Target = Target::YawMagnitude { period_deg: 180.0 };
const MAG_360: Target = Target::YawMagnitude { period_deg: 360.0 };

const M1: &[Class] = &[
    Class {
        name: "curved",
        shapes: CURVED_SHAPES,
        yaw_sign: None,
        targets: &[Target::X, Target::Y, YAW_180],
    },
    Class {
        name: "edge",
        shapes: &[Shape::Edge],
        yaw_sign: None,
        targets: &[Target::X, YAW_360],
    },
];
const M2: &[Class] = &[
    Class {
        name: "sphere",
        shapes: &[Shape::Sphere],
        yaw_sign: None,
        targets: &[Target::X, Target::Y],
    },
    Class {
        name: "ellipsoid",
        shapes: &[Shape::Ellipsoid],
        yaw_sign: None,
        targets: &[Target::X, Target::Y, YAW_180],
    },
    Class {
        name: "cylinder",
        shapes: &[Shape::LateralCylinder],
        yaw_sign: None,
        targets: &[Target::Y, YAW_180],
    },
    Class {
        name: "edge",
        shapes: &[Shape::Edge],
        yaw_sign: None,
        targets: &[Target::X, YAW_360],
    },
];
const M3: &[Class] = &[
    Class {
        name: "sphere",
        shapes: &[Shape::Sphere],
        yaw_sign: None,
        targets: &[Target::X, Target::Y],
    },
    Class {
        name: "ellipsoid+",
        shapes: &[Shape::Ellipsoid],
        yaw_sign: Some(1),
        targets: &[Target::X, Target::Y, MAG_180],
    },
    Class {
        name: "ellipsoid-",
        shapes: &[Shape::Ellipsoid],
        yaw_sign: Some(-1),
        targets: &[Target::X, Target::Y, MAG_180],
    },
    Class {
        name: "cylinder+",
        shapes: &[Shape::LateralCylinder],
        yaw_sign: Some(1),
        targets: &[Target::Y, MAG_180],
    },
    Class {
        name: "cylinder-",
        shapes: &[Shape::LateralCylinder],
        yaw_sign: Some(-1),
        targets: &[Target::Y, MAG_180],
    },
    Class {
        name: "edge+",
        shapes: &[Shape::Edge],
        yaw_sign: Some(1),
        targets: &[Target::X, MAG_360],
    },
    Class {
        name: "edge-",
        shapes: &[Shape::Edge],
        yaw_sign: Some(-1),
        targets: &[Target::X, MAG_360],
    },
];

/// The one class of [`ModelSet::Single`]: no shape to tell apart, its targets in its
/// network's card.
const SINGLE: &[Class] = &[Class {
    name: "pose",
    shapes: &[],
    yaw_sign: None,
    targets: &[],
}];

/// A model set of the paper, or one network for a dataset of one shape.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
pub enum ModelSet {
    /// 2 classes: curved, edge.
    M1,
    /// 4 classes: sphere, ellipsoid, lateral cylinder, edge.
    M2,
    /// 7 classes: M2's with the yawed ones split by yaw sign.
    M3,
    /// One class, `pose`, and no classifier: a dataset of one shape. Its network's targets
    /// (any of the six coordinates, with their training ranges) are in its card.
    Single,
}

impl ModelSet {
    /// The classes, in classifier output order.
    pub fn classes(self) -> &'static [Class] {
        match self {
            ModelSet::M1 => M1,
            ModelSet::M2 => M2,
            ModelSet::M3 => M3,
            ModelSet::Single => SINGLE,
        }
    }

    /// Whether a classifier picks the class (every set but [`ModelSet::Single`]).
    pub fn has_classifier(self) -> bool {
        self != ModelSet::Single
    }

    /// The class index of a frame of `shape` at yaw `yaw_deg` (palm frame).
    pub fn class_of(self, shape: Shape, yaw_deg: f64) -> usize {
        let sign = match shape.yaw_period_deg() {
            Some(period) if wrap(yaw_deg, period) < 0.0 => -1,
            _ => 1,
        };
        self.classes()
            .iter()
            .position(|c| c.shapes.contains(&shape) && c.yaw_sign.is_none_or(|s| s == sign))
            .unwrap_or(0)
    }

    /// For a classifier of the `finer` set's classes, the class of this set that each of its
    /// outputs falls in (e.g. M3's `ellipsoid+` and `ellipsoid-` → M2's `ellipsoid`). `None`
    /// unless every finer class lies inside exactly one class of this set and every class of
    /// this set receives at least one.
    pub fn merge_map(self, finer: ModelSet) -> Option<Vec<usize>> {
        let coarse = self.classes();
        let map = finer
            .classes()
            .iter()
            .map(|f| {
                let mut inside = coarse.iter().enumerate().filter(|(_, c)| {
                    f.shapes.iter().all(|s| c.shapes.contains(s))
                        && c.yaw_sign.is_none_or(|s| Some(s) == f.yaw_sign)
                });
                match (inside.next(), inside.next()) {
                    (Some((i, _)), None) => Some(i),
                    _ => None,
                }
            })
            .collect::<Option<Vec<usize>>>()?;
        (0..coarse.len()).all(|c| map.contains(&c)).then_some(map)
    }
}

/// The class (of `classes`) whose summed softmax probability is largest, for a classifier
/// whose output `i` counts towards class `merged_into[i]`; ties go to the lower class.
pub fn merged_class(logits: &[f32], merged_into: &[usize], classes: usize) -> usize {
    let top = logits.iter().copied().fold(f32::NEG_INFINITY, f32::max);
    let mut p = vec![0.0f64; classes];
    for (&l, &c) in logits.iter().zip(merged_into) {
        if let Some(slot) = p.get_mut(c) {
            *slot += f64::from(l - top).exp();
        }
    }
    p.iter()
        .enumerate()
        .fold((0, f64::NEG_INFINITY), |best, (i, &v)| {
            if v > best.1 { (i, v) } else { best }
        })
        .0
}

/// The paper's flat-top rule: an edge regressor that places the edge outside the perceptual
/// field (|X| > 12 mm) means no edge is under the palm — a flat top.
pub fn is_flat_top(edge_x_mm: f64) -> bool {
    edge_x_mm.abs() > FIELD_MM
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dataset::{PoseAxis, Sample};

    fn sample(x: f64, y: f64, yaw: f64) -> Sample {
        Sample {
            image: "x.png".into(),
            label: String::new(),
            pose: [Some(x), Some(y), Some(3.0), None, None, Some(yaw)],
        }
    }

    #[test]
    fn class_counts_match_the_paper() {
        assert_eq!(ModelSet::M1.classes().len(), 2);
        assert_eq!(ModelSet::M2.classes().len(), 4);
        assert_eq!(ModelSet::M3.classes().len(), 7);
    }

    #[test]
    fn finer_classes_merge_into_coarser_sets() {
        let names = |set: ModelSet, map: &[usize]| -> Vec<&str> {
            map.iter().map(|&c| set.classes()[c].name).collect()
        };
        let m3_to_m2 = ModelSet::M2.merge_map(ModelSet::M3).unwrap();
        let m3: Vec<&str> = ModelSet::M3.classes().iter().map(|c| c.name).collect();
        for (fine, coarse) in m3.iter().zip(names(ModelSet::M2, &m3_to_m2)) {
            assert!(fine.starts_with(coarse), "{fine} → {coarse}");
        }
        let m3_to_m1 = ModelSet::M1.merge_map(ModelSet::M3).unwrap();
        for (fine, coarse) in m3.iter().zip(names(ModelSet::M1, &m3_to_m1)) {
            assert_eq!(
                coarse == "edge",
                fine.starts_with("edge"),
                "{fine} → {coarse}"
            );
        }
        assert_eq!(ModelSet::M1.merge_map(ModelSet::M2), Some(vec![0, 0, 0, 1]));
        let identity: Vec<usize> = (0..7).collect();
        assert_eq!(ModelSet::M3.merge_map(ModelSet::M3), Some(identity));
        // A coarse class cannot be split back into finer ones.
        assert_eq!(ModelSet::M3.merge_map(ModelSet::M2), None);
        assert_eq!(ModelSet::M2.merge_map(ModelSet::M1), None);
    }

    #[test]
    fn merged_class_sums_the_probabilities_of_its_outputs() {
        // Output 0 alone is the most likely, but outputs 1 and 2 together are more likely.
        let logits = [1.0, 0.6, 0.6];
        assert_eq!(merged_class(&logits, &[0, 1, 1], 2), 1);
        assert_eq!(merged_class(&logits, &[0, 1, 2], 3), 0);
        assert_eq!(merged_class(&[1000.0, 999.0], &[1, 0], 2), 1, "no overflow");
    }

    #[test]
    fn labels_map_to_shapes_and_classes() {
        assert_eq!(Shape::from_label("hemisphere-45"), Some(Shape::Sphere));
        assert_eq!(Shape::from_label("cuboid-60"), Some(Shape::Edge));
        assert_eq!(Shape::from_label("curved-edge-80"), Some(Shape::Edge));
        assert_eq!(Shape::from_label("teapot"), None);
        let m3 = ModelSet::M3;
        assert_eq!(
            m3.classes()[m3.class_of(Shape::Ellipsoid, 30.0)].name,
            "ellipsoid+"
        );
        assert_eq!(
            m3.classes()[m3.class_of(Shape::Ellipsoid, -30.0)].name,
            "ellipsoid-"
        );
        assert_eq!(m3.classes()[m3.class_of(Shape::Edge, -170.0)].name, "edge-");
        assert_eq!(
            m3.classes()[m3.class_of(Shape::Sphere, -170.0)].name,
            "sphere"
        );
        assert_eq!(ModelSet::M1.class_of(Shape::LateralCylinder, 10.0), 0);
        assert_eq!(
            ModelSet::M2.classes()[ModelSet::M2.class_of(Shape::LateralCylinder, 10.0)].name,
            "cylinder"
        );
    }

    #[test]
    fn encode_then_decode_recovers_the_pose() {
        for set in [ModelSet::M1, ModelSet::M2, ModelSet::M3] {
            for (shape, x, y, yaw) in [
                (Shape::Ellipsoid, 4.0, -7.5, 63.0),
                (Shape::Ellipsoid, -1.0, 2.0, -88.0),
                (Shape::LateralCylinder, 0.0, 11.0, -20.0),
                (Shape::Edge, -9.0, 0.0, 170.0),
                (Shape::Edge, 3.0, 0.0, -45.0),
            ] {
                let class = &set.classes()[set.class_of(shape, yaw)];
                let out = encode(class, &sample(x, y, yaw)).unwrap();
                assert!(out.iter().all(|v| (-1.0..=1.0).contains(v)), "{out:?}");
                assert_eq!(
                    out.len(),
                    class.targets.iter().map(|t| t.width()).sum::<usize>()
                );
                let e = decode(class, &out);
                if let Some(ex) = e.x_mm {
                    assert!((ex - x).abs() < 1e-4, "{set:?} {shape:?} x {ex}");
                }
                if let Some(ey) = e.y_mm {
                    assert!((ey - y).abs() < 1e-4);
                }
                let period = shape.yaw_period_deg().unwrap();
                assert!(
                    angle_error(e.yaw_deg.unwrap(), yaw, period) < 1e-3,
                    "{set:?} {shape:?} {e:?}"
                );
            }
        }
    }

    #[test]
    fn a_signed_class_continues_its_magnitude_past_both_ends_of_its_range() {
        // Its own sign: |yaw|, the same bits as the unsigned encoding.
        assert_eq!(continued_magnitude_deg(30.0, 180.0, 1), 30.0);
        assert_eq!(continued_magnitude_deg(-30.0, 180.0, -1), 30.0);
        assert_eq!(continued_magnitude_deg(0.0, 180.0, -1), 0.0);
        // The other sign: below 0 near 0, past the half period near the wrap.
        assert_eq!(continued_magnitude_deg(-3.0, 180.0, 1), -3.0);
        assert_eq!(continued_magnitude_deg(3.0, 180.0, -1), -3.0);
        assert_eq!(continued_magnitude_deg(-88.0, 180.0, 1), 92.0);
        assert_eq!(continued_magnitude_deg(88.0, 180.0, -1), 92.0);
        assert_eq!(continued_magnitude_deg(-175.0, 360.0, 1), 185.0);
        let class = &ModelSet::M3.classes()[ModelSet::M3.class_of(Shape::Ellipsoid, 40.0)];
        let own = sample(1.0, 2.0, 40.0);
        assert_eq!(
            encode_for_sign(class.targets, class.yaw_sign, &own),
            encode(class, &own)
        );
        // Across the wrap a lying cylinder's axis-frame Y is read half a turn on: negated
        // (the same line at −89° and 91°); an ellipsoid's palm-frame Y is not.
        let near_wrap = sample(1.0, 2.0, -88.0);
        let y = |shape| continued_sample(shape, &near_wrap, 1).get(PoseAxis::Y);
        assert_eq!(
            (y(Shape::LateralCylinder), y(Shape::Ellipsoid)),
            (Some(-2.0), Some(2.0))
        );
        let near_zero = sample(1.0, 2.0, -3.0);
        assert_eq!(
            continued_sample(Shape::LateralCylinder, &near_zero, 1),
            near_zero
        );
        // Decoded by the class, a continued target clamps to the nearer end of its range.
        let past = encode_for_sign(class.targets, class.yaw_sign, &sample(1.0, 2.0, -85.0));
        let yaw = decode(class, &past.unwrap()).yaw_deg.unwrap();
        assert!(angle_error(yaw, 90.0, 180.0) < 1e-9, "{yaw}");
    }

    #[test]
    fn yaw_in_degrees_is_one_output_that_jumps_at_the_wrap() {
        let degrees = YAW_180.encoded(YawEncoding::Degrees);
        assert_eq!(degrees, Target::YawDegrees { period_deg: 180.0 });
        assert_eq!(Target::X.encoded(YawEncoding::Degrees), Target::X);
        assert_eq!(YAW_180.encoded(YawEncoding::SinCos), YAW_180);
        let targets = [Target::X, degrees];
        let near = |yaw| encode_targets(&targets, &sample(0.0, 0.0, yaw)).unwrap()[1];
        // 89° and −89° are 2° apart, their targets nearly the whole range apart.
        assert!((near(89.0) - near(-89.0) - 2.0 * 89.0 / 90.0).abs() < 1e-6);
        for yaw in [-90.0, -30.0, 0.0, 45.0, 89.5, 100.0] {
            let out = encode_targets(&targets, &sample(2.0, 0.0, yaw)).unwrap();
            let e = decode_targets(&targets, None, &out);
            assert!(
                angle_error(e.yaw_deg.unwrap(), yaw, 180.0) < 1e-4,
                "{yaw} {e:?}"
            );
        }
        // The mean of two targets either side of the wrap decodes far from both.
        let mean = (near(88.0) + near(-88.0)) / 2.0;
        let e = decode_targets(&targets, None, &[0.0, mean]);
        assert!(angle_error(e.yaw_deg.unwrap(), 90.0, 180.0) > 80.0);
    }

    #[test]
    fn angles_wrap_by_their_period() {
        assert_eq!(wrap(95.0, 180.0), -85.0);
        assert_eq!(wrap(-180.0, 360.0), -180.0);
        assert!((angle_error(89.0, -89.0, 180.0) - 2.0).abs() < 1e-12);
        assert!((angle_error(179.0, -179.0, 360.0) - 2.0).abs() < 1e-12);
        assert!(is_flat_top(12.5) && is_flat_top(-13.0) && !is_flat_top(11.9));
    }
}
