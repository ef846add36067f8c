//! The sim plugin: world state as a resource, two systems (render the palm frame, drive the arm).

use bevy_app::{App, Plugin, Startup, Update};
use bevy_ecs::prelude::*;
use serde::{Deserialize, Serialize};
use tacpalm_core::{
    Arm, ArmCommand, ArmPose, Clock, Fault, FingerLayout, FrameCaptured, Gripper, MotionDone, Palm,
    Pose, PumpCommand, SensorFrame, TacPalmSet,
};

use crate::arm::{ArmLimits, MAX_WORKSPACE_MM, step_towards};
use crate::check::{self, BadSetting};
use crate::faults::{self, FrameFate, InjectedFault};
use crate::hand::{Grip, Hand, HandModel};
use crate::instance::{SensorInstance, sensor_name};
use crate::objects::Pose2;
use crate::render::{CameraModel, RenderError};
use crate::rng::SimRng;
use crate::skin::SkinModel;
use crate::world::{PlacedObject, World};

/// Everything the synthetic world needs, as written in a scene file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SimConfig {
    /// Seed for every stochastic part (noise, drift).
    pub seed: u64,
    /// Height of the table top, robot base frame, mm; in [−2000, 2000].
    pub table_z_mm: f64,
    /// The object on the table, if any.
    pub object: Option<PlacedObject>,
    /// Where the arm starts (robot base frame): x, y, z in [−2000, 2000] mm, yaw in
    /// [−3600, 3600] degrees.
    pub arm_start: Pose,
    /// Workspace and speed limits of the arm.
    pub arm_limits: ArmLimits,
    /// The palm skin.
    pub skin: SkinModel,
    /// The palm camera.
    pub camera: CameraModel,
    /// The physical sensor drawn from `skin` and `camera`; absent: the nominal one, its
    /// pins on the exact grid and its camera on the axis (what the shipped models saw).
    pub instance: Option<SensorInstance>,
    /// How far into its sensor's session this world starts, s: a drawn sensor's pins have
    /// crept that far at time 0 (experiments start trial k about k × 30 s in); in
    /// [0, 10 000 000].
    pub session_start_s: f64,
    /// The fingers' and the object's mechanics (used when the scene has a gripper).
    pub hand: HandModel,
    /// Faults to inject (none by default); the pipeline is not told.
    pub faults: Vec<InjectedFault>,
}

impl SimConfig {
    /// Checks every setting is finite and within its range (each field's doc says which);
    /// the error names the setting by its path in the scene (`camera.focal_px_per_rad`).
    pub fn validate(&self) -> Result<(), SimError> {
        let w = MAX_WORKSPACE_MM;
        check::closed("table_z_mm", self.table_z_mm, -w, w, "mm")?;
        if let Some(object) = &self.object {
            object.validate().map_err(|e| e.within("object"))?;
        }
        check::pose(&self.arm_start).map_err(|e| e.within("arm_start"))?;
        self.arm_limits
            .validate()
            .map_err(|e| e.within("arm_limits"))?;
        self.skin.validate().map_err(|e| e.within("skin"))?;
        self.camera
            .validate(&self.skin)
            .map_err(|e| e.within("camera"))?;
        check::closed("session_start_s", self.session_start_s, 0.0, 1e7, "s")?;
        if let Some(instance) = &self.instance {
            instance.validate().map_err(|e| e.within("instance"))?;
        }
        self.hand.validate().map_err(|e| e.within("hand"))?;
        for fault in &self.faults {
            fault.validate().map_err(SimError::Fault)?;
        }
        Ok(())
    }
}

impl SimConfig {
    /// The sensor a world of this configuration renders with: skin, camera and the drawn
    /// instance, as [`World::for_sensor`] takes them.
    pub fn sensor(&self) -> (SkinModel, CameraModel, Option<&SensorInstance>) {
        (self.skin, self.camera, self.instance.as_ref())
    }

    /// The sensor's name for outputs (`nominal sensor`, `drawn sensor 2`).
    pub fn sensor_name(&self) -> String {
        sensor_name(self.instance.as_ref())
    }
}

impl Default for SimConfig {
    fn default() -> Self {
        Self {
            seed: 0,
            table_z_mm: -100.0,
            object: None,
            arm_start: Pose::new(300.0, 0.0, 0.0, 0.0),
            arm_limits: ArmLimits::default(),
            skin: SkinModel::default(),
            camera: CameraModel::default(),
            instance: None,
            session_start_s: 0.0,
            hand: HandModel::default(),
            faults: Vec::new(),
        }
    }
}

