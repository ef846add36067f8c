//! The MG400's joint angles for a tool pose and back, for `GetAngle()`, `JointMovJ`,
//! `RelJointMovJ`, `PositiveSolution`, `InverseSolution` and the feedback's joint fields.
//!
//! An approximation, not Dobot's calibrated model (which the protocol documents do not
//! publish): J1 turns the arm about the base axis; the rear arm (J2, from vertical, forward
//! positive) and the forearm (J3, from horizontal, downward positive) are two 175 mm links
//! whose parallelogram keeps the flange level; the J2 axis sits 43 mm out from the base
//! axis and the tool point 66 mm beyond the forearm's end and 57 mm below it; the tool's r
//! is J1 + J4. Link lengths and offsets are the ones of the MG400 model in the third-party
//! `HarvestX/MG400_Mock` (`app/src/utilities/specification_mg400.py`); joint ranges are
//! the MG400's published ones. At all joints 0 the tool is at (284, 0, 118) mm.

use crate::command::ToolPose;

/// Rear arm and forearm length, mm.
const LINK_MM: f64 = 175.0;
/// From the base axis to the J2 axis, mm.
const SHOULDER_OUT_MM: f64 = 43.0;
/// From the forearm's end to the tool point: out, and up (negative: below), mm.
const TOOL_OUT_MM: f64 = 66.0;
const TOOL_UP_MM: f64 = -57.0;

/// Joint ranges, degrees: J1 to J4.
pub const JOINT_RANGE_DEG: [(f64, f64); 4] = [
    (-160.0, 160.0),
    (-25.0, 85.0),
    (-25.0, 105.0),
    (-360.0, 360.0),
];

/// The tool pose at joint angles `j` (degrees).
pub fn forward(j: [f64; 4]) -> ToolPose {
    let (a, b) = (j[1].to_radians(), j[2].to_radians());
    let out = SHOULDER_OUT_MM + LINK_MM * a.sin() + LINK_MM * b.cos() + TOOL_OUT_MM;
    let z = LINK_MM * a.cos() - LINK_MM * b.sin() + TOOL_UP_MM;
    let turn = j[0].to_radians();
    ToolPose {
        x: out * turn.cos(),
        y: out * turn.sin(),
        z,
        r: j[0] + j[3],
    }
}

/// The joint angles (degrees) that put the tool at `p`, elbow up; `None` if the arm cannot
/// reach that far. Joint ranges are not checked (see [`in_range`]).
pub fn inverse(p: ToolPose) -> Option<[f64; 4]> {
    let j1 = p.y.atan2(p.x).to_degrees();
    let u = p.x.hypot(p.y) - SHOULDER_OUT_MM - TOOL_OUT_MM;
    let v = p.z - TOOL_UP_MM;
    let d = u.hypot(v);
    if !d.is_finite() || d > 2.0 * LINK_MM {
        return None;
    }
    // Two equal links: the sum points along `phi`; each leans `half` off it.
    let phi = v.atan2(u);
    let half = (d / (2.0 * LINK_MM)).acos();
    let rear_from_horizontal = phi + half;
    let fore_from_horizontal = phi - half;
    let j2 = 90.0 - rear_from_horizontal.to_degrees();
    let j3 = -fore_from_horizontal.to_degrees();
    Some([j1, j2, j3, p.r - j1])
}

/// The joint angles for `p` as `GetAngle()` reports them: the nearest reachable ones if the
/// pose lies beyond reach (the fake's workspace keeps it within).
pub fn angles(p: ToolPose) -> [f64; 4] {
    inverse(p).unwrap_or_else(|| {
        let reach = 2.0 * LINK_MM + SHOULDER_OUT_MM + TOOL_OUT_MM;
        let j1 = p.y.atan2(p.x).to_degrees();
        let v = p.z - TOOL_UP_MM;
        let lean = v.atan2(reach).to_degrees();
        [j1, 90.0 - lean, -lean, p.r - j1]
    })
}

/// `Err(k)` with the first joint (from 1) outside its range.
pub fn in_range(j: [f64; 4]) -> Result<(), usize> {
    match (0..4).find(|&k| !(JOINT_RANGE_DEG[k].0..=JOINT_RANGE_DEG[k].1).contains(&j[k])) {
        Some(k) => Err(k + 1),
        None => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: ToolPose, b: ToolPose) -> bool {
        (a.x - b.x).abs() < 1e-6
            && (a.y - b.y).abs() < 1e-6
            && (a.z - b.z).abs() < 1e-6
            && (a.r - b.r).abs() < 1e-6
    }

    #[test]
    fn zero_joints_and_round_trips_over_the_workspace() {
        let zero = forward([0.0; 4]);
        assert!(close(
            zero,
            ToolPose {
                x: 284.0,
                y: 0.0,
                z: 118.0,
                r: 0.0
            }
        ));
        let j = inverse(zero).unwrap();
        assert!(j.iter().all(|a| a.abs() < 1e-9), "{j:?}");
        // Within 400 mm of the base axis and between z −150 and 100 mm, every point is
        // reached, and the angles take the tool back there.
        for x in [170.0, 250.0, 300.0, 380.0] {
            for y in [-100.0, 0.0, 60.0] {
                for z in [-150.0, -41.5, 0.0, 100.0] {
                    let p = ToolPose { x, y, z, r: 30.0 };
                    let j = inverse(p).expect("within reach");
                    assert!(close(forward(j), p), "{p:?} -> {j:?}");
                }
            }
        }
        assert!(inverse(ToolPose { x: 900.0, ..zero }).is_none());
    }

    #[test]
    fn ranges_name_the_joint() {
        assert_eq!(in_range([0.0, 0.0, 0.0, 0.0]), Ok(()));
        assert_eq!(in_range([0.0, 90.0, 0.0, 0.0]), Err(2));
        assert_eq!(in_range([170.0, 0.0, 0.0, 0.0]), Err(1));
        let far = angles(ToolPose {
            x: 900.0,
            y: 0.0,
            z: -57.0,
            r: 0.0,
        });
        assert!(
            (far[1] - 90.0).abs() < 1e-9 && far[2].abs() < 1e-9,
            "{far:?}"
        );
    }
}
