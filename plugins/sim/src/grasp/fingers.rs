//! The soft fingers as springs about a pressure-dependent free position, and the forces they
//! put on an object (palm frame, mm, N, kPa).

use serde::{Deserialize, Serialize};

use super::section::{normal_elevation_deg, section_at, widest_depth_mm};
use crate::check::{self, BadSetting};
use crate::objects::{ObjectSpec, Pose2};

/// The fingers' mechanics, as written in a scene file (`world: Sim((fingers: (…)))`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FingerModel {
    /// Distance of the finger roots from the palm axis, mm; in (0, 500].
    pub root_radius_mm: f64,
    /// How far an unloaded fingertip closes towards the palm axis per kPa, mm/kPa; in
    /// (0, 100].
    pub closing_mm_per_kpa: f64,
    /// Force per mm a finger is held back from its free position, N/mm; in (0, 100].
    pub stiffness_n_per_mm: f64,
    /// Depth of the closed fingertip below the skin's apex, mm: a finger is blocked where the
    /// object is widest above this depth and wraps down to it; in (0, 500].
    pub tip_depth_mm: f64,
    /// Friction coefficient of the textured silicone on the object; in [0, 10].
    pub friction: f64,
    /// Torsional friction radius of a fingertip's contact patch, mm; in [0, 100].
    pub patch_radius_mm: f64,
}

impl Default for FingerModel {
    fn default() -> Self {
        Self {
            root_radius_mm: 45.0,
            closing_mm_per_kpa: 1.0,
            stiffness_n_per_mm: 0.06,
            tip_depth_mm: 30.0,
            friction: 0.8,
            patch_radius_mm: 5.0,
        }
    }
}

impl FingerModel {
    /// Checks every parameter is finite and within the range on its field; the error names
    /// the field (`friction`).
    pub fn validate(&self) -> Result<(), BadSetting> {
        check::above("root_radius_mm", self.root_radius_mm, 0.0, 500.0, "mm")?;
        check::above(
            "closing_mm_per_kpa",
            self.closing_mm_per_kpa,
            0.0,
            100.0,
            "mm/kPa",
        )?;
        check::above(
            "stiffness_n_per_mm",
            self.stiffness_n_per_mm,
            0.0,
            100.0,
            "N/mm",
        )?;
        check::above("tip_depth_mm", self.tip_depth_mm, 0.0, 500.0, "mm")?;
        check::closed("friction", self.friction, 0.0, 10.0, "")?;
        check::closed("patch_radius_mm", self.patch_radius_mm, 0.0, 100.0, "mm")
    }

    /// Where an unloaded fingertip at `pressure_kpa` would be, mm from the palm axis (it
    /// stops at the axis).
    pub fn free_radius_mm(&self, pressure_kpa: f64) -> f64 {
        (self.root_radius_mm - self.closing_mm_per_kpa * pressure_kpa.max(0.0)).max(0.0)
    }

    /// The force of a finger at `pressure_kpa` held at `radius_mm` from the palm axis, N.
    pub fn force_n(&self, pressure_kpa: f64, radius_mm: f64) -> f64 {
        self.stiffness_n_per_mm * (radius_mm - self.free_radius_mm(pressure_kpa)).max(0.0)
    }
}

/// One finger's contact with the object, palm frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FingerContact {
    /// Normal force on the object, N.
    pub normal_n: f64,
    /// Horizontal force on the object (normal and friction), N.
    pub force: [f64; 2],
    /// Contact point, palm frame, mm.
    pub point: [f64; 2],
    /// Elevation of the surface normal there, degrees (see `SectionHit`).
    pub elevation_deg: f64,
}

/// What the fingers do to an object whose body frame lies at `body` (palm frame) when the
/// fingertips are `depth_mm` below its top.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Squeeze {
    /// The contacts of fingers that touch the object's side.
    pub contacts: Vec<FingerContact>,
    /// Fingers that landed on the object's top: it is wider than the finger roots there.
    pub on_top: usize,
}

impl Squeeze {
    /// Net horizontal force on the object, N (palm frame).
    pub fn net_force(&self) -> [f64; 2] {
        self.contacts.iter().fold([0.0, 0.0], |acc, c| {
            [acc[0] + c.force[0], acc[1] + c.force[1]]
        })
    }

    /// Net torque about the body origin `centre` (palm frame), N·mm, counter-clockwise.
    pub fn net_torque(&self, centre: [f64; 2]) -> f64 {
        self.contacts
            .iter()
            .map(|c| {
                let r = [c.point[0] - centre[0], c.point[1] - centre[1]];
                r[0] * c.force[1] - r[1] * c.force[0]
            })
            .sum()
    }

