//! The object families of the paper, their top-surface geometry and the pose ranges of its
//! Table 1. Geometry is in the object's *body frame*: origin at the centre of its footprint
//! on the top surface, u along its long axis (or the edge normal), v across, heights in mm
//! relative to the highest point of the top (so every height is ≤ 0).

use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// Radius of the rounding on the edges of edged objects, mm. 3D-printed edges are not
/// knife-sharp; the rounding also keeps the contact field continuous in the edge position.
pub const EDGE_FILLET_MM: f64 = 1.0;
/// Length of lateral cylinders and cuboids along their axis, mm (longer than the 40 mm palm).
pub const LONG_AXIS_MM: f64 = 100.0;
/// Height of cuboids, mm.
pub const CUBOID_HEIGHT_MM: f64 = 40.0;
/// Minor-to-major axis ratio of the egg-like ellipsoids (a chicken egg is about 0.75).
pub const ELLIPSOID_ASPECT: f64 = 0.75;
/// Effective density of the 3D-printed objects, g/cm³ (PLA at roughly 25 % infill with walls).
pub const PRINT_DENSITY_G_CM3: f64 = 0.35;

/// A family of shapes; a family plus a size makes an object.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Family {
    /// Hemisphere, dome up; size = diameter.
    Hemisphere,
    /// Cylinder lying on its side (axis along u); size = diameter.
    LateralCylinder,
    /// Egg-like ellipsoid lying on its side (long axis along u); size = long-axis length.
    Ellipsoid,
    /// Upright cylinder, touched near the rim of its flat top; size = diameter.
    CurvedEdge,
    /// Box with a flat top and straight edges (long axis along v); size = width along u.
    Cuboid,
}

impl Family {
    /// Every family, in the paper's order.
    pub const ALL: [Family; 5] = [
        Family::Hemisphere,
        Family::LateralCylinder,
        Family::Ellipsoid,
        Family::CurvedEdge,
        Family::Cuboid,
    ];

    /// The name used on the command line and in object names (`hemisphere`, `curved-edge`, …).
    pub fn name(self) -> &'static str {
        match self {
            Family::Hemisphere => "hemisphere",
            Family::LateralCylinder => "lateral-cylinder",
            Family::Ellipsoid => "ellipsoid",
            Family::CurvedEdge => "curved-edge",
            Family::Cuboid => "cuboid",
        }
    }

    /// Parses a family name; the error lists the valid ones.
    pub fn from_name(name: &str) -> Result<Family, ObjectError> {
        Family::ALL
            .into_iter()
            .find(|f| f.name().eq_ignore_ascii_case(name))
            .ok_or_else(|| ObjectError::UnknownFamily {
                name: name.to_string(),
                valid: Family::ALL.map(Family::name).join(", "),
            })
    }

    /// True for the families whose top has an edge (curved edge, cuboid).
    pub fn is_edged(self) -> bool {
        matches!(self, Family::CurvedEdge | Family::Cuboid)
    }

    /// The Table 1 ranges from which a relative pose is drawn for data and trials. A "—" in
    /// the table (a coordinate the shape does not define) is held at 0.
    pub fn pose_ranges(self) -> PoseRanges {
        const FIELD: (f64, f64) = (-12.0, 12.0);
        const HELD: (f64, f64) = (0.0, 0.0);
        match self {
            Family::Hemisphere => PoseRanges {
                x: FIELD,
                y: FIELD,
                yaw: HELD,
            },
            Family::LateralCylinder => PoseRanges {
                x: HELD,
                y: FIELD,
                yaw: (-90.0, 90.0),
            },
            Family::Ellipsoid => PoseRanges {
                x: FIELD,
                y: FIELD,
                yaw: (-90.0, 90.0),
            },
            Family::CurvedEdge | Family::Cuboid => PoseRanges {
                x: FIELD,
                y: HELD,
                yaw: (-180.0, 180.0),
            },
        }
    }
}

/// Ranges of the relative pose of an object's feature in the palm frame: mm, mm, degrees.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PoseRanges {
    /// X range, mm.
    pub x: (f64, f64),
    /// Y range, mm.
    pub y: (f64, f64),
    /// Yaw range, degrees.
    pub yaw: (f64, f64),
}

