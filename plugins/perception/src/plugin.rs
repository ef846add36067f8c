//! The perception plugin: once the palm has settled on the object after a descent, its next
//! frame goes through the model set and the palm's `PoseEstimate` is set.

use std::sync::Mutex;

use bevy_app::{App, Plugin, Update};
use bevy_ecs::prelude::*;
use tacpalm_core::{
    ContactSettled, Fault, Palm, PoseEstimate, PoseEstimated, ProcessedFrame, TacPalmSet,
};

use crate::pose_model::PoseModel;

/// Estimates shape and pose from the processed frame each time the palm settles on an object
/// (after every descent, first touch and re-touches alike).
pub struct PerceptionPlugin {
    model: Mutex<Option<PoseModel>>,
    mirror: bool,
}

impl PerceptionPlugin {
    /// A plugin using this loaded model set (weights are loaded once, before the app starts);
    /// `mirror`: average the estimates of the frame and its mirror images
    /// ([`PoseModel::estimate_mirrored`]).
    pub fn new(model: PoseModel, mirror: bool) -> Self {
        Self {
            model: Mutex::new(Some(model)),
            mirror,
        }
    }
}

/// The model set, as a resource, and whether it estimates from mirrored frames too.
#[derive(Resource)]
struct Model {
    set: PoseModel,
    mirror: bool,
}

impl Plugin for PerceptionPlugin {
    fn build(&self, app: &mut App) {
        if let Some(set) = self.model.lock().ok().and_then(|mut m| m.take()) {
            app.insert_resource(Model {
                set,
                mirror: self.mirror,
            });
        }
        app.add_systems(
            Update,
            estimate_pose_at_contact.in_set(TacPalmSet::Perceive),
        );
    }
}

/// Runs the model set on the frame the palm settled on (the descent settles earlier in the
/// same frame).
fn estimate_pose_at_contact(
    mut model: ResMut<Model>,
    mut settled: MessageReader<ContactSettled>,
    palm: Single<(&ProcessedFrame, &mut PoseEstimate), With<Palm>>,
    mut estimated: MessageWriter<PoseEstimated>,
    mut faults: MessageWriter<Fault>,
) {
    if settled.read().last().is_none() {
        return;
    }
    let (frame, mut estimate) = palm.into_inner();
    let set = format!("{:?}", model.set.card().model_set);
    let guess = if model.mirror {
        model.set.estimate_mirrored(&frame.image)
    } else {
        model.set.estimate(&frame.image)
    };
    match guess {
        Ok(guess) => {
            *estimate = PoseEstimate {
                class: guess.class_name.to_string(),
                model_set: set,
                x_mm: guess.estimate.x_mm,
                y_mm: guess.estimate.y_mm,
                yaw_deg: guess.estimate.yaw_deg,
                z_mm: guess.estimate.z_mm,
                rx_deg: guess.estimate.rx_deg,
                ry_deg: guess.estimate.ry_deg,
                flat_top: guess.flat_top,
                sequence: frame.sequence,
            };
            tracing::info!(class = guess.class_name, x_mm = ?guess.estimate.x_mm, y_mm = ?guess.estimate.y_mm, yaw_deg = ?guess.estimate.yaw_deg, "pose estimated");
            estimated.write(PoseEstimated {
                sequence: frame.sequence,
            });
        }
        Err(e) => {
            faults.write(Fault {
                source: "perception",
                reason: format!("pose estimation failed: {e}"),
            });
        }
    }
}
