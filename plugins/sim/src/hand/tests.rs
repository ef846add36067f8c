use super::*;
use crate::objects::{Family, ObjectSpec, Pose2};
use crate::render::CameraModel;
use crate::skin::SkinModel;

fn world_with(family: Family, size: f64, palm: &Pose, feature: Pose2) -> World {
    let spec = ObjectSpec::new(family, size).unwrap();
    let placed = PlacedObject::with_feature_at(spec, palm, feature);
    World::new(
        -100.0,
        Some(placed),
        SkinModel::default(),
        CameraModel::with_resolution(64, 64),
        3,
    )
    .unwrap()
}

/// Presses the palm `depth` mm into the object, closes for `close_s`, lifts by `lift` mm
/// over 1 s and holds for `hold_s`; returns the hand and world.
fn grasp_and_lift(world: &mut World, palm: Pose, depth: f64, close_s: f64, hold_s: f64) -> Hand {
    let dt = 1.0 / 30.0;
    let z = world.palm_z_for_depth(&palm, depth).unwrap();
    let mut palm = Pose { z, ..palm };
    let mut hand = Hand::new(HandModel::default(), vec![90.0, 270.0], 9);
    let mut t = 0.0;
    let mut run = |hand: &mut Hand, world: &mut World, palm: &Pose, valves, secs: f64| {
        for _ in 0..(secs / dt) as usize {
            t += dt;
            hand.step(world, palm, valves, dt, t);
        }
    };
    run(&mut hand, world, &palm, PumpCommand::Inflate, close_s);
    run(&mut hand, world, &palm, PumpCommand::Hold, 0.2);
    for _ in 0..30 {
        palm.z += 1.0;
        run(&mut hand, world, &palm, PumpCommand::Hold, dt);
    }
    run(&mut hand, world, &palm, PumpCommand::Hold, hold_s);
    hand
}

#[test]
fn fingers_differ_in_pressure_and_a_centred_cylinder_is_lifted_with_the_palm() {
    let palm = Pose::new(300.0, 0.0, 0.0, 0.0);
    let feature = Pose2 {
        x: 0.0,
        y: 0.0,
        yaw_deg: 0.0,
    };
    let mut world = world_with(Family::LateralCylinder, 35.0, &palm, feature);
    let hand = grasp_and_lift(&mut world, palm, 3.0, 1.2, 2.0);
    let p = hand.pressures_kpa();
    assert!(p[0] > 20.0 && (p[0] - p[1]).abs() > 0.1, "{p:?}");
    assert!(matches!(hand.grip, Grip::Carried(_)), "{:?}", hand.grip);
    assert!(world.lift_mm() > 25.0, "{}", world.lift_mm());
}

#[test]
fn fingers_that_barely_close_leave_the_object_on_the_table() {
    let palm = Pose::new(300.0, 0.0, 0.0, 0.0);
    let feature = Pose2 {
        x: 0.0,
        y: 0.0,
        yaw_deg: 0.0,
    };
    let mut world = world_with(Family::LateralCylinder, 35.0, &palm, feature);
    let hand = grasp_and_lift(&mut world, palm, 3.0, 0.2, 0.5);
    assert_eq!(hand.grip, Grip::Free);
    assert_eq!(world.lift_mm(), 0.0);
}