/// Whether an object is used for training/calibration or held out for testing.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Split {
    /// Used for calibration and training.
    Train,
    /// Held out: only for evaluation and experiments.
    Test,
}

/// One object: a family and a size.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObjectSpec {
    /// The shape family.
    pub family: Family,
    /// The family's size parameter, mm (see [`Family`]).
    pub size_mm: f64,
}

/// Largest object size, mm: half a metre, five times the paper's largest object and more than
/// the MG400 (reach 440 mm) could place under the palm.
pub const MAX_SIZE_MM: f64 = 500.0;

impl ObjectSpec {
    /// An object of `family` and `size_mm`; sizes must be finite, above 2 mm (twice the edge
    /// rounding) and at most [`MAX_SIZE_MM`].
    pub fn new(family: Family, size_mm: f64) -> Result<Self, ObjectError> {
        if !(size_mm.is_finite() && size_mm > 2.0 * EDGE_FILLET_MM && size_mm <= MAX_SIZE_MM) {
            return Err(ObjectError::BadSize { size_mm });
        }
        Ok(Self { family, size_mm })
    }

    /// Parses `family-size` (as [`ObjectSpec::name`] writes it), e.g. `curved-edge-60`.
    pub fn from_name(name: &str) -> Result<Self, ObjectError> {
        let bad = || ObjectError::BadName {
            name: name.to_string(),
        };
        let (family, size) = name.rsplit_once('-').ok_or_else(bad)?;
        let size_mm = size.parse::<f64>().map_err(|_| bad())?;
        Self::new(Family::from_name(family)?, size_mm)
    }

    /// `family-size`, e.g. `hemisphere-45`.
    pub fn name(&self) -> String {
        format!("{}-{}", self.family.name(), self.size_mm)
    }

    /// Height of the top above the table, mm.
    pub fn height_mm(&self) -> f64 {
        let s = self.size_mm;
        match self.family {
            Family::Hemisphere => s / 2.0,
            Family::LateralCylinder => s,
            Family::Ellipsoid => s * ELLIPSOID_ASPECT,
            Family::CurvedEdge => s,
            Family::Cuboid => CUBOID_HEIGHT_MM,
        }
    }

    /// Volume, mm³.
    pub fn volume_mm3(&self) -> f64 {
        let s = self.size_mm;
        match self.family {
            Family::Hemisphere => 2.0 / 3.0 * PI * (s / 2.0).powi(3),
            Family::LateralCylinder => PI * (s / 2.0).powi(2) * LONG_AXIS_MM,
            Family::Ellipsoid => {
                let a = s / 2.0;
                let b = a * ELLIPSOID_ASPECT;
                4.0 / 3.0 * PI * a * b * b
            }
            Family::CurvedEdge => PI * (s / 2.0).powi(2) * s,
            Family::Cuboid => s * LONG_AXIS_MM * CUBOID_HEIGHT_MM,
        }
    }

    /// Mass of the printed object, g (volume × [`PRINT_DENSITY_G_CM3`]).
    pub fn mass_g(&self) -> f64 {
        self.volume_mm3() / 1000.0 * PRINT_DENSITY_G_CM3
    }

    /// Height of the top surface at body-frame point (u, v), mm relative to the top's highest
    /// point, so never above 0 (the indentation field relies on it); `None` where the top does
    /// not reach (off the object).
    pub fn surface_height(&self, u: f64, v: f64) -> Option<f64> {
        let s = self.size_mm;
        match self.family {
            Family::Hemisphere => cap(s / 2.0, s / 2.0, u * u + v * v),
            Family::LateralCylinder => {
                if u.abs() > LONG_AXIS_MM / 2.0 {
                    return None;
                }
                cap(s / 2.0, s / 2.0, v * v)
            }
            Family::Ellipsoid => {
                let a = s / 2.0;
                let b = a * ELLIPSOID_ASPECT;
                let q = (u / a).powi(2) + (v / b).powi(2);
                (q < 1.0).then(|| b * (1.0 - q).sqrt() - b)
            }
            Family::CurvedEdge => fillet(s / 2.0 - (u * u + v * v).sqrt()),
            Family::Cuboid => {
                let inside_u = s / 2.0 - u.abs();
                let inside_v = LONG_AXIS_MM / 2.0 - v.abs();
                fillet(inside_u.min(inside_v))
            }
        }
    }

