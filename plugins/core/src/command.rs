//! The arm's one owner: plugins send [`ArmIntent`]s, and one system turns the frame's intents
//! into its one [`ArmCommand`], by a fixed priority — the safe stop, then the depth limit,
//! then the contact descent, then the strategy.

use bevy_ecs::prelude::*;

use crate::{Arm, ArmCommand, DepthLimit, Pose, SafeStop};

/// Who asks the arm to move, in priority order: when both ask in one frame, the first wins.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum ArmRequester {
    /// The contact plugin's descent (lower until contact, press on, stop).
    Contact,
    /// The strategy (waypoints, servoing, the grasp's moves).
    Strategy,
}

/// A request for the arm's motion from this frame on; it holds until a later intent replaces
/// it. Read only by the arm's one owner, which writes [`ArmCommand`] in
/// `TacPalmSet::Command`.
#[derive(Message, Debug, Clone, Copy, PartialEq)]
pub struct ArmIntent {
    /// Who asks.
    pub by: ArmRequester,
    /// What it asks for (robot base frame, mm/s); `target: None` stops the arm.
    pub command: ArmCommand,
}

impl ArmIntent {
    /// The contact plugin asks for `command`.
    pub fn contact(command: ArmCommand) -> Self {
        Self {
            by: ArmRequester::Contact,
            command,
        }
    }

    /// The strategy asks for `command`.
    pub fn strategy(command: ArmCommand) -> Self {
        Self {
            by: ArmRequester::Strategy,
            command,
        }
    }
}

/// The frame's command: the highest-priority intent of the frame (the last one, where a
/// requester asked twice), else the command held from earlier frames; its target no lower than
/// `limit`; and a stop once the safe stop has latched.
pub fn resolve_arm_command(
    held: ArmCommand,
    intents: impl IntoIterator<Item = ArmIntent>,
    limit: &DepthLimit,
    stop: &SafeStop,
) -> ArmCommand {
    bounded(chosen_command(intents).unwrap_or(held), limit, stop)
}

/// The command of the highest-priority intent (the last one, where a requester asked twice);
/// `None` without intents.
fn chosen_command(intents: impl IntoIterator<Item = ArmIntent>) -> Option<ArmCommand> {
    let mut chosen: Option<ArmIntent> = None;
    for intent in intents {
        if chosen.is_none_or(|c| intent.by <= c.by) {
            chosen = Some(intent);
        }
    }
    chosen.map(|c| c.command)
}

/// `command` within the safety rules: a stop once the safe stop has latched, else its target
/// no lower than `limit`.
fn bounded(mut command: ArmCommand, limit: &DepthLimit, stop: &SafeStop) -> ArmCommand {
    if stop.is_stopped() {
        return if command.target.is_some() {
            ArmCommand::stop()
        } else {
            command
        };
    }
    if let Some(target) = command.target
        && target.z < limit.lowest_z_mm
    {
        command.target = Some(Pose {
            z: limit.lowest_z_mm,
            ..target
        });
    }
    command
}

/// The arm's one owner: makes this frame's [`ArmCommand`] from the frame's intents (see
/// [`resolve_arm_command`]); warns once per command the depth limit clamps.
pub(crate) fn command_arm(
    mut intents: MessageReader<ArmIntent>,
    limit: Res<DepthLimit>,
    stop: Res<SafeStop>,
    mut arm: Query<&mut ArmCommand, With<Arm>>,
    mut warned_for: Local<Option<f64>>,
) {
    let chosen = chosen_command(intents.read().copied());
    for mut command in &mut arm {
        let asked = chosen.unwrap_or(*command);
        let next = bounded(asked, &limit, &stop);
        if let (Some(a), Some(n)) = (asked.target, next.target)
            && a.z != n.z
            && *warned_for != Some(a.z)
        {
            tracing::warn!(
                asked = a.z,
                allowed = n.z,
                "command clamped by the indentation limit"
            );
            *warned_for = Some(a.z);
        }
        if *command != next {
            *command = next;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn to(z: f64) -> ArmCommand {
        ArmCommand::move_to(Pose::new(300.0, 0.0, z, 0.0), 5.0)
    }

    fn limit(lowest_z_mm: f64) -> DepthLimit {
        DepthLimit {
            lowest_z_mm,
            ..DepthLimit::default()
        }
    }

    fn stopped() -> SafeStop {
        SafeStop {
            reason: Some("test: a fault".into()),
            since_s: Some(1.0),
        }
    }

    #[test]
    fn contact_outranks_the_strategy_whatever_the_order() {
        let free = DepthLimit::default();
        let ok = SafeStop::default();
        let both = [ArmIntent::strategy(to(10.0)), ArmIntent::contact(to(-5.0))];
        assert_eq!(resolve_arm_command(to(0.0), both, &free, &ok), to(-5.0));
        let reversed = [ArmIntent::contact(to(-5.0)), ArmIntent::strategy(to(10.0))];
        assert_eq!(resolve_arm_command(to(0.0), reversed, &free, &ok), to(-5.0));
        let twice = [ArmIntent::strategy(to(1.0)), ArmIntent::strategy(to(2.0))];
        assert_eq!(resolve_arm_command(to(0.0), twice, &free, &ok), to(2.0));
    }

    #[test]
    fn without_intents_the_held_command_stays() {
        let free = DepthLimit::default();
        let held = to(7.0);
        assert_eq!(
            resolve_arm_command(held, [], &free, &SafeStop::default()),
            held
        );
    }

    #[test]
    fn the_depth_limit_clamps_any_requester_and_the_held_command() {
        let ok = SafeStop::default();
        let clamped =
            resolve_arm_command(to(0.0), [ArmIntent::contact(to(-50.0))], &limit(-20.0), &ok);
        assert_eq!(clamped, to(-20.0));
        assert_eq!(
            resolve_arm_command(to(-30.0), [], &limit(-20.0), &ok),
            to(-20.0)
        );
        assert_eq!(
            resolve_arm_command(to(-10.0), [], &limit(-20.0), &ok),
            to(-10.0)
        );
    }

    #[test]
    fn the_safe_stop_outranks_everything() {
        let free = DepthLimit::default();
        let asked = [ArmIntent::contact(to(-5.0)), ArmIntent::strategy(to(5.0))];
        let command = resolve_arm_command(to(0.0), asked, &free, &stopped());
        assert_eq!(command, ArmCommand::stop());
        assert_eq!(
            resolve_arm_command(to(0.0), [], &free, &stopped()),
            ArmCommand::stop()
        );
    }
}
