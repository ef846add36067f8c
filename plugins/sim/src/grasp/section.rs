//! Where a closing finger meets an object: the object's horizontal section at the fingertip's
//! depth, the first point of it on the finger's closing line, and the surface normal there.
//! Everything in the object's body frame (u, v horizontal, heights from the top, mm).

use crate::objects::{ELLIPSOID_ASPECT, Family, LONG_AXIS_MM, ObjectSpec};

/// The object's horizontal cross-section at some depth below its top.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Section {
    /// An ellipse centred on the body origin, semi-axes along u and v, mm (a disc when equal).
    Ellipse {
        /// Semi-axis along u, mm.
        a: f64,
        /// Semi-axis along v, mm.
        b: f64,
    },
    /// A rectangle centred on the body origin, half-sizes along u and v, mm.
    Rect {
        /// Half-size along u, mm.
        hu: f64,
        /// Half-size along v, mm.
        hv: f64,
    },
}

/// A finger's contact with a section: how far out along the finger's line it lies and the
/// surface's outward normal there.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SectionHit {
    /// Position along the line (mm from the line's origin, positive towards the finger).
    pub along_mm: f64,
    /// The contact point, body frame, mm.
    pub point: [f64; 2],
    /// Outward horizontal surface normal there, body frame (unit).
    pub normal: [f64; 2],
    /// Elevation of the 3-D surface normal above the horizontal, degrees: positive above the
    /// object's widest section (a squeeze there pushes the object down), negative below it
    /// (a squeeze there lifts it into the palm).
    pub elevation_deg: f64,
}

/// The section of `spec` at `depth_mm` below its top; `None` above the top or below the
/// bottom.
pub fn section_at(spec: &ObjectSpec, depth_mm: f64) -> Option<Section> {
    let h = spec.height_mm();
    if !(depth_mm > 0.0 && depth_mm < h) {
        return None;
    }
    let half_long = LONG_AXIS_MM / 2.0;
    let s = spec.size_mm;
    // A round profile of radius r whose centre lies r below the top: the half-width at depth.
    let chord = |r: f64| (r * r - (r - depth_mm).min(r).powi(2)).max(0.0).sqrt();
    Some(match spec.family {
        Family::Hemisphere => {
            // The centre of the dome is on the table, R below the top.
            let r = chord(s / 2.0);
            Section::Ellipse { a: r, b: r }
        }
        Family::LateralCylinder => Section::Rect {
            hu: half_long,
            hv: chord(s / 2.0),
        },
        Family::Ellipsoid => {
            let a = s / 2.0;
            let b = a * ELLIPSOID_ASPECT;
            let k = chord(b) / b;
            Section::Ellipse { a: a * k, b: b * k }
        }
        Family::CurvedEdge => Section::Ellipse {
            a: s / 2.0,
            b: s / 2.0,
        },
        Family::Cuboid => Section::Rect {
            hu: s / 2.0,
            hv: half_long,
        },
    })
}

/// Depth below the top of the object's widest section, mm: where a closing finger is blocked
/// (a finger reaching deeper wraps under it). Straight sides are equally wide at every depth:
/// infinity.
pub fn widest_depth_mm(spec: &ObjectSpec) -> f64 {
    let s = spec.size_mm;
    match spec.family {
        Family::Hemisphere => spec.height_mm(),
        Family::LateralCylinder => s / 2.0,
        Family::Ellipsoid => s / 2.0 * ELLIPSOID_ASPECT,
        Family::CurvedEdge | Family::Cuboid => f64::INFINITY,
    }
}

/// Elevation of the surface normal of `spec` at body point `point` on its section at
/// `depth_mm`, degrees (see [`SectionHit::elevation_deg`]).
pub fn normal_elevation_deg(spec: &ObjectSpec, point: [f64; 2], depth_mm: f64) -> f64 {
    let s = spec.size_mm;
    let [u, v] = point;
    match spec.family {
        Family::Hemisphere => {
            let r = s / 2.0;
            ((r - depth_mm) / r).clamp(-1.0, 1.0).asin().to_degrees()
        }
        Family::LateralCylinder => {
            // On the round side (not the flat end faces).
            if u.abs() < LONG_AXIS_MM / 2.0 - 1e-9 {
                let r = s / 2.0;
                ((r - depth_mm) / r).clamp(-1.0, 1.0).asin().to_degrees()
            } else {
                0.0
            }
        }
        Family::Ellipsoid => {
            let a = s / 2.0;
            let b = a * ELLIPSOID_ASPECT;
            let z = b - depth_mm;
            (z / (b * b))
                .atan2((u / (a * a)).hypot(v / (b * b)))
                .to_degrees()
        }
        Family::CurvedEdge | Family::Cuboid => 0.0,
    }
}