    /// Where the body frame lies, in the palm frame, when the object's feature has the
    /// relative pose `feature` (palm frame). For the hemisphere and the ellipsoid the feature
    /// is the top centre (same as the body); for the lateral cylinder its X and Y are the
    /// body's position along and across its axis (axes turned by the yaw: the paper's
    /// protocol, which moves the palm in the object's frame), so Y is the axis's signed
    /// distance from the palm centre; for edged tops it is the point of the edge nearest the
    /// palm centre, its x axis the outward edge normal.
    pub fn body_from_feature(&self, feature: Pose2) -> Pose2 {
        // A lying cylinder's and an edge's feature are (X, Y) in axes turned by the yaw. The
        // cylinder's X runs along its axis and Y across it (the paper's protocol moves the
        // palm in the object's frame), the body at (X, Y). An edge's X is the signed distance
        // to the edge along its outward normal (yaw) and Y the position along the edge; the
        // body centre lies half the size behind the edge.
        let behind_mm = match self.family {
            Family::LateralCylinder => 0.0,
            family if family.is_edged() => self.size_mm / 2.0,
            _ => return feature,
        };
        let (s, c) = feature.yaw_deg.to_radians().sin_cos();
        let along_x = feature.x - behind_mm;
        Pose2 {
            x: along_x * c - feature.y * s,
            y: along_x * s + feature.y * c,
            yaw_deg: feature.yaw_deg,
        }
    }

    /// The feature's relative pose (palm frame) given where the body lies in the palm frame,
    /// with the family's symmetries folded in (yaw in [−90, 90]° for yawed curved tops, 0 for
    /// the hemisphere; for the lateral cylinder X and Y along and across its axis, see
    /// [`Self::body_from_feature`]; for edged tops X is the signed distance from the palm
    /// centre to the nearest edge, positive when the palm centre is over the object, yaw the
    /// direction of the edge's outward normal in [−180, 180)°, and Y = 0).
    pub fn feature_from_body(&self, body: Pose2) -> Pose2 {
        let half = self.size_mm / 2.0;
        match self.family {
            Family::Hemisphere => Pose2 {
                yaw_deg: 0.0,
                ..body
            },
            Family::Ellipsoid => Pose2 {
                yaw_deg: wrap_half_turn(body.yaw_deg),
                ..body
            },
            Family::LateralCylinder => {
                // The axis's own frame: X along it, Y its signed distance from the palm
                // centre across it (defined at every yaw, unlike the body's palm-frame y).
                let yaw = wrap_half_turn(body.yaw_deg);
                let (s, c) = yaw.to_radians().sin_cos();
                Pose2 {
                    x: body.x * c + body.y * s,
                    y: -body.x * s + body.y * c,
                    yaw_deg: yaw,
                }
            }
            Family::CurvedEdge => {
                // The outward normal points from the cylinder's axis towards the palm centre.
                let d = body.x.hypot(body.y);
                let yaw = if d > 1e-9 {
                    (-body.y).atan2(-body.x).to_degrees()
                } else {
                    body.yaw_deg
                };
                Pose2 {
                    x: half - d,
                    y: 0.0,
                    yaw_deg: wrap_full_turn(yaw),
                }
            }
            Family::Cuboid => {
                // The palm centre's u coordinate in the body frame picks the nearer long edge.
                let (s, c) = body.yaw_deg.to_radians().sin_cos();
                let pu = -(body.x * c + body.y * s);
                let normal_yaw = if pu >= 0.0 {
                    body.yaw_deg
                } else {
                    body.yaw_deg + 180.0
                };
                Pose2 {
                    x: half - pu.abs(),
                    y: 0.0,
                    yaw_deg: wrap_full_turn(normal_yaw),
                }
            }
        }
    }
}

