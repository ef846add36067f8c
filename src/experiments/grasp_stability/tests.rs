use super::*;
use tacpalm_sim::objects::Pose2;

#[test]
fn the_blind_depth_spans_the_top_and_stops_at_the_press_depth() {
    let scene = Scene::load(Path::new("scenes/grasp_stability.ron")).unwrap();
    let deepest = press_depth_mm(&scene);
    assert_eq!(deepest, 3.0);
    let depths: Vec<f64> = (0..400)
        .map(|seed| {
            let start = TrialStart {
                object: 0,
                run: 0,
                feature: Pose2::default(),
                seed,
                session_s: 0.0,
            };
            blind_depth_mm(Group::Random, &start, deepest).unwrap()
        })
        .collect();
    assert!(depths.iter().all(|&d| (-5.0..=deepest).contains(&d)));
    // Above the top as often as a uniform ±5 mm draw puts it there, and capped below.
    let above = depths.iter().filter(|&&d| d < 0.0).count();
    assert!((160..240).contains(&above), "{above} of 400 above the top");
    assert!(depths.iter().filter(|&&d| d == deepest).count() > 40);
    let start = TrialStart {
        object: 0,
        run: 0,
        feature: Pose2::default(),
        seed: 1,
        session_s: 0.0,
    };
    assert_eq!(blind_depth_mm(Group::Contact, &start, deepest), None);
}
