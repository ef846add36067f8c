//! Moves the palm to a pose through the app, the safe way: straight up to the travel height,
//! across at that height, and down onto the pose. `calibrate loss-of-contact` on the robot
//! does this between trials: each trial's app takes its free reference frame where it
//! starts, so the palm must be off the object and at the trial's start before it runs.
//! Without a target it only rises (off the object a trial left it pressed into). Every
//! limit of a run holds on the way, as in [`crate::taps`].

use std::collections::VecDeque;

use bevy_app::{App, Plugin, Update};
use bevy_ecs::prelude::*;
use tacpalm_core::{
    Arm, ArmCommand, ArmIntent, ArmPose, Clock, Fault, Palm, Pose, ReferenceFrame, TacPalmSet,
};

use crate::taps::at;

/// Where to go and how.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ApproachSettings {
    /// The pose to end at (robot base frame); `None` only rises to the travel height.
    pub target: Option<Pose>,
    /// The height to rise to and move across at, robot base frame z, mm.
    pub travel_z_mm: f64,
    /// Speed of every leg, mm/s.
    pub speed_mm_s: f64,
    /// Longest one leg may take before the approach gives up with a fault, s.
    pub leg_timeout_s: f64,
}

/// The legs still to go; `arrived` once the last is done.
#[derive(Resource, Debug)]
pub struct Approach {
    settings: ApproachSettings,
    /// The legs, planned at the first frame with a pose and a reference.
    legs: Option<VecDeque<Pose>>,
    /// The leg under way and when it began, s.
    current: Option<(Pose, f64)>,
    /// Whether the palm is where it was sent.
    pub arrived: bool,
}

/// Runs one approach with `settings`.
pub struct ApproachPlugin(pub ApproachSettings);

impl Plugin for ApproachPlugin {
    fn build(&self, app: &mut App) {
        app.insert_resource(Approach {
            settings: self.0,
            legs: None,
            current: None,
            arrived: false,
        })
        .add_systems(Update, step_approach.in_set(TacPalmSet::Decide));
    }
}

/// The legs from `from` by the settings: up (unless already at the travel height), across,
/// down.
pub fn legs(from: &Pose, settings: &ApproachSettings) -> VecDeque<Pose> {
    let travel = |p: &Pose| Pose {
        z: settings.travel_z_mm,
        ..*p
    };
    let mut legs = VecDeque::new();
    if !at(from, &travel(from)) {
        legs.push_back(travel(from));
    }
    if let Some(target) = settings.target {
        legs.push_back(travel(&target));
        legs.push_back(target);
    }
    legs
}

/// Sends the next leg when the last one has arrived; a fault if one takes too long.
fn step_approach(
    mut approach: ResMut<Approach>,
    clock: Res<Clock>,
    arm: Single<&ArmPose, With<Arm>>,
    reference: Single<&ReferenceFrame, With<Palm>>,
    mut intents: MessageWriter<ArmIntent>,
    mut faults: MessageWriter<Fault>,
) {
    if reference.image.is_none() || approach.arrived {
        return; // frames, and the robot's pose, come first
    }
    let pose = arm.0;
    let settings = approach.settings;
    let approach = &mut *approach;
    let legs = approach.legs.get_or_insert_with(|| legs(&pose, &settings));
    match approach.current {
        Some((leg, _)) if at(&pose, &leg) => approach.current = None,
        Some((leg, since)) if clock.now_s - since > settings.leg_timeout_s => {
            faults.write(Fault {
                source: "approach",
                reason: format!(
                    "the arm did not reach {leg:?} in {} s (it is at {pose:?})",
                    settings.leg_timeout_s
                ),
            });
            approach.arrived = true; // nothing more to send; the fault stops the run
            return;
        }
        Some(_) => return,
        None => {}
    }
    let Some(leg) = legs.pop_front() else {
        approach.arrived = true;
        return;
    };
    intents.write(ArmIntent::strategy(ArmCommand::move_to(
        leg,
        settings.speed_mm_s,
    )));
    approach.current = Some((leg, clock.now_s));
}

#[cfg(test)]
mod tests {
    use super::*;

    fn settings(target: Option<Pose>) -> ApproachSettings {
        ApproachSettings {
            target,
            travel_z_mm: 0.0,
            speed_mm_s: 50.0,
            leg_timeout_s: 30.0,
        }
    }

    #[test]
    fn it_rises_before_it_moves_across_and_comes_down_last() {
        let from = Pose::new(300.0, 5.0, -73.0, 10.0);
        let target = Pose::new(310.0, -4.0, -71.0, 40.0);
        let legs: Vec<Pose> = legs(&from, &settings(Some(target))).into();
        assert_eq!(
            legs,
            [
                Pose::new(300.0, 5.0, 0.0, 10.0),
                Pose::new(310.0, -4.0, 0.0, 40.0),
                target
            ]
        );
    }

    #[test]
    fn at_the_travel_height_it_does_not_rise_and_without_a_target_it_only_rises() {
        let high = Pose::new(300.0, 5.0, 0.0, 10.0);
        let target = Pose::new(310.0, -4.0, -71.0, 40.0);
        assert_eq!(legs(&high, &settings(Some(target))).len(), 2);
        assert!(legs(&high, &settings(None)).is_empty());
        let low = Pose { z: -70.0, ..high };
        assert_eq!(Vec::from(legs(&low, &settings(None))), [high]);
    }
}