/// Height of a spherical/cylindrical cap of radius `r` (reaching `reach` from the axis) at
/// squared distance `d2` from its axis.
fn cap(r: f64, reach: f64, d2: f64) -> Option<f64> {
    (d2 < reach * reach).then(|| (r * r - d2).max(0.0).sqrt() - r)
}

/// Height of a flat top with a rounded edge, `inside` mm in from the edge (negative: off).
fn fillet(inside: f64) -> Option<f64> {
    if inside < 0.0 {
        return None;
    }
    if inside >= EDGE_FILLET_MM {
        return Some(0.0);
    }
    let k = EDGE_FILLET_MM - inside;
    Some((EDGE_FILLET_MM * EDGE_FILLET_MM - k * k).sqrt() - EDGE_FILLET_MM)
}

/// A planar pose: position (mm) and yaw (degrees).
#[derive(Debug, Default, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Pose2 {
    /// mm.
    pub x: f64,
    /// mm.
    pub y: f64,
    /// degrees.
    pub yaw_deg: f64,
}

/// Wraps an angle to [−180, 180) degrees.
pub fn wrap_full_turn(deg: f64) -> f64 {
    tacpalm_core::wrap_deg(deg, 360.0)
}

/// Wraps an angle to [−90, 90) degrees (axes that look the same after half a turn).
pub fn wrap_half_turn(deg: f64) -> f64 {
    tacpalm_core::wrap_deg(deg, 180.0)
}

/// An object of a set, with its role.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SetEntry {
    /// The shape family.
    pub family: Family,
    /// Its size, mm.
    pub size_mm: f64,
    /// Train or test.
    pub split: Split,
}

/// A list of objects, as read from an objects RON file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObjectSet {
    /// The objects.
    pub objects: Vec<SetEntry>,
}

impl ObjectSet {
    /// The paper's set: five sizes per curved family and per curved edge, three for training
    /// bracketing the two held out; cuboids (straight edges) for training only.
    pub fn paper() -> Self {
        use Family::*;
        use Split::*;
        let table: [(Family, &[f64], &[f64]); 5] = [
            (Hemisphere, &[40.0, 50.0, 60.0], &[45.0, 55.0]),
            (LateralCylinder, &[30.0, 40.0, 50.0], &[35.0, 45.0]),
            (Ellipsoid, &[60.0, 80.0, 100.0], &[70.0, 90.0]),
            (CurvedEdge, &[50.0, 70.0, 90.0], &[60.0, 80.0]),
            (Cuboid, &[40.0, 60.0, 80.0], &[]),
        ];
        let mut objects = Vec::new();
        for (family, train, test) in table {
            for (sizes, split) in [(train, Train), (test, Test)] {
                objects.extend(sizes.iter().map(|&size_mm| SetEntry {
                    family,
                    size_mm,
                    split,
                }));
            }
        }
        Self { objects }
    }

    /// Checks every entry's size.
    pub fn validate(&self) -> Result<(), ObjectError> {
        for o in &self.objects {
            ObjectSpec::new(o.family, o.size_mm)?;
        }
        Ok(())
    }

    /// The objects of one split.
    pub fn split(&self, split: Split) -> Vec<ObjectSpec> {
        self.objects
            .iter()
            .filter(|o| o.split == split)
            .map(|o| ObjectSpec {
                family: o.family,
                size_mm: o.size_mm,
            })
            .collect()
    }
}

/// What can go wrong with object names and files.
#[derive(Debug, thiserror::Error)]
pub enum ObjectError {
    /// The family name is not one we know.
    #[error("unknown object '{name}'; valid objects are: {valid}")]
    UnknownFamily {
        /// What was given.
        name: String,
        /// The valid names, comma-separated.
        valid: String,
    },
    /// Not of the form `family-size`.
    #[error("'{name}' is not an object name: write family-size in mm, e.g. ellipsoid-70")]
    BadName {
        /// What was given.
        name: String,
    },
    /// A size that is not a finite number between the edge rounding and [`MAX_SIZE_MM`].
    #[error("object size {size_mm} mm is not valid; give a size above 2 mm and at most 500 mm")]
    BadSize {
        /// What was given, mm.
        size_mm: f64,
    },
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip() {
        let spec = ObjectSpec::new(Family::CurvedEdge, 60.0).unwrap();
        assert_eq!(ObjectSpec::from_name(&spec.name()).unwrap(), spec);
        assert!(
            ObjectSpec::from_name("egg-70")
                .unwrap_err()
                .to_string()
                .contains("valid objects")
        );
        assert!(
            ObjectSpec::from_name("ellipsoid")
                .unwrap_err()
                .to_string()
                .contains("family-size")
        );
    }