/// Sim-only truth about the run so far. Tests, calibration and experiments may read it;
/// strategy and perception code must not (they do not depend on this crate).
#[derive(Resource, Debug, Clone, Default, PartialEq)]
pub struct SimTruth {
    /// True indentation of the newest frame, mm (negative: the gap to the object).
    pub indentation_mm: f64,
    /// Deepest indentation of any frame so far, mm.
    pub max_indentation_mm: f64,
    /// Deepest indentation of any frame with the object on its support, mm: the arm pressing
    /// the palm onto it (and the closing fingers pushing it under), not a held object pulled
    /// into the palm by the fingers.
    pub max_pressed_indentation_mm: f64,
    /// The object's feature pose in the palm frame for the newest frame.
    pub relative_pose: Option<Pose2>,
    /// True palm pose of the newest frame (robot base frame).
    pub palm: Pose,
    /// What the fingers are doing with the object (scenes with a gripper).
    pub grip: Grip,
    /// Each finger's true chamber pressure, kPa.
    pub finger_pressures_kpa: Vec<f64>,
    /// Where the object is now (robot base frame).
    pub object: Option<PlacedObject>,
    /// Height of the object's bottom above the table, mm.
    pub object_lift_mm: f64,
    /// Deepest the palm pressed into the object while carrying it, mm.
    pub max_carried_indentation_mm: Option<f64>,
    /// The hand has lifted the object off its first support.
    pub object_lifted: bool,
    /// Largest sum of the fingers' normal forces on the object so far, N (0 before they
    /// touch it).
    pub peak_normal_force_n: f64,
}

/// The world and the arm's limits, as one resource.
#[derive(Resource)]
struct SimState {
    world: World,
    limits: ArmLimits,
    start: Pose,
    sequence: u64,
    target: Option<Pose>,
    hand_model: HandModel,
    hand: Option<Hand>,
    world_seed: u64,
    faults: Vec<InjectedFault>,
    fault_rng: SimRng,
    arm_failed: bool,
    /// What the arm refused while acting on the last frame's command, reported with the next
    /// frame's input (as a controller's error comes back in its feedback).
    refusals: Vec<String>,
    /// Whether the arm's pose is known: always for the world's own arm; for another's (a
    /// robot's), from the first pose it reports — no frame is rendered at a start pose the
    /// robot may not be at.
    pose_known: bool,
}

