//! Faults injected into the synthetic world, set in the scene: each is noticed (or survived)
//! from what the pipeline measures, and a fault ends in the safe stop — the arm holds still,
//! the valves stay closed — with the reason logged.

use std::path::Path;

use tacpalm::assemble::build_app;
use tacpalm::experiments::robustness::{
    Ending, FaultKind, RobustnessArgs, RobustnessRow, judge, robustness, step_after_the_end,
};
use tacpalm::experiments::trial_args::TrialArgs;
use tacpalm::output::read_csv;
use tacpalm::runner::{Outcome, RunReport, run_to_end};
use tacpalm::scene::Scene;
use tacpalm_core::SafeStop;
use tacpalm_sim::faults::InjectedFault;

fn egg_with(faults: Vec<InjectedFault>) -> Scene {
    let mut scene = Scene::load(Path::new("scenes/grasp_egg.ron")).expect("the scene loads");
    scene.world.sim_mut().expect("a synthetic world").faults = faults;
    scene
}

/// Runs `scene`, then a second more: the report, and whether the stop held.
fn run_and_wait(scene: &Scene) -> (RunReport, Ending, Option<String>, SafeStop) {
    let mut app = build_app(scene, "test").expect("the app builds");
    let report = run_to_end(&mut app);
    let after = step_after_the_end(&mut app);
    let (ending, why) = judge(&report, &after);
    let stop = app.world().resource::<SafeStop>().clone();
    (report, ending, why, stop)
}

#[test]
fn a_camera_outage_trips_the_frame_watchdog_and_the_arm_holds() {
    let scene = egg_with(vec![InjectedFault::FrameDrops {
        from_s: 2.0,
        until_s: f64::INFINITY,
        rate: 1.0,
    }]);
    let (report, ending, why, stop) = run_and_wait(&scene);
    assert_eq!(report.outcome, Outcome::Failed, "{report:?}");
    let reason = stop.reason.expect("latched");
    assert!(reason.starts_with("sensor: no new palm frame"), "{reason}");
    let since = stop.since_s.expect("when");
    assert!(
        (2.4..2.6).contains(&since),
        "tripped 0.5 s after the last frame: {since}"
    );
    assert_eq!(ending, Ending::SafeStop, "{why:?}");
}

#[test]
fn a_frozen_camera_is_noticed_and_the_arm_holds() {
    let scene = egg_with(vec![InjectedFault::FrozenCamera { from_s: 3.0 }]);
    let (report, ending, why, _) = run_and_wait(&scene);
    assert!(
        report.faults.iter().any(|f| f.contains("frozen")),
        "{:?}",
        report.faults
    );
    assert_eq!(ending, Ending::SafeStop, "{why:?}");
}

#[test]
fn an_arm_error_stops_the_run_with_the_reason() {
    let scene = egg_with(vec![InjectedFault::ArmError { at_s: 1.0 }]);
    let (report, ending, why, _) = run_and_wait(&scene);
    assert!(
        report.faults[0].starts_with("sim-arm: the arm's controller went into error mode"),
        "{:?}",
        report.faults
    );
    assert_eq!(ending, Ending::SafeStop, "{why:?}");
}

#[test]
fn sporadic_frame_drops_are_survived() {
    let scene = egg_with(vec![InjectedFault::FrameDrops {
        from_s: 0.0,
        until_s: f64::INFINITY,
        rate: 0.3,
    }]);
    // The egg is placed and released at the end: grasped, and no fault on the way.
    let (report, _, _, stop) = run_and_wait(&scene);
    assert_eq!(report.outcome, Outcome::Grasped, "{:?}", report.faults);
    assert!(report.faults.is_empty() && !stop.is_stopped(), "{stop:?}");
}

