//! The hand in the synthetic world: each finger's true chamber pressure (with its own flow
//! and seal, so fingers differ), and what the fingers do to the object frame by frame — push
//! it while it stands on the table, carry it once the palm rises, let it sink or fall, and set
//! it down when they open. Truth only: strategy code sees none of this.

use serde::{Deserialize, Serialize};
use tacpalm_core::{Pose, PumpCommand};
use tacpalm_gripper::{GripperError, Pneumatics};

use crate::check::{self, BadSetting};
use crate::grasp::{
    FallCause, FingerModel, Fingers, ObjectInHand, Support, SupportModel, hold_step, settle,
};
use crate::rng::SimRng;
use crate::world::{PlacedObject, World};

/// The hand's physics, as written in a scene file (`world: Sim((hand: (…)))`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct HandModel {
    /// The fingers' mechanics.
    pub fingers: FingerModel,
    /// Palm, table and contact creep.
    pub support: SupportModel,
    /// The true pneumatics of a nominal finger.
    pub pneumatics: Pneumatics,
    /// Each finger's flow rate is the nominal one times a factor drawn from 1 ± this; in
    /// [0, 0.9] (every finger must inflate).
    pub flow_spread: f64,
    /// Each finger's leak time is the nominal one times a factor drawn from 1 ± this; in
    /// [0, 1].
    pub seal_spread: f64,
    /// The object starts on a fixture's square peg with this play, mm, in [0, 50]; absent:
    /// on the table.
    pub peg_clearance_mm: Option<f64>,
}

impl HandModel {
    /// Checks every parameter is finite and within the range on its field; the error names
    /// the field (`fingers.friction`).
    pub fn validate(&self) -> Result<(), BadSetting> {
        self.fingers.validate().map_err(|e| e.within("fingers"))?;
        self.support.validate().map_err(|e| e.within("support"))?;
        self.pneumatics.validate().map_err(|e| match e {
            GripperError::BadSetting { name, value, .. } => {
                BadSetting::new(name, "positive and finite", check::float(value))
                    .within("pneumatics")
            }
            other => BadSetting::new("pneumatics", other.to_string(), "?"),
        })?;
        check::closed("flow_spread", self.flow_spread, 0.0, 0.9, "")?;
        check::closed("seal_spread", self.seal_spread, 0.0, 1.0, "")?;
        match self.peg_clearance_mm {
            Some(play) => check::closed("peg_clearance_mm", play, 0.0, 50.0, "mm"),
            None => Ok(()),
        }
    }
}

impl Default for HandModel {
    fn default() -> Self {
        Self {
            fingers: FingerModel::default(),
            support: SupportModel::default(),
            pneumatics: Pneumatics::default(),
            flow_spread: 0.15,
            seal_spread: 0.5,
            peg_clearance_mm: None,
        }
    }
}

/// What the hand is doing with the object.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum Grip {
    /// Fingers not holding it (it stands where it is, or there is none).
    #[default]
    Free,
    /// Two or more fingers squeeze it; it still stands on its support. `grip_z_mm`: the palm
    /// height when they took hold.
    Squeezed {
        /// Palm height at the moment of the grip, robot base frame, mm.
        grip_z_mm: f64,
    },
    /// Lifted and carried.
    Carried(ObjectInHand),
    /// It fell out of the hand at `time_s`.
    Fallen {
        /// Why.
        cause: FallCause,
        /// Application time of the fall, s.
        time_s: f64,
    },
    /// The fingers opened over its support and it stands there again.
    Released {
        /// Height of its bottom above the table when the fingers let go, mm.
        from_mm: f64,
    },
}

/// The hand: fingers in their slots and what they hold.
#[derive(Debug, Clone)]
pub struct Hand {
    model: HandModel,
    slots_deg: Vec<f64>,
    /// Each finger's own pneumatics (its deviations from the nominal one).
    pneumatics: Vec<Pneumatics>,
    /// Each finger's true chamber pressure, kPa.
    pressures: Vec<f64>,
    /// What the fingers are doing with the object.
    pub grip: Grip,
    /// Deepest the palm's skin was pressed into the carried object, mm.
    pub max_carried_indentation_mm: f64,
    /// Palm height of the last frame, mm (to tell setting down from sinking out).
    last_palm_z_mm: f64,
    /// Where the first fixture's peg holds the object (its pose at the start).
    peg: Option<PlacedObject>,
    /// The object has been lifted off its first support.
    pub lifted: bool,
    /// Largest sum of the fingers' normal forces on the object in any frame, N.
    pub peak_normal_n: f64,
}

