//! The crate graph's rules, checked on `cargo metadata`: the stages of the pipeline (capture,
//! sensor, contact, perception, strategy, gripper) never depend on the synthetic world, so the
//! same code runs on the robot and cannot read ground truth; and the robot crates never
//! depend on it either. Each rule is also shown to fail on a graph that breaks it.

use std::collections::BTreeMap;

use serde_json::Value;

/// Crates that must run the same on hardware and in simulation.
const STAGES: [&str; 8] = [
    "tacpalm_capture",
    "tacpalm_sensor",
    "tacpalm_contact",
    "tacpalm_perception",
    "tacpalm_strategy",
    "tacpalm_gripper",
    "tacpalm_robot",
    "mg400",
];

/// The crate none of them may depend on, directly or through another.
const WORLD: &str = "tacpalm_sim";

/// Each workspace crate's normal and build dependencies (dev-dependencies aside: tests may
/// use the synthetic world), by name.
fn dependencies(metadata: &Value) -> BTreeMap<String, Vec<String>> {
    let packages = metadata["packages"].as_array().cloned().unwrap_or_default();
    packages
        .iter()
        .map(|p| {
            let deps = p["dependencies"]
                .as_array()
                .map(|ds| {
                    ds.iter()
                        .filter(|d| d["kind"].as_str() != Some("dev"))
                        .filter_map(|d| d["name"].as_str().map(str::to_string))
                        .collect()
                })
                .unwrap_or_default();
            (p["name"].as_str().unwrap_or("").to_string(), deps)
        })
        .collect()
}

/// `stage -> … -> WORLD` chains, one per stage that reaches the world.
fn violations(graph: &BTreeMap<String, Vec<String>>) -> Vec<String> {
    fn path_to(
        graph: &BTreeMap<String, Vec<String>>,
        from: &str,
        seen: &mut Vec<String>,
    ) -> Option<Vec<String>> {
        if from == WORLD {
            return Some(vec![from.to_string()]);
        }
        if seen.iter().any(|s| s == from) {
            return None;
        }
        seen.push(from.to_string());
        graph.get(from)?.iter().find_map(|d| {
            path_to(graph, d, seen).map(|mut p| {
                p.insert(0, from.to_string());
                p
            })
        })
    }
    STAGES
        .iter()
        .filter_map(|s| path_to(graph, s, &mut Vec::new()).map(|p| p.join(" -> ")))
        .collect()
}

fn workspace_metadata() -> Value {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let out = std::process::Command::new(cargo)
        .args([
            "metadata",
            "--format-version",
            "1",
            "--no-deps",
            "--offline",
        ])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("cargo metadata runs");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("cargo metadata's JSON")
}

#[test]
fn no_stage_or_robot_crate_depends_on_the_synthetic_world() {
    let graph = dependencies(&workspace_metadata());
    for stage in STAGES {
        assert!(graph.contains_key(stage), "{stage} is not in the workspace");
    }
    assert_eq!(violations(&graph), Vec::<String>::new());
}

#[test]
fn the_rule_fails_on_a_graph_that_breaks_it() {
    // The real graph, with the strategy reaching the world through a helper crate.
    let mut graph = dependencies(&workspace_metadata());
    graph.insert("helper".into(), vec![WORLD.into()]);
    graph
        .get_mut("tacpalm_strategy")
        .expect("the strategy crate")
        .push("helper".into());
    assert_eq!(
        violations(&graph),
        vec!["tacpalm_strategy -> helper -> tacpalm_sim".to_string()]
    );
    // A dev-dependency on the world is allowed: tests may build it.
    let metadata = serde_json::json!({"packages": [
        {"name": "tacpalm_contact", "dependencies": [{"name": WORLD, "kind": "dev"}]},
    ]});
    assert!(violations(&dependencies(&metadata)).is_empty());
}

/// `tacpalm_<folder>` for every plugin crate; the protocol library `mg400` is its folder's
/// name alone.
fn misnamed(metadata: &Value) -> Vec<String> {
    let packages = metadata["packages"].as_array().cloned().unwrap_or_default();
    packages
        .iter()
        .filter_map(|p| {
            let name = p["name"].as_str()?;
            let manifest = std::path::Path::new(p["manifest_path"].as_str()?);
            let folder = manifest.parent()?.file_name()?.to_str()?;
            let in_plugins = manifest.parent()?.parent()?.file_name()? == "plugins";
            let wanted = if folder == "mg400" {
                folder.to_string()
            } else {
                format!("tacpalm_{folder}")
            };
            (in_plugins && name != wanted).then(|| format!("{folder}/ holds {name}, not {wanted}"))
        })
        .collect()
}

#[test]
fn every_plugin_crate_is_named_after_its_folder() {
    assert_eq!(misnamed(&workspace_metadata()), Vec::<String>::new());
    let broken = serde_json::json!({"packages": [
        {"name": "tacpalm_mg400", "manifest_path": "/w/plugins/robot/Cargo.toml"},
    ]});
    assert_eq!(
        misnamed(&broken),
        vec!["robot/ holds tacpalm_mg400, not tacpalm_robot".to_string()]
    );
}
