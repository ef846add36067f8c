//! `tacpalm collect` on a robot scene (`world: Mg400(…)`): the paper's data collection on the
//! arm. For each object of the scene's fixture file, random Table 1 poses relative to its
//! fixture, each a tap through the app ([`crate::taps`]): above, down to the drawn depth
//! (3 ± 1 mm past the top), settle, the newest frame, up. Labels come from the commanded pose
//! and the fixture, never from a simulator. With `frames: Sim(…)` the synthetic world puts
//! each object on its fixture itself and the run is unattended; with a camera the operator
//! places each object when asked (or names one with `--object`).
//!
//! Rows are drawn from their own seeds as on the synthetic world, so a run stopped at any
//! moment and started again writes exactly what one run would have.

use std::path::Path;

use anyhow::{Context, Result, bail};
use mg400::Workspace;
use tacpalm_core::Pose;
use tacpalm_perception::dataset::DatasetWriter;
use tacpalm_sim::objects::{Pose2, Split};
use tacpalm_sim::rng::SimRng;

use super::collect::{
    AXES, CollectArgs, CollectSummary, CollectionRecord, begin, per_object, sample_seed,
};
use crate::fixture_taps::{FixtureRun, ask_for, robot_fixtures, tap_at, travel_z_mm};
use crate::fixtures::Fixture;
use crate::output::write_atomic;
use crate::scene::{FrameSource, RobotWorld, Scene};
use crate::sensor_choice::scene_sensor_name;
use crate::taps::Tap;
use crate::trials::random_feature;

/// Runs the collection on the robot scene `scene` (loaded from `args.scene`).
pub fn collect_on_robot(
    args: &CollectArgs,
    scene: &Scene,
    command: String,
) -> Result<CollectSummary> {
    let (robot, fixtures) = robot_fixtures(scene, &args.scene)?;
    let per_object = per_object(args);
    let record = CollectionRecord {
        seed: args.seed,
        per_object,
        depth_mm: (args.depth - args.depth_spread, args.depth + args.depth_spread),
        objects: fixtures.objects.iter().map(|f| (f.name(), f.split)).collect(),
        preprocessing: (!args.raw).then(|| scene.sensor.preprocessing.clone()),
        columns: "pose_x, pose_y, pose_Rz: the object's feature in the palm frame from the commanded pose and the fixture, mm and degrees; pose_z: the commanded depth past the fixture's top, mm".into(),
        scene: args.scene.display().to_string(),
        sensor: Some(scene_sensor_name(scene)),
        command,
    };
    begin(&args.out, &record)?;
    let travel = travel_z_mm(&fixtures, robot)?;
    let workspace = &robot.robot.workspace;
    let mut summary = CollectSummary {
        written: 0,
        resumed: 0,
        out: args.out.clone(),
    };
    for (split, folder, n) in [
        (Split::Train, "train", per_object.0),
        (Split::Test, "test", per_object.1),
    ] {
        let objects: Vec<&Fixture> = fixtures
            .objects
            .iter()
            .filter(|f| f.split == split)
            .collect();
        if objects.is_empty() {
            continue;
        }
        let dir = args.out.join(folder);
        let mut writer = DatasetWriter::create_or_resume(&dir, &AXES)?;
        summary.resumed += writer.next_index();
        write_meta(&dir, scene, robot, &record)?;
        for (k, fixture) in objects.iter().enumerate() {
            let rows = k * n..(k + 1) * n;
            if writer.next_index() >= rows.end {
                continue;
            }
            if args.object.as_ref().is_some_and(|o| *o != fixture.name()) {
                continue;
            }
            // Rows are written in fixture order: an object's rows follow the earlier ones'.
            if writer.next_index() < rows.start {
                bail!(
                    "{} holds {} rows of {folder}/; {} comes after them at row {}: collect the \
                     objects in the fixture file's order (the next is {})",
                    args.out.display(),
                    writer.next_index(),
                    fixture.name(),
                    rows.start,
                    objects[writer.next_index() / n].name()
                );
            }
            let rows = writer.next_index()..rows.end;
            let taps = plan_taps(args, workspace, split, (k, fixture), rows, n)?;
            ask_for(fixture, robot, args.object.as_deref())?;
            let run = FixtureRun {
                scene,
                origin: &args.scene,
                fixture,
                travel_z_mm: travel,
            };
            let label = format!("collecting {folder}: {}", fixture.name());
            summary.written += run.tap(taps, &label, |t| {
                let frame = if args.raw { &t.raw } else { &t.processed };
                writer.append(frame, &fixture.name(), &row_labels(fixture, &t.commanded))?;
                Ok(())
            })?;
        }
    }
    Ok(summary)
}

/// The taps of rows `rows` of object number `object` (its fixture) of `split`, which has `n`
/// rows per object: each row's pose and depth from its own seed, as on the synthetic world;
/// every pose checked against the robot's `workspace` before anything moves.
fn plan_taps(
    args: &CollectArgs,
    workspace: &Workspace,
    split: Split,
    (object, fixture): (usize, &Fixture),
    rows: std::ops::Range<usize>,
    n: usize,
) -> Result<Vec<Tap>> {
    let first = object * n;
    rows.map(|row| {
        let mut rng = SimRng::new(sample_seed(args.seed, split, object, row - first));
        let feature = random_feature(&fixture.spec(), &mut rng);
        let depth = args.depth + rng.uniform(-args.depth_spread, args.depth_spread);
        tap_at(fixture, feature, depth, workspace, row)
    })
    .collect()
}

/// A row's labels: the object's feature seen from the commanded pose (x, y, yaw; palm frame)
/// and the depth past the fixture's top (mm).
fn row_labels(fixture: &Fixture, commanded: &Pose) -> [f64; 4] {
    let body = fixture.placed().body_in_palm(commanded);
    let Pose2 { x, y, yaw_deg } = fixture.spec().feature_from_body(body);
    [x, y, fixture.top_z_mm - commanded.z, yaw_deg]
}

/// Writes the split's `meta.json`, as the lab's collection does: the preprocessing, the poses'
/// ranges, the robot and camera settings.
fn write_meta(
    dir: &Path,
    scene: &Scene,
    robot: &RobotWorld,
    record: &CollectionRecord,
) -> Result<()> {
    let frames = match &robot.frames {
        FrameSource::Sim(_) => serde_json::json!("synthetic world (frames: Sim)"),
        FrameSource::Camera(c) => serde_json::to_value(c)?,
    };
    let meta = serde_json::json!({
        "robot": "MG400",
        "host": robot.robot.host,
        "frames": frames,
        "preprocessing": record.preprocessing,
        "depth_mm": record.depth_mm,
        "pose_ranges": "Table 1 of the paper per object family, relative to its fixture",
        "objects": record.objects.iter().map(|(name, _)| name).collect::<Vec<_>>(),
        "frame_rate_hz": scene.frame_rate_hz,
        "command": record.command,
    });
    let text = serde_json::to_string_pretty(&meta)?;
    write_atomic(&dir.join("meta.json"), text.as_bytes())
        .with_context(|| format!("writing {}", dir.join("meta.json").display()))
}