impl Section {
    /// The outermost point of the section on the line `origin + λ·dir` (body frame, `dir`
    /// a unit vector): the point a finger moving along −`dir` from far out meets first.
    /// `None` when the line misses the section.
    pub fn first_hit(&self, origin: [f64; 2], dir: [f64; 2]) -> Option<(f64, [f64; 2], [f64; 2])> {
        let [ou, ov] = origin;
        let [wu, wv] = dir;
        match *self {
            Section::Ellipse { a, b } => {
                if !(a > 0.0 && b > 0.0) {
                    return None;
                }
                let qa = (wu / a).powi(2) + (wv / b).powi(2);
                let qb = 2.0 * (ou * wu / (a * a) + ov * wv / (b * b));
                let qc = (ou / a).powi(2) + (ov / b).powi(2) - 1.0;
                let disc = qb * qb - 4.0 * qa * qc;
                if disc < 0.0 {
                    return None;
                }
                let along = (-qb + disc.sqrt()) / (2.0 * qa);
                let p = [ou + along * wu, ov + along * wv];
                let n = unit([p[0] / (a * a), p[1] / (b * b)]);
                Some((along, p, n))
            }
            Section::Rect { hu, hv } => {
                // Slab method: the λ range inside each pair of faces.
                let mut hi = (f64::INFINITY, [0.0, 0.0]);
                let mut lo = f64::NEG_INFINITY;
                for (o, w, h, axis) in [(ou, wu, hu, [1.0, 0.0]), (ov, wv, hv, [0.0, 1.0])] {
                    if w.abs() < 1e-12 {
                        if o.abs() > h {
                            return None;
                        }
                        continue;
                    }
                    let (t1, t2) = ((-h - o) / w, (h - o) / w);
                    let (near, far) = (t1.min(t2), t1.max(t2));
                    lo = lo.max(near);
                    if far < hi.0 {
                        // Leaving through the face whose normal points along +dir's side.
                        let sign = if w > 0.0 { 1.0 } else { -1.0 };
                        hi = (far, [axis[0] * sign, axis[1] * sign]);
                    }
                }
                if lo > hi.0 || !hi.0.is_finite() {
                    return None;
                }
                let p = [ou + hi.0 * wu, ov + hi.0 * wv];
                Some((hi.0, p, hi.1))
            }
        }
    }
}

fn unit(v: [f64; 2]) -> [f64; 2] {
    let n = v[0].hypot(v[1]);
    if n > 0.0 {
        [v[0] / n, v[1] / n]
    } else {
        [1.0, 0.0]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec(family: Family, size: f64) -> ObjectSpec {
        ObjectSpec::new(family, size).unwrap()
    }

    #[test]
    fn sections_follow_the_profiles() {
        let hemi = spec(Family::Hemisphere, 50.0);
        // 25 mm dome, 15 mm down: the section radius is sqrt(25² − 10²).
        let Some(Section::Ellipse { a, b }) = section_at(&hemi, 15.0) else {
            panic!()
        };
        assert!((a - 525f64.sqrt()).abs() < 1e-9 && a == b);
        assert!(section_at(&hemi, 26.0).is_none() && section_at(&hemi, -1.0).is_none());
        let cyl = spec(Family::LateralCylinder, 40.0);
        assert_eq!(
            section_at(&cyl, 20.0),
            Some(Section::Rect { hu: 50.0, hv: 20.0 })
        );
        // Below the axis of a lying cylinder the normal points down: a squeeze lifts it.
        assert!(normal_elevation_deg(&cyl, [0.0, 19.0], 25.0) < 0.0);
        assert!(normal_elevation_deg(&cyl, [0.0, 19.0], 15.0) > 0.0);
        assert_eq!(
            normal_elevation_deg(&spec(Family::Cuboid, 60.0), [30.0, 0.0], 20.0),
            0.0
        );
    }

    #[test]
    fn first_hit_on_disc_and_box() {
        let disc = Section::Ellipse { a: 20.0, b: 20.0 };
        // A line through the centre meets the disc at its radius, normal along the line.
        let (along, _, n) = disc.first_hit([0.0, 0.0], [0.0, 1.0]).unwrap();
        assert!((along - 20.0).abs() < 1e-9 && (n[1] - 1.0).abs() < 1e-9);
        // Offset by 12 mm across: the chord's end, normal tilted by asin(12/20).
        let (along, _, n) = disc.first_hit([12.0, 0.0], [0.0, 1.0]).unwrap();
        assert!((along - 16.0).abs() < 1e-9);
        assert!((n[0] - 0.6).abs() < 1e-9);
        assert!(disc.first_hit([25.0, 0.0], [0.0, 1.0]).is_none());
        let rect = Section::Rect { hu: 30.0, hv: 50.0 };
        let (along, _, n) = rect.first_hit([5.0, 0.0], [1.0, 0.0]).unwrap();
        assert!((along - 25.0).abs() < 1e-9 && n == [1.0, 0.0]);
        let (along, _, n) = rect.first_hit([0.0, 0.0], [-1.0, 0.0]).unwrap();
        assert!((along - 30.0).abs() < 1e-9 && n == [-1.0, 0.0]);
    }
}
