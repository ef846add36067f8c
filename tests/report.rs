//! `tacpalm report` assembles the results beside the paper's numbers, and says what has not
//! been run.

use tacpalm::commands::report::{ReportArgs, report};

#[test]
fn the_report_sets_the_committed_results_beside_the_paper() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("REPORT.md");
    let missing = report(&ReportArgs {
        results: "results".into(),
        out: out.clone(),
    })
    .expect("the report is written");
    assert!(missing.missing.is_empty(), "{missing:?}");
    let text = std::fs::read_to_string(&out).unwrap();
    for needle in [
        "## Grasp stability (Fig. 13)",
        "| full | 330 |",
        "97 %",
        "## Robustness under injected faults",
        "| pin-loss |",
        "ellipsoid-70",
        "grasp-stability/grasp-stability.png",
        // Table 2 with the mirrored estimates beside the single ones: ours / mirrored / paper.
        "| ellipsoid-70 | 0.27 / 0.19 / 0.64 |",
    ] {
        assert!(text.contains(needle), "{needle:?} missing from:\n{text}");
    }
}

#[test]
fn missing_results_are_named_with_the_command_that_makes_them() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("REPORT.md");
    let missing = report(&ReportArgs {
        results: dir.path().join("nothing-here"),
        out: out.clone(),
    })
    .expect("the report is written");
    assert_eq!(missing.missing.len(), 6, "{missing:?}");
    let text = std::fs::read_to_string(&out).unwrap();
    assert!(text.contains("Not run yet"), "{text}");
    assert!(text.contains("tacpalm experiment placement"), "{text}");
}