impl Hand {
    /// A hand with fingers in `slots_deg` (palm frame, degrees), each finger's deviations drawn
    /// from `seed`.
    pub fn new(model: HandModel, slots_deg: Vec<f64>, seed: u64) -> Self {
        let mut rng = SimRng::new(seed ^ 0x6a09_e667_f3bc_c909);
        let pneumatics: Vec<Pneumatics> = slots_deg
            .iter()
            .map(|_| {
                let flow = rng.uniform(1.0 - model.flow_spread, 1.0 + model.flow_spread);
                let seal = rng.uniform(1.0 - model.seal_spread, 1.0 + model.seal_spread);
                model.pneumatics.scaled(flow, seal.max(0.05))
            })
            .collect();
        Self {
            model,
            pressures: vec![0.0; pneumatics.len()],
            slots_deg,
            pneumatics,
            grip: Grip::Free,
            max_carried_indentation_mm: f64::NEG_INFINITY,
            last_palm_z_mm: f64::NAN,
            peg: None,
            lifted: false,
            peak_normal_n: 0.0,
        }
    }

    /// Multiplies the fingertips' friction on the object by `factor` (of the scene's value).
    pub fn set_friction_factor(&mut self, factor: f64, base: &HandModel) {
        self.model.fingers.friction = base.fingers.friction * factor;
    }

    /// Each finger's true chamber pressure, kPa.
    pub fn pressures_kpa(&self) -> &[f64] {
        &self.pressures
    }

    /// One frame of `dt_s` seconds ending at `now_s`: the valves act on every finger, then the
    /// fingers act on the object in `world` with the palm at `palm` (robot base frame).
    pub fn step(
        &mut self,
        world: &mut World,
        palm: &Pose,
        valves: PumpCommand,
        dt_s: f64,
        now_s: f64,
    ) {
        let before: f64 = self.pressures.iter().sum();
        for (p, finger) in self.pressures.iter_mut().zip(&self.pneumatics) {
            *p = finger.next_pressure(*p, valves, dt_s);
        }
        let tightening = self.pressures.iter().sum::<f64>() > before;
        let lowering = palm.z < self.last_palm_z_mm;
        self.last_palm_z_mm = palm.z;
        let Some(placed) = world.object() else {
            return;
        };
        let fingers = Fingers {
            model: &self.model.fingers,
            slots_deg: &self.slots_deg,
            pressures_kpa: &self.pressures,
        };
        let support = &self.model.support;
        self.grip = match self.grip {
            Grip::Free | Grip::Released { .. } | Grip::Squeezed { .. } => {
                self.on_support(world, placed, palm, now_s)
            }
            Grip::Carried(mut object) => {
                let deepest = world.skin.thickness_mm;
                match hold_step(
                    &fingers,
                    support,
                    &mut object,
                    0.0,
                    dt_s,
                    deepest,
                    tightening,
                ) {
                    Ok(()) => {
                        self.max_carried_indentation_mm =
                            self.max_carried_indentation_mm.max(object.indentation_mm);
                        let squeeze = fingers.on(&object.spec, object.body, object.indentation_mm);
                        self.peak_normal_n = self.peak_normal_n.max(squeeze.total_normal_n());
                        carry(world, placed, palm, object, lowering, now_s)
                    }
                    Err(FallCause::NotGripped) if valves == PumpCommand::Vent => {
                        let from_mm = world.lift_mm();
                        world.place(Some(placed));
                        Grip::Released { from_mm }
                    }
                    Err(cause) => {
                        world.place(Some(placed));
                        tracing::debug!(?cause, time_s = now_s, "object fell");
                        Grip::Fallen {
                            cause,
                            time_s: now_s,
                        }
                    }
                }
            }
            fallen @ Grip::Fallen { .. } => fallen,
        };
    }

