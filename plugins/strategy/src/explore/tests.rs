use super::*;
use tacpalm_core::DEFAULT_CLOSING_AXIS_DEG as AXIS;

/// A long box seen from above: the strip between two parallel edges `width` apart; edge A at
/// p·n = `a` with outward normal n (at `normal_deg`, robot base frame), edge B at p·n = a − W.
struct Strip {
    normal_deg: f64,
    a: f64,
    width: f64,
}

impl Strip {
    /// The perfect edge estimate at palm pose `arm`.
    fn estimate(&self, arm: &Pose) -> EdgeEstimate {
        let (s, c) = self.normal_deg.to_radians().sin_cos();
        let along = arm.x * c + arm.y * s;
        let (to_a, to_b) = (self.a - along, along - (self.a - self.width));
        let (x_mm, normal) = if to_a <= to_b {
            (to_a, self.normal_deg)
        } else {
            (to_b, self.normal_deg + 180.0)
        };
        EdgeEstimate {
            x_mm,
            yaw_deg: wrap_deg(normal - arm.yaw, 360.0),
            flat_top: x_mm.abs() > 12.0,
        }
    }

    /// Where the palm centre lies across the strip, mm in from edge A.
    fn depth(&self, arm: &Pose) -> f64 {
        let (s, c) = self.normal_deg.to_radians().sin_cos();
        self.a - (arm.x * c + arm.y * s)
    }
}

/// Where an exploration ended: the grasp pose, the width it measured (and the first pass's
/// chord, on a rim), and the touches it took.
struct Ended {
    grasp: Pose,
    width_mm: f64,
    chord_mm: Option<f64>,
    touches: usize,
}

/// Runs the exploration from `start` with the estimates `seen` gives at each palm pose; each
/// tap's descent lands back at the start's height.
fn explore_with(
    config: TapConfig,
    start: Pose,
    seen: impl Fn(&Pose) -> EdgeEstimate,
) -> Result<Ended, StrategyError> {
    let mut explorer = EdgeExplorer::new(config, AXIS);
    let mut arm = start;
    for touches in 1..=40 {
        match explorer.on_estimate(&arm, &seen(&arm))? {
            ExploreStep::Tap([_, above]) => {
                arm = Pose {
                    z: start.z,
                    ..above
                }
            }
            ExploreStep::Grasp {
                moves,
                width_mm,
                chord_mm,
            } => {
                return Ok(Ended {
                    grasp: moves[1],
                    width_mm,
                    chord_mm,
                    touches,
                });
            }
        }
    }
    panic!("the exploration never ended");
}

/// Runs the exploration across `strip` from `start` with perfect estimates.
fn explore(strip: &Strip, start: Pose, config: TapConfig) -> Result<Ended, StrategyError> {
    explore_with(config, start, |arm| strip.estimate(arm))
}

#[test]
fn the_adjustment_angle_is_arctan_tan_yaw() {
    for yaw in [-170.0, -120.0, -60.0, -5.0, 0.0, 30.0, 89.0, 135.0, 179.0] {
        let want = f64::atan(f64::tan(f64::to_radians(yaw))).to_degrees();
        assert!((adjustment_angle_deg(yaw) - want).abs() < 1e-9, "yaw {yaw}");
    }
}

#[test]
fn finds_both_edges_measures_the_width_and_centres_the_palm() {
    for (normal_deg, width, start_depth, start_yaw) in [
        (0.0, 60.0, 5.0, 0.0),
        (37.0, 80.0, 40.0, 10.0),
        (-150.0, 40.0, -8.0, -70.0),
        (100.0, 120.0, 70.0, 45.0),
    ] {
        let strip = Strip {
            normal_deg,
            a: 300.0,
            width,
        };
        // Start `start_depth` in from edge A, a little along it.
        let (s, c) = f64::to_radians(normal_deg).sin_cos();
        let along = strip.a - start_depth;
        let start = Pose::new(along * c - 7.0 * s, along * s + 7.0 * c, 40.0, start_yaw);
        let config = TapConfig {
            // Search towards edge A so that the test knows which edge comes first.
            search_direction_deg: normal_deg - start_yaw,
            ..TapConfig::default()
        };
        let ended = explore(&strip, start, config).expect("explores");
        let (grasp, measured) = (ended.grasp, ended.width_mm);
        assert!(
            (measured - width).abs() < 1e-9,
            "width {measured} vs {width}"
        );
        assert!(
            (strip.depth(&grasp) - width / 2.0).abs() < 1e-9,
            "not centred"
        );
        assert_eq!(grasp.z, 48.0, "above the top by `up_mm`");
        // The fingers close along the edge normal (either way round).
        let closing = grasp.yaw + AXIS;
        assert!(
            wrap_deg(closing - normal_deg, 180.0).abs() < 1e-9,
            "closing at {closing}°"
        );
    }
}

