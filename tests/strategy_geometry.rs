//! The strategy's frame conventions against the synthetic world's geometry: fed perfect
//! estimates (the world's truth, which only a test may read), the curved-top servo lands on
//! the top centre with the long axis along the palm's x axis, and the tapping exploration
//! measures every test box and rim exactly and stops in the middle of it (with or without
//! the cross pass).

use tacpalm_core::{DEFAULT_CLOSING_AXIS_DEG, Pose, wrap_deg};
use tacpalm_sim::objects::{Family, ObjectSpec, Pose2};
use tacpalm_sim::{PlacedObject, SimConfig, World};
use tacpalm_strategy::{
    CurvedEstimate, EdgeEstimate, EdgeExplorer, ExploreStep, ServoConfig, ServoStep, TapConfig,
    servo_step,
};

fn world_with(spec: ObjectSpec, palm: &Pose, feature: Pose2) -> World {
    let sim = SimConfig::default();
    let placed = PlacedObject::with_feature_at(spec, palm, feature);
    World::new(sim.table_z_mm, Some(placed), sim.skin, sim.camera, 0).expect("a world")
}

fn truth(world: &mut World, palm: &Pose) -> Pose2 {
    world.contact(palm).relative_pose.expect("an object")
}

#[test]
fn the_servo_lands_on_curved_tops_in_one_adjustment() {
    let palm = Pose::new(250.0, -20.0, 60.0, 25.0);
    for (family, feature) in [
        (
            Family::Ellipsoid,
            Pose2 {
                x: 7.0,
                y: -9.0,
                yaw_deg: 63.0,
            },
        ),
        (
            Family::Ellipsoid,
            Pose2 {
                x: -11.0,
                y: 4.0,
                yaw_deg: -88.0,
            },
        ),
        (
            Family::LateralCylinder,
            Pose2 {
                x: 0.0,
                y: 10.0,
                yaw_deg: -40.0,
            },
        ),
        (
            Family::Hemisphere,
            Pose2 {
                x: -6.0,
                y: -6.0,
                yaw_deg: 0.0,
            },
        ),
    ] {
        let spec = ObjectSpec::new(family, 70.0).expect("a valid object");
        let mut world = world_with(spec, &palm, feature);
        let seen = truth(&mut world, &palm);
        let estimate = CurvedEstimate {
            x_mm: (family != Family::LateralCylinder).then_some(seen.x),
            y_mm: Some(seen.y),
            yaw_deg: (family != Family::Hemisphere).then_some(seen.yaw_deg),
        };
        let config = ServoConfig::default();
        let Ok(ServoStep::Adjust(moves)) =
            servo_step(&palm, &estimate, 0, DEFAULT_CLOSING_AXIS_DEG, &config)
        else {
            panic!("{family:?}: expected an adjustment");
        };
        let after = truth(&mut world, &moves[1]);
        // (The cylinder starts with X = 0: its X runs along the axis and is not estimated.)
        assert!(
            after.x.abs() < 1e-9 && after.y.abs() < 1e-9,
            "{family:?}: {after:?}"
        );
        assert!(
            wrap_deg(after.yaw_deg, 180.0).abs() < 1e-9,
            "{family:?}: {after:?}"
        );
    }
}

#[test]
fn tapping_measures_test_boxes_and_rims_and_centres_the_palm() {
    let starts = [
        Pose2 {
            x: 30.0,
            y: 5.0,
            yaw_deg: 20.0,
        },
        Pose2 {
            x: 5.0,
            y: -3.0,
            yaw_deg: -135.0,
        },
        Pose2 {
            x: -9.0,
            y: 0.0,
            yaw_deg: 100.0,
        },
    ];
    // With the cross pass a box is left after a tap along its length (the truth here has no
    // short edges, so that tap is flat) and grasped where the paper's pass would.
    for (family, size, cross_pass) in [
        (Family::Cuboid, 40.0, false),
        (Family::Cuboid, 60.0, false),
        (Family::Cuboid, 80.0, false),
        (Family::Cuboid, 40.0, true),
        (Family::Cuboid, 80.0, true),
        (Family::CurvedEdge, 60.0, false),
        (Family::CurvedEdge, 80.0, false),
        (Family::CurvedEdge, 60.0, true),
        (Family::CurvedEdge, 80.0, true),
    ] {
        let spec = ObjectSpec::new(family, size).expect("a valid object");
        let config = TapConfig {
            cross_pass,
            ..TapConfig::default()
        };
        for feature in starts {
            if feature.x > size / 2.0 {
                continue;
            }
            let palm = Pose::new(260.0, 10.0, 60.0, -15.0);
            let mut world = world_with(spec, &palm, feature);
            let mut explorer = EdgeExplorer::new(config, DEFAULT_CLOSING_AXIS_DEG);
            let mut arm = palm;
            let (grasp, width) = loop {
                let seen = truth(&mut world, &arm);
                let estimate = EdgeEstimate {
                    x_mm: seen.x,
                    yaw_deg: seen.yaw_deg,
                    flat_top: seen.x.abs() > 12.0,
                };
                match explorer.on_estimate(&arm, &estimate).expect("explores") {
                    ExploreStep::Tap(moves) => arm = moves[1],
                    ExploreStep::Grasp {
                        moves, width_mm, ..
                    } => break (moves[1], width_mm),
                }
            };
            let name = spec.name();
            assert!(
                (width - size).abs() < 1e-6,
                "{name} from {feature:?}: width {width}"
            );
            // In the middle: both edges equally far, half the width away.
            let at = truth(&mut world, &grasp);
            assert!(
                (at.x - size / 2.0).abs() < 1e-6,
                "{name} from {feature:?}: {at:?}"
            );
            // A box's fingers (closing along the palm's y axis) close across its long edges,
            // whose normal is the box's yaw; any direction is across a rim's centre.
            if family == Family::Cuboid {
                let object = world.object().expect("an object");
                let off = wrap_deg(grasp.yaw + 90.0 - object.yaw_deg, 180.0);
                assert!(
                    off.abs() < 1e-6,
                    "{name} from {feature:?}: fingers {off}° off"
                );
            }
        }
    }
}