    /// The object stands on its support: the fingers push it, may take hold, and carry it
    /// off once the palm rises with it held.
    fn on_support(
        &mut self,
        world: &mut World,
        placed: PlacedObject,
        palm: &Pose,
        now_s: f64,
    ) -> Grip {
        let fingers = Fingers {
            model: &self.model.fingers,
            slots_deg: &self.slots_deg,
            pressures_kpa: &self.pressures,
        };
        // Fingers below a hundredth of a kPa are open (they close by 0.01 mm per 0.01 kPa and
        // push with under a millinewton): skip the contact computation.
        if self.pressures.iter().all(|&p| p < 0.01) {
            return match self.grip {
                released @ Grip::Released { .. } => released,
                _ => Grip::Free,
            };
        }
        let mut object = ObjectInHand {
            spec: placed.spec(),
            mass_g: placed.mass(),
            body: placed.body_in_palm(palm),
            indentation_mm: world.contact(palm).indentation_mm,
        };
        let peg = *self.peg.get_or_insert(placed);
        let support = match self.model.peg_clearance_mm {
            // Only the first fixture's peg is modelled as a constraint; at the second one the
            // fit is judged from the pose the object is set down in.
            Some(clearance_mm) if !self.lifted => Support::Peg {
                clearance_mm,
                centred: peg.body_in_palm(palm),
            },
            _ => Support::Table,
        };
        let squeeze = fingers.on(&object.spec, object.body, object.indentation_mm);
        if squeeze.pushing().count() == 0 {
            return match self.grip {
                released @ Grip::Released { .. } => released,
                _ => Grip::Free,
            };
        }
        let start = object.body;
        let moved = settle(&fingers, &self.model.support, &mut object, support);
        if moved > 0.0 || object.body.yaw_deg != start.yaw_deg {
            world.place(Some(placed.moved_to(palm, object.body)));
        }
        let squeeze = fingers.on(&object.spec, object.body, object.indentation_mm);
        if squeeze.pushing().count() < 2 {
            return Grip::Free;
        }
        self.peak_normal_n = self.peak_normal_n.max(squeeze.total_normal_n());
        match self.grip {
            Grip::Squeezed { grip_z_mm } if palm.z > grip_z_mm + 0.1 => {
                // Off the support, the object rises with the fingers from where they took
                // hold; re-centred by the fingers alone, then carried.
                object.indentation_mm += palm.z - grip_z_mm;
                self.lifted = true;
                settle(&fingers, &self.model.support, &mut object, Support::Air);
                carry(world, placed, palm, object, false, now_s)
            }
            Grip::Squeezed { grip_z_mm } => Grip::Squeezed {
                grip_z_mm: grip_z_mm.min(palm.z),
            },
            _ => Grip::Squeezed { grip_z_mm: palm.z },
        }
    }
}

/// Moves the carried object with the palm in `world` and returns the grip. Set down on the
/// table by the lowering hand (`lowering`), it stands there again, still squeezed; sunk out
/// of the palm all the way down to the table while the hand was not lowering, it has slid
/// out of the hand (at `now_s`).
fn carry(
    world: &mut World,
    placed: PlacedObject,
    palm: &Pose,
    object: ObjectInHand,
    lowering: bool,
    now_s: f64,
) -> Grip {
    let top_z = palm.z + object.indentation_mm;
    let lift = top_z - object.spec.height_mm() - world.table_z_mm;
    let moved = placed.moved_to(palm, object.body);
    if lift <= 0.0 {
        world.place(Some(moved));
        return if lowering || object.indentation_mm >= 0.0 {
            Grip::Squeezed { grip_z_mm: palm.z }
        } else {
            Grip::Fallen {
                cause: FallCause::SlidOut,
                time_s: now_s,
            }
        };
    }
    world.hold_at(Some(moved), lift);
    Grip::Carried(object)
}

#[cfg(test)]
mod tests;

#[cfg(test)]
mod validation {
    use super::*;

    #[test]
    fn hands_out_of_range_are_refused_naming_the_field() {
        assert_eq!(HandModel::default().validate(), Ok(()));
        let d = HandModel::default();
        let path = |hand: HandModel| hand.validate().unwrap_err().field;
        assert_eq!(
            path(HandModel {
                flow_spread: f64::NAN,
                ..d
            }),
            "flow_spread"
        );
        assert_eq!(
            path(HandModel {
                peg_clearance_mm: Some(-1.0),
                ..d
            }),
            "peg_clearance_mm"
        );
        let mut fingers = d;
        fingers.fingers.friction = -1.0;
        assert_eq!(path(fingers), "fingers.friction");
        let mut support = d;
        support.support.creep_n_s_per_mm = 0.0;
        assert_eq!(path(support), "support.creep_n_s_per_mm");
        let mut pneumatics = d;
        pneumatics.pneumatics.stall_kpa = f64::INFINITY;
        assert_eq!(path(pneumatics), "pneumatics.stall_kpa");
    }
}