#[test]
fn the_first_turn_is_at_most_a_quarter_turn() {
    let strip = Strip {
        normal_deg: 170.0,
        a: 0.0,
        width: 60.0,
    };
    let mut explorer = EdgeExplorer::new(TapConfig::default(), AXIS);
    // Just outside edge A, whose normal is at 170° in the palm frame.
    let arm = Pose::new(-5.0, 0.0, 20.0, 0.0);
    let estimate = strip.estimate(&arm);
    assert!(!estimate.flat_top && (estimate.yaw_deg - 170.0).abs() < 1e-9);
    let Ok(ExploreStep::Tap([_, across])) = explorer.on_estimate(&arm, &estimate) else {
        panic!("expected a tap");
    };
    assert!(
        (across.yaw - -10.0).abs() < 1e-9,
        "turned to {}°",
        across.yaw
    );
}

#[test]
fn gives_up_when_no_edge_comes() {
    let config = TapConfig {
        max_taps: 3,
        ..TapConfig::default()
    };
    let mut explorer = EdgeExplorer::new(config, AXIS);
    let flat = EdgeEstimate {
        x_mm: 30.0,
        yaw_deg: 0.0,
        flat_top: true,
    };
    let mut arm = Pose::default();
    for _ in 0..3 {
        match explorer.on_estimate(&arm, &flat) {
            Ok(ExploreStep::Tap(moves)) => arm = moves[1],
            other => panic!("expected a tap, got {other:?}"),
        }
    }
    assert!((arm.x - 72.0).abs() < 1e-9);
    let err = explorer.on_estimate(&arm, &flat).unwrap_err();
    assert_eq!(
        err,
        StrategyError::NoEdge {
            which: "first",
            taps: 3,
            across_mm: 24.0
        }
    );
    assert!(err.to_string().contains("max_taps"));
}

/// A rim seen from above: a disc of radius `r` at the origin; every estimated edge normal is
/// off by `bias_deg`.
fn rim_estimate(r: f64, bias_deg: f64, arm: &Pose) -> EdgeEstimate {
    let d = arm.x.hypot(arm.y);
    let x_mm = r - d;
    EdgeEstimate {
        x_mm,
        yaw_deg: wrap_deg(arm.y.atan2(arm.x).to_degrees() + bias_deg - arm.yaw, 360.0),
        flat_top: x_mm.abs() > 12.0,
    }
}

/// Explores a 60 mm rim from `start` with normals `bias_deg` off; the grasp pose's distance
/// from the centre, the estimated width and the first pass's chord (if the cross pass took
/// the top for a rim).
fn explore_rim(cross_pass: bool, bias_deg: f64, start: Pose) -> (f64, f64, Option<f64>) {
    let config = TapConfig {
        cross_pass,
        ..TapConfig::default()
    };
    let ended = explore_with(config, start, |arm| rim_estimate(30.0, bias_deg, arm))
        .unwrap_or_else(|e| panic!("{e}"));
    (
        ended.grasp.x.hypot(ended.grasp.y),
        ended.width_mm,
        ended.chord_mm,
    )
}

