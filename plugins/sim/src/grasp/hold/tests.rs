use super::*;

fn object(family: Family, size: f64, body: Pose2, indentation_mm: f64) -> ObjectInHand {
    let spec = ObjectSpec::new(family, size).unwrap();
    ObjectInHand {
        spec,
        mass_g: spec.mass_g(),
        body,
        indentation_mm,
    }
}

fn at(x: f64, y: f64, yaw_deg: f64) -> Pose2 {
    Pose2 { x, y, yaw_deg }
}

const TWO: [f64; 2] = [90.0, 270.0];

#[test]
fn closing_fingers_centre_an_object_along_the_closing_axis_when_nothing_holds_it() {
    let model = FingerModel::default();
    let support = SupportModel::default();
    let p = [30.0, 30.0];
    let fingers = Fingers {
        model: &model,
        slots_deg: &TWO,
        pressures_kpa: &p,
    };
    // 8 mm off along the closing axis, palm not touching: the fingers push it to the middle.
    let mut o = object(Family::Hemisphere, 45.0, at(0.0, 8.0, 0.0), -1.0);
    let moved = settle(&fingers, &support, &mut o, Support::Table);
    assert!(o.body.y.abs() < 1.0 && (moved - 8.0).abs() < 1.0, "{o:?}");
    // Pressed hard by the palm, friction keeps it where it is.
    let mut o = object(Family::Hemisphere, 45.0, at(0.0, 8.0, 0.0), 4.0);
    let stiff = SupportModel {
        palm_stiffness_n_per_mm: 5.0,
        ..support
    };
    settle(&fingers, &stiff, &mut o, Support::Table);
    assert!((o.body.y - 8.0).abs() < 1e-9, "{o:?}");
    // On a peg it moves at most the clearance.
    let mut o = object(Family::Hemisphere, 45.0, at(0.0, 8.0, 0.0), -1.0);
    let peg = Support::Peg {
        clearance_mm: 0.5,
        centred: o.body,
    };
    let moved = settle(&fingers, &support, &mut o, peg);
    assert!(moved <= 0.5 + 1e-9);
}

#[test]
fn a_light_centred_cylinder_hangs_and_a_heavy_box_sinks_out_at_low_pressure() {
    let model = FingerModel::default();
    let support = SupportModel::default();
    let p = [40.0, 40.0];
    let fingers = Fingers {
        model: &model,
        slots_deg: &TWO,
        pressures_kpa: &p,
    };
    // Lying cylinder across the fingers (axis along the palm's x): wrapped below its axis.
    let mut o = object(Family::LateralCylinder, 35.0, at(0.0, 0.0, 0.0), 2.0);
    for _ in 0..150 {
        hold_step(&fingers, &support, &mut o, 0.0, 1.0 / 30.0, 5.0, false).unwrap();
    }
    assert!(o.indentation_mm > 0.0, "{o:?}");
    // A 250 g box squeezed on its flat sides: friction cannot carry it.
    let mut o = object(Family::Cuboid, 40.0, at(0.0, 0.0, 90.0), 3.0);
    o.mass_g = 250.0;
    assert!(fingers.on(&o.spec, o.body, 3.0).pushing().count() == 2);
    let fell = (0..300)
        .find_map(|_| hold_step(&fingers, &support, &mut o, 0.0, 1.0 / 30.0, 5.0, false).err());
    assert!(fell.is_some(), "{o:?}");
}

#[test]
fn an_object_far_off_the_grip_axis_swings_out_unless_the_palm_pins_it() {
    let model = FingerModel::default();
    let support = SupportModel::default();
    let p = [30.0, 30.0];
    let fingers = Fingers {
        model: &model,
        slots_deg: &TWO,
        pressures_kpa: &p,
    };
    // A 90 mm egg with its long axis along the closing axis, 12 mm off it.
    let mut free = object(Family::Ellipsoid, 90.0, at(12.0, 0.0, 0.0), -2.0);
    assert_eq!(
        hold_step(&fingers, &support, &mut free, 0.0, 0.01, 5.0, false),
        Err(FallCause::SwungOut)
    );
    let mut pressed = object(Family::Ellipsoid, 90.0, at(2.0, 0.0, 0.0), 3.0);
    assert!(hold_step(&fingers, &support, &mut pressed, 0.0, 0.01, 5.0, false).is_ok());
}

#[test]
fn tightening_presses_a_sunk_object_back_into_the_palm_and_holding_does_not() {
    let model = FingerModel::default();
    let support = SupportModel::default();
    let egg = |indentation| object(Family::Ellipsoid, 70.0, at(0.0, 0.0, 90.0), indentation);
    let hold = |kpa: f64, o: &mut ObjectInHand, tightening: bool, steps: usize| {
        let p = [kpa, kpa];
        let fingers = Fingers {
            model: &model,
            slots_deg: &TWO,
            pressures_kpa: &p,
        };
        for _ in 0..steps {
            hold_step(&fingers, &support, o, 0.0, 1.0 / 30.0, 5.0, tightening).unwrap();
        }
    };
    // Lifted at 3 mm, held at 25 kPa, it sinks (if at all) until friction carries it.
    let mut o = egg(3.0);
    hold(25.0, &mut o, false, 300);
    let sunk = o.indentation_mm;
    assert!(sunk <= 3.0, "{o:?}");
    // Held at the same pressure, it stays there.
    hold(25.0, &mut o, false, 30);
    assert!((o.indentation_mm - sunk).abs() < 1e-9);
    // Each step of a tightening presses it deeper, and deeper still the harder it squeezes.
    let mut depths = Vec::new();
    for kpa in [25.5, 26.0, 26.5] {
        hold(kpa, &mut o, true, 1);
        hold(kpa, &mut o, false, 30);
        depths.push(o.indentation_mm);
    }
    assert!(
        depths[0] > sunk && depths[1] > depths[0] && depths[2] > depths[1],
        "{sunk} → {depths:?}"
    );
    // Never deeper than the skin allows.
    hold(60.0, &mut o, true, 1);
    assert!(o.indentation_mm <= 5.0);
}

/// The paper measured its real palm (§V.A, Fig. 9, a Nano 17 under objects of several
/// shapes): "the maximum normal force is less than 8 N when the contact depth reaches 5 mm".
/// The default palm must push no harder than that at the skin's full 5 mm.
#[test]
fn the_default_palm_pushes_less_than_the_papers_measured_8_n_at_5_mm() {
    let force_at_5_mm = SupportModel::default().palm_stiffness_n_per_mm * 5.0;
    assert!(force_at_5_mm < 8.0, "{force_at_5_mm} N at 5 mm");
}