    fn obj(f: Family, s: f64) -> ObjectSpec {
        ObjectSpec::new(f, s).unwrap()
    }

    #[test]
    fn tops_peak_at_zero_and_fall_away() {
        for f in Family::ALL {
            let o = obj(f, 50.0);
            assert_eq!(o.surface_height(0.0, 0.0), Some(0.0), "{f:?}");
            let h = o.surface_height(10.0, 10.0).unwrap();
            assert!(h <= 0.0);
            // nowhere above the peak, on a 0.5 mm grid across and beyond the object
            for k in 0..(161 * 161) {
                let (u, v) = ((k % 161) as f64 * 0.5 - 40.0, (k / 161) as f64 * 0.5 - 40.0);
                assert!(
                    o.surface_height(u, v).is_none_or(|h| h <= 0.0),
                    "{f:?} at {u}, {v}"
                );
            }
        }
        let sphere = obj(Family::Hemisphere, 50.0);
        assert!(sphere.surface_height(26.0, 0.0).is_none());
        assert!((sphere.surface_height(15.0, 0.0).unwrap() - (20.0 - 25.0)).abs() < 1e-9);
    }

    #[test]
    fn edges_are_rounded_then_drop() {
        let c = obj(Family::Cuboid, 40.0);
        assert_eq!(c.surface_height(18.0, 0.0), Some(0.0));
        let near = c.surface_height(19.9, 0.0).unwrap();
        assert!(near < 0.0 && near > -EDGE_FILLET_MM);
        assert!(c.surface_height(20.1, 0.0).is_none());
    }

    #[test]
    fn feature_and_body_round_trip() {
        for f in Family::ALL {
            let o = obj(f, 60.0);
            let r = f.pose_ranges();
            for (x, yaw) in [(5.0, 30.0), (-7.0, -60.0), (11.0, 80.0)] {
                let y = if r.y.1 > r.y.0 { -3.0 } else { 0.0 };
                let want = Pose2 { x, y, yaw_deg: yaw };
                let got = o.feature_from_body(o.body_from_feature(want));
                assert!((got.x - want.x).abs() < 1e-9, "{f:?} {got:?}");
                if f != Family::Hemisphere {
                    assert!((got.yaw_deg - want.yaw_deg).abs() < 1e-9, "{f:?} {got:?}");
                }
                if !f.is_edged() {
                    assert!((got.y - want.y).abs() < 1e-9);
                }
            }
        }
    }

    #[test]
    fn paper_set_holds_out_the_papers_test_sizes() {
        let set = ObjectSet::paper();
        let test: Vec<String> = set.split(Split::Test).iter().map(|o| o.name()).collect();
        assert_eq!(
            test,
            [
                "hemisphere-45",
                "hemisphere-55",
                "lateral-cylinder-35",
                "lateral-cylinder-45",
                "ellipsoid-70",
                "ellipsoid-90",
                "curved-edge-60",
                "curved-edge-80"
            ]
        );
        assert_eq!(set.split(Split::Train).len(), 15);
        for o in set.split(Split::Train) {
            assert!(o.mass_g() > 5.0);
        }
    }

    #[test]
    fn unknown_family_lists_the_valid_ones() {
        let e = Family::from_name("banana").unwrap_err().to_string();
        assert!(e.contains("banana") && e.contains("hemisphere") && e.contains("cuboid"));
        assert_eq!(
            Family::from_name("Curved-Edge").unwrap(),
            Family::CurvedEdge
        );
    }
}
