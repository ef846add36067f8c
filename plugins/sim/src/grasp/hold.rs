//! Quasi-static mechanics of a squeezed object: where the fingers push it while they close
//! (against the palm's and the table's friction), how it sinks in the grip when friction
//! cannot carry it, and whether it swings out about a two-finger grip's axis.

use serde::{Deserialize, Serialize};

use super::fingers::{FingerModel, Squeeze, squeeze};
use crate::check::{self, BadSetting};
use crate::objects::{Family, ObjectSpec, Pose2};

/// Standard gravity, m/s² (= N/kg).
pub const GRAVITY: f64 = 9.81;

/// The palm's and the table's side of the contact mechanics, as written in a scene file.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SupportModel {
    /// Force per mm of skin indentation, N/mm; in (0, 100]. The default, 1.1, is a Hertz
    /// contact on a half-space of the paper's palm material (neo-Hookean, C10 = 0.0335 MPa,
    /// D1 = 1.2297 /MPa), the narrowest dome the experiments hold (a 30 mm hemisphere) 1 mm
    /// deep. The paper's real palm bounds it from above: under 8 N at 5 mm for every shape it
    /// tested, a secant below 1.6 N/mm (`docs/sim-model.md`, "The palm's stiffness").
    pub palm_stiffness_n_per_mm: f64,
    /// Friction coefficient of the skin on the object; in [0, 10].
    pub palm_friction: f64,
    /// Lever of the palm's contact about a two-finger grip's axis, mm; in [0, 500].
    pub palm_lever_mm: f64,
    /// Friction coefficient of the object on the table; in [0, 10].
    pub table_friction: f64,
    /// Rolling resistance of a rollable object on the table (force per normal force); in
    /// [0, 10].
    pub rolling_resistance: f64,
    /// Radius over which support friction resists turning, mm; in [0, 500].
    pub support_radius_mm: f64,
    /// Viscous resistance of the silicone contacts to the object sinking in the grip, N·s/mm;
    /// in (0, 1000].
    pub creep_n_s_per_mm: f64,
}

impl SupportModel {
    /// Checks every parameter is finite and within the range on its field; the error names
    /// the field (`creep_n_s_per_mm`).
    pub fn validate(&self) -> Result<(), BadSetting> {
        check::above(
            "palm_stiffness_n_per_mm",
            self.palm_stiffness_n_per_mm,
            0.0,
            100.0,
            "N/mm",
        )?;
        check::closed("palm_friction", self.palm_friction, 0.0, 10.0, "")?;
        check::closed("palm_lever_mm", self.palm_lever_mm, 0.0, 500.0, "mm")?;
        check::closed("table_friction", self.table_friction, 0.0, 10.0, "")?;
        check::closed("rolling_resistance", self.rolling_resistance, 0.0, 10.0, "")?;
        check::closed(
            "support_radius_mm",
            self.support_radius_mm,
            0.0,
            500.0,
            "mm",
        )?;
        check::above(
            "creep_n_s_per_mm",
            self.creep_n_s_per_mm,
            0.0,
            1000.0,
            "N·s/mm",
        )
    }
}

impl Default for SupportModel {
    fn default() -> Self {
        Self {
            palm_stiffness_n_per_mm: 1.1,
            palm_friction: 1.0,
            palm_lever_mm: 10.0,
            table_friction: 0.4,
            rolling_resistance: 0.02,
            support_radius_mm: 10.0,
            creep_n_s_per_mm: 0.2,
        }
    }
}

/// Where the object rests while the fingers push it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Support {
    /// On the table (its weight and the palm's press hold it by friction).
    Table,
    /// On a fixture's square peg: it cannot move further than the play from where the peg
    /// holds it.
    Peg {
        /// Play of the object on the peg, mm.
        clearance_mm: f64,
        /// Where its body frame sits centred on the peg, palm frame.
        centred: Pose2,
    },
    /// Lifted: only the palm's friction holds it.
    Air,
}

/// The fingers as they are now: slots (palm frame, degrees) and chamber pressures (kPa).
#[derive(Debug, Clone, Copy)]
pub struct Fingers<'a> {
    /// The finger model.
    pub model: &'a FingerModel,
    /// Slot angle of each finger, palm frame, degrees.
    pub slots_deg: &'a [f64],
    /// Chamber pressure of each finger, kPa.
    pub pressures_kpa: &'a [f64],
}