#[test]
fn the_cross_pass_finds_a_rims_centre_despite_a_biased_normal() {
    let start = Pose::new(22.0, 5.0, 0.0, 30.0);
    // The first touch already sees the edge; tapping from there along a normal 8° off puts
    // the chord |start| · sin 8° ≈ 3.1 mm off the centre.
    let (paper, paper_width, none) = explore_rim(false, 8.0, start);
    let want = 22f64.hypot(5.0) * 8f64.to_radians().sin();
    assert!((paper - want).abs() < 1e-3, "{paper} vs {want}");
    assert_eq!(none, None);
    // (The edges' distances are radial, not along the biased taps: a little error remains.)
    let (crossed, width, chord) = explore_rim(true, 8.0, start);
    assert!(crossed < 0.1, "{crossed}");
    // At the centre the fingers close across the diameter, not the first pass's chord.
    let chord = chord.expect("a rim");
    assert!(
        (chord - paper_width).abs() < 1e-9,
        "{chord} vs {paper_width}"
    );
    assert!((width - 60.0).abs() < 0.2, "{width}");
    assert!(chord < width - 0.2, "chord {chord}, diameter {width}");
}

#[test]
fn a_chord_further_off_than_the_tolerance_is_no_rim() {
    // 20° off: the chord lies 22.6 · sin 20° ≈ 7.7 mm from the centre, past the 5 mm a rim's
    // may; the cross pass leaves it where the paper's pass ends.
    let start = Pose::new(22.0, 5.0, 0.0, 30.0);
    let (paper, paper_width, _) = explore_rim(false, 20.0, start);
    let (crossed, width, chord) = explore_rim(true, 20.0, start);
    assert_eq!(chord, None);
    assert_eq!(width, paper_width);
    assert!((crossed - paper).abs() < 1e-9, "{crossed} vs {paper}");
}

/// A box seen from above: `width` across its normal at 0° (robot base frame x), `length`
/// along y, centred at the origin; the perfect estimate of its nearest edge.
fn box_estimate(width: f64, length: f64, arm: &Pose) -> EdgeEstimate {
    // Inside: the nearest side; outside (a negative distance): the side overshot most.
    let sides = [
        (width / 2.0 - arm.x, 0.0),
        (width / 2.0 + arm.x, 180.0),
        (length / 2.0 - arm.y, 90.0),
        (length / 2.0 + arm.y, -90.0),
    ];
    let (x_mm, normal) = sides
        .into_iter()
        .min_by(|a, b| a.0.total_cmp(&b.0))
        .expect("four sides");
    EdgeEstimate {
        x_mm,
        yaw_deg: wrap_deg(normal - arm.yaw, 360.0),
        flat_top: x_mm.abs() > 12.0,
    }
}

#[test]
fn the_cross_pass_leaves_a_box_after_one_tap_along_its_length() {
    let start = Pose::new(22.0, 6.0, 40.0, 10.0);
    let run = |cross_pass: bool| {
        let config = TapConfig {
            cross_pass,
            ..TapConfig::default()
        };
        let ended = explore_with(config, start, |arm| box_estimate(60.0, 100.0, arm))
            .unwrap_or_else(|e| panic!("{e}"));
        (ended.grasp, ended.chord_mm, ended.touches)
    };
    let (paper, _, paper_touches) = run(false);
    let (crossed, chord_mm, touches) = run(true);
    assert_eq!(chord_mm, None, "a 100 mm length is no rim");
    assert!(
        (crossed.x - paper.x).abs() < 1e-9 && (crossed.y - paper.y).abs() < 1e-9,
        "back at the first pass's middle: {crossed:?} vs {paper:?}"
    );
    assert!((crossed.yaw - paper.yaw).abs() < 1e-9);
    // One tap along the length from the middle, then the move back to it.
    assert_eq!(touches, paper_touches + 1);
}

#[test]
fn tap_settings_are_checked() {
    assert_eq!(TapConfig::default().validate(), Ok(()));
    for (config, name) in [
        (
            TapConfig {
                max_taps: 0,
                ..TapConfig::default()
            },
            "max_taps",
        ),
        (
            TapConfig {
                search_direction_deg: f64::NAN,
                ..TapConfig::default()
            },
            "search_direction_deg",
        ),
        (
            TapConfig {
                across_mm: f64::INFINITY,
                ..TapConfig::default()
            },
            "across_mm",
        ),
    ] {
        let e = config.validate().unwrap_err().to_string();
        assert!(e.contains(name), "{name}: {e}");
    }
}