#[test]
fn the_descent_waits_out_dropped_frames() {
    let (clean, ..) = run_and_wait(&egg_with(vec![]));
    let on_time = clean.contact.expect("a contact");
    // Every frame lost for 0.4 s (under the 0.5 s watchdog) just before that contact: a palm
    // that went on down blind would be 2 mm deeper by the first frame after.
    let t = on_time.time_s;
    let (dropped, ..) = run_and_wait(&egg_with(vec![InjectedFault::FrameDrops {
        from_s: t - 0.3,
        until_s: t + 0.1,
        rate: 1.0,
    }]));
    let late = dropped.contact.expect("a contact");
    assert!(late.time_s > t + 0.3, "declared at {} s", late.time_s);
    let depth = |c: &tacpalm::runner::ContactRecord| c.true_indentation_mm.expect("synthetic");
    assert!(
        (depth(&late) - depth(&on_time)).abs() < 0.2,
        "{} mm deep after the drops, {} mm without",
        depth(&late),
        depth(&on_time)
    );
}

#[test]
fn a_fault_out_of_range_is_refused_naming_the_field() {
    let scene = egg_with(vec![InjectedFault::PinLoss { fraction: 1.5 }]);
    let Err(e) = build_app(&scene, "worn.ron") else {
        panic!("accepted a pin loss of 150 %");
    };
    let text = e.to_string();
    assert!(
        text.contains("worn.ron") && text.contains("pin loss: fraction"),
        "{text}"
    );
}

#[test]
fn the_robustness_experiment_runs_at_reduced_scale() {
    let dir = tempfile::tempdir().unwrap();
    let args = RobustnessArgs {
        trial: TrialArgs {
            sensor: Default::default(),
            mirror: None,
            scene: "scenes/grasp_stability.ron".into(),
            runs: 1,
            seed: 3,
            out: dir.path().to_path_buf(),
        },
        objects: vec!["egg".into()],
        faults: vec!["none".into(), "camera-outage".into(), "arm-error".into()],
    };
    let (rows, summaries) = robustness(&args).expect("the experiment runs");
    assert_eq!(rows.len(), 3);
    assert_eq!(summaries.faults.len(), 3);
    assert_eq!(summaries.faults[0].fault, FaultKind::None);
    for s in &summaries.faults {
        assert_eq!(s.unsafe_endings, 0, "{s:?}");
    }
    for r in rows.iter().filter(|r| r.fault != FaultKind::None) {
        assert!(
            r.stopped_by.is_some() || r.ending == Ending::Success,
            "{r:?}"
        );
    }
    for f in ["runs.csv", "summary.json", "robustness.png"] {
        assert!(dir.path().join(f).is_file(), "{f}");
    }
    // runs.csv reads back, by column name, into the rows it was written from.
    let back: Vec<RobustnessRow> = read_csv(&dir.path().join("runs.csv")).unwrap();
    assert_eq!(back.len(), rows.len());
    for (b, r) in back.iter().zip(&rows) {
        assert_eq!(
            (b.fault, b.ending, &b.object, b.run),
            (r.fault, r.ending, &r.object, r.run)
        );
        assert_eq!(
            (&b.stopped_by, &b.unsafe_because),
            (&r.stopped_by, &r.unsafe_because)
        );
    }
}

#[test]
fn a_worn_skin_is_refused_before_the_palm_moves() {
    let scene = egg_with(vec![InjectedFault::PinLoss { fraction: 0.25 }]);
    let (report, ending, why, stop) = run_and_wait(&scene);
    let reason = stop.reason.expect("latched");
    assert!(
        reason.contains("pins show in the palm's first frame"),
        "{reason}"
    );
    assert_eq!(stop.since_s, Some(0.0), "at the first frame");
    assert!(report.contact.is_none(), "{report:?}");
    assert_eq!(ending, Ending::SafeStop, "{why:?}");
    // A lightly worn skin (a few pins) passes the check (how well the CNN copes is the
    // robustness experiment's business).
    let light = egg_with(vec![InjectedFault::PinLoss { fraction: 0.04 }]);
    let (report, _, _, _) = run_and_wait(&light);
    assert!(report.contact.is_some(), "{:?}", report.faults);
    assert!(
        report.faults.iter().all(|f| !f.contains("pins show")),
        "{:?}",
        report.faults
    );
}