impl Fingers<'_> {
    /// Their squeeze on `spec` at `body` with the palm indenting it `indentation_mm`.
    pub fn on(&self, spec: &ObjectSpec, body: Pose2, indentation_mm: f64) -> Squeeze {
        let tip = (self.model.tip_depth_mm + indentation_mm).min(spec.height_mm() - 1.0);
        squeeze(
            self.model,
            spec,
            body,
            self.slots_deg,
            self.pressures_kpa,
            tip,
        )
    }
}

/// An object under (or in) the hand: what it is and where it lies relative to the palm.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ObjectInHand {
    /// Its shape.
    pub spec: ObjectSpec,
    /// Its mass, g.
    pub mass_g: f64,
    /// Its body frame, palm frame.
    pub body: Pose2,
    /// How deep the palm's skin is pressed into it, mm (negative: the gap).
    pub indentation_mm: f64,
}

impl ObjectInHand {
    fn weight_n(&self, accel_up_m_s2: f64) -> f64 {
        self.mass_g / 1000.0 * (GRAVITY + accel_up_m_s2)
    }
}

/// Moves the object's body (palm frame) to where the fingers' push balances the friction that
/// holds it (the palm's press, the `support` below, its weight). Returns how far it moved, mm.
pub fn settle(
    fingers: &Fingers,
    support_model: &SupportModel,
    object: &mut ObjectInHand,
    support: Support,
) -> f64 {
    let weight = object.weight_n(0.0);
    let spec = &object.spec;
    let indentation_mm = object.indentation_mm;
    let body = &mut object.body;
    let start = *body;
    let palm_n = support_model.palm_stiffness_n_per_mm * indentation_mm.max(0.0);
    for _ in 0..40 {
        let s = fingers.on(spec, *body, indentation_mm);
        let table_n = match support {
            Support::Air => 0.0,
            _ => (weight + palm_n - s.lift_n()).max(0.0),
        };
        let f = s.net_force();
        let f_len = f[0].hypot(f[1]);
        let table_mu = table_resistance(support_model, spec, body, f);
        let hold = support_model.palm_friction * palm_n + table_mu * table_n;
        let torque = s.net_torque([body.x, body.y]);
        // Support friction over its patch, and each pushing fingertip's contact patch, resist
        // turning (without the fingertips, an object pinched between two sticking fingers
        // would spin freely about the vertical).
        let hold_torque = (support_model.palm_friction * palm_n
            + support_model.table_friction * table_n)
            * support_model.support_radius_mm
            + fingers.model.friction * fingers.model.patch_radius_mm * s.total_normal_n();
        let stiffness: f64 = s.pushing().count() as f64 * fingers.model.stiffness_n_per_mm;
        if stiffness == 0.0 || (f_len <= hold && torque.abs() <= hold_torque) {
            break;
        }
        let step = ((f_len - hold).max(0.0) / stiffness).min(2.0);
        if f_len > 0.0 {
            body.x += f[0] / f_len * step;
            body.y += f[1] / f_len * step;
        }
        let arm2: f64 = s
            .pushing()
            .map(|c| (c.point[0] - body.x).powi(2) + (c.point[1] - body.y).powi(2))
            .sum();
        let turn = ((torque.abs() - hold_torque).max(0.0)
            / (fingers.model.stiffness_n_per_mm * arm2).max(1e-9))
        .to_degrees()
        .min(5.0);
        body.yaw_deg += turn * torque.signum();
        if let Support::Peg {
            clearance_mm,
            centred,
        } = support
        {
            clamp_to_peg(&centred, body, clearance_mm);
        }
    }
    (body.x - start.x).hypot(body.y - start.y)
}

/// The table's resistance to a push `force` (palm frame) on an object lying at `body`: sliding
/// friction, or rolling resistance for the part of the push across a rollable object's axis.
fn table_resistance(model: &SupportModel, spec: &ObjectSpec, body: &Pose2, force: [f64; 2]) -> f64 {
    let rolls = matches!(spec.family, Family::LateralCylinder | Family::Ellipsoid);
    let f_len = force[0].hypot(force[1]);
    if !rolls || f_len == 0.0 {
        return model.table_friction;
    }
    // Lying on its side, it rolls across its axis (the body's v direction).
    let (s, c) = body.yaw_deg.to_radians().sin_cos();
    let along = (force[0] * c + force[1] * s) / f_len;
    let across = (-force[0] * s + force[1] * c) / f_len;
    (model.table_friction * along).hypot(model.rolling_resistance * across)
}