/// Why the synthetic world cannot start.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// The camera model is unusable.
    #[error(transparent)]
    Render(#[from] RenderError),
    /// An injected fault's numbers are out of range.
    #[error("faults: {0}")]
    Fault(String),
    /// A setting is out of its range.
    #[error(transparent)]
    Setting(#[from] BadSetting),
}

/// The synthetic world's arm and hand stepping (in `TacPalmSet::Actuate`); an app with
/// another plugin acting in the same set (a robot) orders the two through it.
#[derive(SystemSet, Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct SimActuation;

/// Adds the synthetic world: spawns the palm and arm and simulates both.
#[derive(Debug, Clone)]
pub struct SimPlugin {
    world: World,
    config: SimConfig,
    drives_arm: bool,
}

impl SimPlugin {
    /// A plugin for this configuration; fails if a setting is out of its range
    /// ([`SimConfig::validate`]).
    pub fn new(config: SimConfig) -> Result<Self, SimError> {
        config.validate()?;
        let mut world = World::for_sensor(
            config.table_z_mm,
            config.object,
            config.sensor(),
            config.seed,
        )?;
        world.start_session_at(config.session_start_s);
        let worn = faults::pins_lost(&config.faults);
        if worn > 0.0 {
            world.lose_pins(worn, config.seed);
        }
        Ok(Self {
            world,
            config,
            drives_arm: true,
        })
    }

    /// The same world without its kinematic arm: another plugin (a real robot) moves the
    /// `Arm`; the world renders frames and simulates the hand at the pose it reports.
    pub fn without_arm(mut self) -> Self {
        self.drives_arm = false;
        self
    }
}

impl Plugin for SimPlugin {
    fn build(&self, app: &mut App) {
        app.insert_resource(SimState {
            world: self.world.clone(),
            limits: self.config.arm_limits,
            start: self.config.arm_start,
            sequence: 0,
            target: None,
            hand_model: self.config.hand,
            hand: None,
            world_seed: self.config.seed,
            faults: self.config.faults.clone(),
            fault_rng: SimRng::new(self.config.seed ^ 0x2545_f491_4f6c_dd1d),
            arm_failed: false,
            refusals: Vec::new(),
            pose_known: self.drives_arm,
        })
        .insert_resource(SimTruth {
            max_indentation_mm: f64::NEG_INFINITY,
            max_pressed_indentation_mm: f64::NEG_INFINITY,
            ..SimTruth::default()
        })
        .add_systems(Startup, spawn_rig)
        .add_systems(
            Update,
            (report_refusals, render_palm_frame)
                .chain()
                .in_set(TacPalmSet::Capture),
        );
        if self.drives_arm {
            app.add_systems(
                Update,
                (drive_arm, simulate_hand)
                    .chain()
                    .in_set(TacPalmSet::Actuate)
                    .in_set(SimActuation),
            );
        } else {
            app.add_systems(
                Update,
                simulate_hand
                    .in_set(TacPalmSet::Actuate)
                    .in_set(SimActuation),
            );
        }
    }
}

/// Spawns the palm sensor and the arm at its start pose.
fn spawn_rig(mut commands: Commands, state: Res<SimState>) {
    commands.spawn(Palm);
    commands.spawn((Arm, ArmPose(state.start)));
}

/// Renders the palm camera's frame at the arm's current pose.
fn render_palm_frame(
    mut state: ResMut<SimState>,
    mut truth: ResMut<SimTruth>,
    clock: Res<Clock>,
    arm: Single<Ref<ArmPose>, With<Arm>>,
    mut frame: Single<&mut SensorFrame, With<Palm>>,
    mut captured: MessageWriter<FrameCaptured>,
) {
    let state = &mut *state;
    // Another's arm: its pose is known once it has set it (after being spawned).
    state.pose_known |= arm.is_changed() && !arm.is_added();
    if !state.pose_known {
        return;
    }
    let palm = arm.0;
    let fate = faults::frame_fate(&state.faults, clock.now_s, &mut state.fault_rng);
    let contact = match fate {
        FrameFate::Fresh { gain, noise_sigma } => {
            let contact = state.world.render(&palm, clock.now_s, &mut frame.image);
            faults::degrade(&mut frame.image, gain, noise_sigma, &mut state.fault_rng);
            contact
        }
        // The world is still there when the camera fails; only the image is lost.
        FrameFate::Dropped | FrameFate::Repeated => state.world.contact(&palm),
    };
    truth.max_indentation_mm = truth.max_indentation_mm.max(contact.indentation_mm);
    if state.world.lift_mm() <= 0.0 {
        truth.max_pressed_indentation_mm =
            truth.max_pressed_indentation_mm.max(contact.indentation_mm);
    }
    truth.indentation_mm = contact.indentation_mm;
    truth.relative_pose = contact.relative_pose;
    truth.palm = palm;
    truth.object = state.world.object();
    truth.object_lift_mm = state.world.lift_mm();
    if fate == FrameFate::Dropped {
        return;
    }
    state.sequence += 1;
    frame.sequence = state.sequence;
    frame.timestamp_s = clock.now_s;
    captured.write(FrameCaptured {
        sequence: state.sequence,
    });
}

/// The fingers act on the object: their true pressures follow the valves, and the object is
/// pushed, carried, dropped or set down (scenes with a gripper).
fn simulate_hand(
    mut state: ResMut<SimState>,
    mut truth: ResMut<SimTruth>,
    clock: Res<Clock>,
    arm: Single<&ArmPose, With<Arm>>,
    gripper: Option<Single<(&FingerLayout, &PumpCommand), With<Gripper>>>,
) {
    let Some(gripper) = gripper else { return };
    let (layout, valves) = *gripper;
    let state = &mut *state;
    let model = state.hand_model;
    let seed = state.world_seed;
    let hand = state
        .hand
        .get_or_insert_with(|| Hand::new(model, layout.slots_deg.clone(), seed));
    hand.set_friction_factor(faults::friction_factor(&state.faults, clock.now_s), &model);
    hand.step(&mut state.world, &arm.0, *valves, clock.step_s, clock.now_s);
    truth.grip = hand.grip;
    truth.finger_pressures_kpa.clear();
    truth
        .finger_pressures_kpa
        .extend_from_slice(hand.pressures_kpa());
    truth.object_lifted = hand.lifted;
    truth.peak_normal_force_n = hand.peak_normal_n;
    truth.max_carried_indentation_mm =
        Some(hand.max_carried_indentation_mm).filter(|d| d.is_finite());
}

/// Raises, at the start of the frame, the faults the arm met acting on the last frame's
/// command: so they come with the world's input, before anything decides on this frame.
fn report_refusals(mut state: ResMut<SimState>, mut faults: MessageWriter<Fault>) {
    for reason in state.refusals.drain(..) {
        faults.write(Fault {
            source: "sim-arm",
            reason,
        });
    }
}

/// Moves the arm one frame towards its commanded target. A target outside the workspace, a
/// move into a collision or an arm in error mode (injected) leaves the arm where it is, and
/// the refusal is reported with the next frame's input.
fn drive_arm(
    mut state: ResMut<SimState>,
    clock: Res<Clock>,
    arm: Single<(&mut ArmPose, &ArmCommand), With<Arm>>,
    mut done: MessageWriter<MotionDone>,
) {
    let (mut pose, command) = arm.into_inner();
    if !state.arm_failed && faults::arm_error_at(&state.faults).is_some_and(|at| clock.now_s >= at)
    {
        state.arm_failed = true;
        state.refusals.push("the arm's controller went into error mode (injected): it stopped and refuses motion until the error is cleared".into());
    }
    if state.arm_failed {
        state.target = None;
        return;
    }
    let Some(target) = command.target else {
        state.target = None;
        return;
    };
    if let Err(reason) = state.limits.check(&target) {
        state.refusals.push(format!("motion refused: {reason}"));
        state.target = None;
        return;
    }
    let (next, arrived) = step_towards(
        pose.0,
        target,
        command.speed_mm_s,
        &state.limits,
        clock.step_s,
    );
    // The rigid window behind the skin stops the palm: a move that would indent the object
    // deeper than the skin is thick is a collision, and the arm stops where it is. An object
    // carried off its support goes down with the palm instead.
    let thickness = state.world.skin.thickness_mm;
    let depth = state.world.contact(&next).indentation_mm;
    let carried = state.world.lift_mm() > 0.0;
    if depth > thickness && next.z < pose.0.z && !carried {
        state.refusals.push(format!(
            "collision: the palm would indent the object {depth:.1} mm, deeper than the {thickness} mm skin; arm stopped"
        ));
        state.target = None;
        return;
    }
    pose.0 = next;
    if arrived && state.target != Some(target) {
        done.write(MotionDone { pose: next });
    }
    state.target = arrived.then_some(target);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::objects::Family;

    fn egg() -> PlacedObject {
        PlacedObject {
            family: Family::Ellipsoid,
            size_mm: 70.0,
            x_mm: 303.0,
            y_mm: -4.0,
            yaw_deg: 25.0,
            mass_g: None,
        }
    }

    #[test]
    fn configs_out_of_range_are_refused_naming_the_setting() {
        let ok = SimConfig {
            object: Some(egg()),
            ..SimConfig::default()
        };
        assert!(ok.validate().is_ok());
        let mut bad = Vec::new();
        let mut c = ok.clone();
        c.camera.focal_px_per_rad = f64::INFINITY;
        bad.push((c, "camera.focal_px_per_rad"));
        let mut c = ok.clone();
        c.arm_limits.max_speed_mm_s = -10.0;
        bad.push((c, "arm_limits.max_speed_mm_s"));
        let mut c = ok.clone();
        c.skin.pin_rings = 100_000;
        bad.push((c, "skin.pin_rings"));
        let mut c = ok.clone();
        c.arm_start.z = f64::NAN;
        bad.push((c, "arm_start.z"));
        let mut c = ok.clone();
        c.object = Some(PlacedObject {
            size_mm: 1e308,
            ..egg()
        });
        bad.push((c, "object.size_mm"));
        let mut c = ok.clone();
        c.object = Some(PlacedObject {
            mass_g: Some(-5.0),
            ..egg()
        });
        bad.push((c, "object.mass_g"));
        let mut c = ok.clone();
        c.table_z_mm = f64::NEG_INFINITY;
        bad.push((c, "table_z_mm"));
        let mut c = ok.clone();
        c.hand.seal_spread = f64::NAN;
        bad.push((c, "hand.seal_spread"));
        for (config, setting) in bad {
            let e = config.validate().unwrap_err().to_string();
            assert!(
                e.starts_with(&format!("{setting} must be")),
                "{setting}: {e}"
            );
            assert!(SimPlugin::new(config).is_err(), "{setting}");
        }
        let mut c = ok;
        c.faults.push(InjectedFault::PinLoss { fraction: 2.0 });
        assert!(
            c.validate()
                .unwrap_err()
                .to_string()
                .starts_with("faults: ")
        );
    }
}
