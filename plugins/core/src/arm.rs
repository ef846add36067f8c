//! The arm: measured pose and commanded motion, in the robot base frame.

use bevy_ecs::prelude::*;
use serde::{Deserialize, Serialize};

/// Marker for the arm entity; spawning it adds [`ArmPose`] and [`ArmCommand`].
#[derive(Component, Debug, Default, Clone, Copy)]
#[require(ArmPose, ArmCommand)]
pub struct Arm;

/// A tool pose of a 4-axis arm: position of the palm apex in the robot base frame (mm) and
/// rotation about the vertical axis (degrees, counter-clockwise seen from above). Read
/// refusing unknown fields: a typo `yaww:` in a scene is an error naming it, not a yaw of 0.
#[derive(Debug, Default, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Pose {
    /// mm, robot base frame.
    pub x: f64,
    /// mm, robot base frame.
    pub y: f64,
    /// mm, robot base frame (up is +z).
    pub z: f64,
    /// degrees about +z.
    pub yaw: f64,
}

impl Pose {
    /// A pose from its four coordinates (mm, mm, mm, degrees).
    pub const fn new(x: f64, y: f64, z: f64, yaw: f64) -> Self {
        Self { x, y, z, yaw }
    }

    /// This pose moved by (`dx`, `dy`, `dz`) mm given in its own palm frame (x, y along the
    /// robot base x, y rotated by this pose's yaw; z up), yaw unchanged.
    pub fn moved_in_palm_frame(&self, dx: f64, dy: f64, dz: f64) -> Self {
        let (s, c) = self.yaw.to_radians().sin_cos();
        Self {
            x: self.x + c * dx - s * dy,
            y: self.y + s * dx + c * dy,
            z: self.z + dz,
            yaw: self.yaw,
        }
    }

    /// Horizontal distance to `other`, mm.
    pub fn planar_distance(&self, other: &Pose) -> f64 {
        (self.x - other.x).hypot(self.y - other.y)
    }
}

/// The arm's measured tool pose (from the simulator or the robot's feedback).
#[derive(Component, Debug, Default, Clone, Copy, PartialEq)]
pub struct ArmPose(pub Pose);

/// The motion the strategy wants now. `target: None` means hold still where you are.
#[derive(Component, Debug, Default, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ArmCommand {
    /// Where to go (robot base frame), or `None` to stop and hold.
    pub target: Option<Pose>,
    /// Linear speed limit for this motion, mm/s.
    pub speed_mm_s: f64,
}

impl ArmCommand {
    /// Move towards `target` at no more than `speed_mm_s`.
    pub fn move_to(target: Pose, speed_mm_s: f64) -> Self {
        Self {
            target: Some(target),
            speed_mm_s,
        }
    }

    /// Stop and hold the current pose.
    pub fn stop() -> Self {
        Self::default()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn palm_frame_offsets_turn_with_the_yaw() {
        let p = Pose::new(100.0, 50.0, 20.0, 90.0).moved_in_palm_frame(10.0, 0.0, -2.0);
        assert!((p.x - 100.0).abs() < 1e-9 && (p.y - 60.0).abs() < 1e-9);
        assert_eq!((p.z, p.yaw), (18.0, 90.0));
        assert!((p.planar_distance(&Pose::new(100.0, 50.0, 0.0, 0.0)) - 10.0).abs() < 1e-9);
    }
}