    /// Upward force of the squeeze on the object, N (negative: pushes it down).
    pub fn lift_n(&self) -> f64 {
        -self
            .contacts
            .iter()
            .map(|c| c.normal_n * c.elevation_deg.to_radians().sin())
            .sum::<f64>()
    }

    /// Sum of the normal forces, N.
    pub fn total_normal_n(&self) -> f64 {
        self.contacts.iter().map(|c| c.normal_n).sum()
    }

    /// Contacts that push (normal force above a millinewton).
    pub fn pushing(&self) -> impl Iterator<Item = &FingerContact> {
        self.contacts.iter().filter(|c| c.normal_n > 1e-3)
    }
}

/// The squeeze of fingers in slots `slots_deg` (palm frame) at chamber pressures
/// `pressures_kpa` on `spec` lying at `body` (palm frame), the fingertips `tip_mm` below its
/// top: each finger is blocked where the object is widest above its tip, and the surface
/// normal at its tip sets how much of its force lifts or pushes down.
pub fn squeeze(
    model: &FingerModel,
    spec: &ObjectSpec,
    body: Pose2,
    slots_deg: &[f64],
    pressures_kpa: &[f64],
    tip_mm: f64,
) -> Squeeze {
    let mut out = Squeeze::default();
    let blocked_mm = tip_mm.min(widest_depth_mm(spec) - 1e-6);
    let Some(section) = section_at(spec, blocked_mm) else {
        return out;
    };
    let (bs, bc) = body.yaw_deg.to_radians().sin_cos();
    let to_body = |p: [f64; 2]| [bc * p[0] + bs * p[1], -bs * p[0] + bc * p[1]];
    let to_palm = |p: [f64; 2]| [bc * p[0] - bs * p[1], bs * p[0] + bc * p[1]];
    let origin = to_body([-body.x, -body.y]);
    for (&slot, &pressure) in slots_deg.iter().zip(pressures_kpa) {
        let (s, c) = slot.to_radians().sin_cos();
        let u = [c, s];
        let Some((along, point_b, normal_b)) = section.first_hit(origin, to_body(u)) else {
            continue;
        };
        if along >= model.root_radius_mm
            && lands_on_top(model, spec, origin, to_body(u), blocked_mm)
        {
            out.on_top += 1;
            continue;
        }
        let push = model.force_n(pressure, along);
        let n = to_palm(normal_b);
        let cos_b = (u[0] * n[0] + u[1] * n[1]).clamp(-1.0, 1.0);
        let elevation_deg = normal_elevation_deg(spec, point_b, tip_mm);
        let normal_n = push * cos_b.max(0.0);
        // The finger pushes along −u; what the surface does not take as normal force it takes
        // as friction, up to the friction cone, along the tangent the finger would slide.
        let tangent = [-u[0] + cos_b * n[0], -u[1] + cos_b * n[1]];
        let t_len = tangent[0].hypot(tangent[1]);
        let friction = (push * t_len).min(model.friction * normal_n);
        let horizontal = normal_n * elevation_deg.to_radians().cos();
        let mut force = [-n[0] * horizontal, -n[1] * horizontal];
        if t_len > 1e-12 {
            force[0] += tangent[0] / t_len * friction;
            force[1] += tangent[1] / t_len * friction;
        }
        let p = to_palm(point_b);
        out.contacts.push(FingerContact {
            normal_n,
            force,
            point: [p[0] + body.x, p[1] + body.y],
            elevation_deg,
        });
    }
    out
}

