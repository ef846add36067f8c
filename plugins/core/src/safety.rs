//! The safe stop: after any fault, the arm holds still and the pump holds what it has.

use bevy_ecs::prelude::*;

use crate::{Clock, Fault, Gripper, PumpCommand};

/// Latched by the first [`Fault`] of a run: from then on every frame's arm command is a stop
/// (the arm's owner, [`crate::command`], sees to it) and the pump's valves are closed (the fingers keep their
/// pressure, so a held object stays held rather than dropping). Worlds and robots act on the
/// cleared command like on any other; nothing clears the latch but a new run.
#[derive(Resource, Debug, Clone, Default, PartialEq)]
pub struct SafeStop {
    /// The first fault, as `source: reason`; `None` while the run is fine.
    pub reason: Option<String>,
    /// Application time it latched, s.
    pub since_s: Option<f64>,
}

impl SafeStop {
    /// A fault has stopped the run.
    pub fn is_stopped(&self) -> bool {
        self.reason.is_some()
    }
}

/// Latches the first fault and, once latched, closes the pump's valves.
pub(crate) fn stop_on_fault(
    mut stop: ResMut<SafeStop>,
    mut faults: MessageReader<Fault>,
    clock: Res<Clock>,
    mut pump: Query<&mut PumpCommand, With<Gripper>>,
) {
    if let Some(first) = faults.read().next()
        && stop.reason.is_none()
    {
        stop.reason = Some(format!("{}: {}", first.source, first.reason));
        stop.since_s = Some(clock.now_s);
    }
    if !stop.is_stopped() {
        return;
    }
    for mut valves in &mut pump {
        *valves = PumpCommand::Hold;
    }
}
