//! A re-touch: lift the palm off the object, then move and turn at the lifted height. The
//! descent back onto the object (until contact, so the palm never presses deeper than a
//! touch wherever the surface lies) is the contact plugin's; these are only the waypoints.

use tacpalm_core::Pose;

/// The waypoints (robot base frame) that take the palm from `from` to above `to`'s x, y and
/// yaw without dragging the skin over the object: up by `lift_mm`, then across (turning on
/// the way) at that height. `to.z` is ignored; a descent until contact follows.
pub fn retouch(from: &Pose, to: &Pose, lift_mm: f64) -> [Pose; 2] {
    let up = Pose {
        z: from.z + lift_mm,
        ..*from
    };
    let across = Pose {
        x: to.x,
        y: to.y,
        yaw: to.yaw,
        ..up
    };
    [up, across]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lifts_then_moves_and_turns_at_the_lifted_height() {
        let from = Pose::new(200.0, 0.0, 40.0, 10.0);
        let to = Pose::new(210.0, 5.0, -99.0, 30.0);
        let [up, across] = retouch(&from, &to, 8.0);
        assert_eq!(up, Pose::new(200.0, 0.0, 48.0, 10.0));
        assert_eq!(across, Pose::new(210.0, 5.0, 48.0, 30.0));
    }
}