/// Whether a finger whose root lies over the object (the section along its line reaches
/// past the root at the depth it is blocked) lands on the object's top: its tip comes down at
/// the root radius and meets the object where the section first reaches that far. It stays on
/// top where the surface there is no steeper than the friction angle, `atan(friction)`, or is
/// the flat top itself; on a steeper round side it slides down outside and closes on the side
/// bent outwards. `origin` and `dir` are the finger's line in the body frame, `blocked_mm` the
/// depth below the top where it is blocked.
fn lands_on_top(
    model: &FingerModel,
    spec: &ObjectSpec,
    origin: [f64; 2],
    dir: [f64; 2],
    blocked_mm: f64,
) -> bool {
    let reach = |depth_mm: f64| {
        section_at(spec, depth_mm)
            .and_then(|s| s.first_hit(origin, dir))
            .filter(|&(along, _, _)| along >= model.root_radius_mm)
    };
    // Reached just below the top: the finger meets the top face or the crown.
    let (mut above, mut below) = (1e-3_f64, blocked_mm);
    if above >= below || reach(above).is_some() {
        return true;
    }
    let Some(mut hit) = reach(below) else {
        return true;
    };
    // The section widens with depth down to the widest one: bisect for where it reaches the
    // root radius.
    for _ in 0..40 {
        let mid = 0.5 * (above + below);
        match reach(mid) {
            Some(h) => {
                below = mid;
                hit = h;
            }
            None => above = mid,
        }
    }
    let steepest_deg = 90.0 - model.friction.atan().to_degrees();
    normal_elevation_deg(spec, hit.1, below) >= steepest_deg
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::objects::Family;

    fn centred() -> Pose2 {
        Pose2 {
            x: 0.0,
            y: 0.0,
            yaw_deg: 0.0,
        }
    }

    #[test]
    fn fingers_are_springs_about_their_pressure_dependent_free_position() {
        let m = FingerModel::default();
        assert_eq!(m.free_radius_mm(0.0), 45.0);
        assert_eq!(m.free_radius_mm(25.0), 20.0);
        assert_eq!(m.free_radius_mm(90.0), 0.0);
        assert!((m.force_n(25.0, 30.0) - 0.6).abs() < 1e-12);
        assert_eq!(m.force_n(10.0, 30.0), 0.0);
    }

    #[test]
    fn the_default_fingers_are_the_gripper_s_nominal_reach_model() {
        // The strategy chooses its pressure from the gripper crate's nominal model; the
        // world's default fingers are those figures, so a scene that changes one says so.
        let (m, nominal) = (
            FingerModel::default(),
            tacpalm_gripper::NominalReach::default(),
        );
        assert_eq!(m.root_radius_mm, nominal.root_radius_mm);
        assert_eq!(m.closing_mm_per_kpa, nominal.closing_mm_per_kpa);
    }

    #[test]
    fn a_centred_squeeze_balances_and_an_off_axis_sphere_is_pushed_sideways() {
        let m = FingerModel {
            friction: 0.3,
            ..FingerModel::default()
        };
        let spec = ObjectSpec::new(Family::Hemisphere, 50.0).unwrap();
        let slots = [90.0, 270.0];
        let s = squeeze(&m, &spec, centred(), &slots, &[30.0, 30.0], 20.0);
        assert_eq!(s.contacts.len(), 2);
        let f = s.net_force();
        assert!(f[0].abs() < 1e-9 && f[1].abs() < 1e-9, "{f:?}");
        // Off the closing axis by 15 mm (beyond the friction cone): pushed further off.
        let off = Pose2 {
            x: 15.0,
            ..centred()
        };
        let s = squeeze(&m, &spec, off, &slots, &[30.0, 30.0], 20.0);
        assert!(s.net_force()[0] > 0.1, "{:?}", s.net_force());
        // A dome squeezed above its base is pushed down, not lifted.
        assert!(s.lift_n() < 0.0);
    }

    #[test]
    fn a_box_wider_than_the_finger_roots_is_landed_on_not_gripped() {
        let m = FingerModel::default();
        let spec = ObjectSpec::new(Family::Cuboid, 60.0).unwrap();
        // Long axis (v) along the closing axis: the fingers meet the 100 mm length.
        let s = squeeze(&m, &spec, centred(), &[0.0, 180.0], &[30.0, 30.0], 20.0);
        assert_eq!(s.on_top, 0);
        let s = squeeze(&m, &spec, centred(), &[90.0, 270.0], &[30.0, 30.0], 20.0);
        assert_eq!((s.on_top, s.contacts.len()), (2, 0));
    }

    #[test]
    fn a_finger_over_a_steep_round_side_slides_down_it_and_one_over_a_crown_lands_on_top() {
        let m = FingerModel::default();
        // Three fingers (90°, 210°, 330°) on a 45 mm lying cylinder across the closing axis,
        // 0.3 mm towards the pair: the pair's roots lie just inside its widest line, over a
        // side steeper than the friction angle, so they slide down it and push.
        let cyl = ObjectSpec::new(Family::LateralCylinder, 45.0).unwrap();
        let off = Pose2 {
            y: -0.3,
            ..centred()
        };
        let slots = [90.0, 210.0, 330.0];
        let s = squeeze(&m, &cyl, off, &slots, &[30.0; 3], 30.0);
        assert_eq!((s.on_top, s.pushing().count()), (0, 3));
        // A 90 mm dome 30 mm off towards a finger: its root lies 15 mm from the dome's
        // centre, where the dome slopes at 19.5°, flatter than the friction angle (38.7°).
        let dome = ObjectSpec::new(Family::Hemisphere, 90.0).unwrap();
        let off = Pose2 {
            y: 30.0,
            ..centred()
        };
        let s = squeeze(&m, &dome, off, &[90.0, 270.0], &[30.0; 2], 30.0);
        assert_eq!((s.on_top, s.contacts.len()), (1, 1));
    }
}