fn clamp_to_peg(start: &Pose2, body: &mut Pose2, clearance_mm: f64) {
    let (dx, dy) = (body.x - start.x, body.y - start.y);
    let d = dx.hypot(dy);
    if d > clearance_mm {
        body.x = start.x + dx / d * clearance_mm;
        body.y = start.y + dy / d * clearance_mm;
    }
    // On a square peg of side 7 mm in an 8 mm slot it can turn only a few degrees.
    body.yaw_deg = start.yaw_deg + (body.yaw_deg - start.yaw_deg).clamp(-4.0, 4.0);
}

/// Why a held object fell.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum FallCause {
    /// Fewer than two fingers hold it.
    NotGripped,
    /// It sank until the fingertips slid off its side.
    SlidOut,
    /// Its weight turned it out about the two fingers' axis.
    SwungOut,
}

/// One step of `dt_s` seconds of a lifted object in the grip: it sinks (or is pulled up into
/// the palm, at most `deepest_mm`) where the squeeze's friction cannot carry its weight and the
/// palm's push; its indentation is updated. While the fingers are `tightening` (their
/// pressure rose this step), their tips curl further and carry the object up with them, as
/// far as their friction and lift can hold it against its weight and the palm's push
/// ([`pressed_by_squeeze_mm`]). `Err` if it falls.
pub fn hold_step(
    fingers: &Fingers,
    support_model: &SupportModel,
    object: &mut ObjectInHand,
    accel_up_m_s2: f64,
    dt_s: f64,
    deepest_mm: f64,
    tightening: bool,
) -> Result<(), FallCause> {
    let d = object.indentation_mm;
    let body = object.body;
    if fingers.model.tip_depth_mm + d < 1.0 {
        return Err(FallCause::SlidOut);
    }
    let s = fingers.on(&object.spec, body, d);
    if s.pushing().count() < 2 {
        return Err(FallCause::NotGripped);
    }
    let weight = object.weight_n(accel_up_m_s2);
    let palm_n = support_model.palm_stiffness_n_per_mm * d.max(0.0);
    if swings_out(
        fingers.model,
        support_model,
        &s,
        [body.x, body.y],
        weight,
        palm_n,
    ) {
        return Err(FallCause::SwungOut);
    }
    let carry = fingers.model.friction * s.total_normal_n();
    if tightening {
        let pressed = pressed_by_squeeze_mm(support_model, carry, s.lift_n(), weight);
        object.indentation_mm = d.max(pressed.min(deepest_mm));
    }
    let palm_n = support_model.palm_stiffness_n_per_mm * object.indentation_mm.max(0.0);
    let down = weight + palm_n - s.lift_n();
    let d = object.indentation_mm;
    let excess = down.abs() - carry;
    if excess > 0.0 {
        let sink = excess / support_model.creep_n_s_per_mm * dt_s * down.signum();
        object.indentation_mm = (d - sink).min(deepest_mm);
    }
    Ok(())
}

/// How deep a squeeze with friction capacity `carry_n` and lift `lift_n` (N, up) can press an
/// object of weight `weight_n` (N) into the palm, mm: where the skin's push plus the weight
/// balance the lift and the fingertips' friction, both pulling up (the tips curl towards the
/// palm as the pressure rises, dragging the object with them). Negative: it cannot reach.
pub fn pressed_by_squeeze_mm(
    support_model: &SupportModel,
    carry_n: f64,
    lift_n: f64,
    weight_n: f64,
) -> f64 {
    (carry_n + lift_n - weight_n) / support_model.palm_stiffness_n_per_mm
}

/// True if the object's weight turns it out of the grip: with the contacts on one line (two
/// fingers), about that line, against the fingertips' torsional friction and the palm's press.
fn swings_out(
    model: &FingerModel,
    support_model: &SupportModel,
    s: &Squeeze,
    centre: [f64; 2],
    weight_n: f64,
    palm_n: f64,
) -> bool {
    let points: Vec<[f64; 2]> = s.pushing().map(|c| c.point).collect();
    let (Some(&a), Some(&b)) = (points.first(), points.last()) else {
        return true;
    };
    // Three or more contacts off one line hold it like a tripod.
    let off_line = |p: [f64; 2], a: [f64; 2], b: [f64; 2]| {
        let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
        let len = dx.hypot(dy).max(1e-9);
        ((p[0] - a[0]) * dy - (p[1] - a[1]) * dx).abs() / len
    };
    if points.iter().any(|&p| off_line(p, a, b) > 5.0) {
        return false;
    }
    let lever = off_line(centre, a, b);
    let resist = model.friction * model.patch_radius_mm * s.total_normal_n()
        + palm_n * support_model.palm_lever_mm;
    weight_n * lever > resist
}

#[cfg(test)]
mod tests;
