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

use std::io::BufRead;
use std::path::Path;

use anyhow::{Context, Result, bail};
use tacpalm_core::Pose;
use tacpalm_perception::dataset::DatasetWriter;
use tacpalm_sim::objects::{Pose2, Split};
use tacpalm_sim::rng::SimRng;

use super::collect::{
    AXES, CollectArgs, CollectSummary, CollectionRecord, RECORD_FILE, check_resume, sample_seed,
};
use crate::assemble::build_app;
use crate::fixtures::{Fixture, Fixtures};
use crate::output::write_atomic;
use crate::progress::progress_bar;
use crate::scene::{FrameSource, RobotWorld, Scene, WorldConfig};
use crate::taps::{Tap, TapPlugin, TapQueue, TapSettings};
use crate::trials::random_feature;

/// Height above the object's top where the palm moves between taps, mm.
pub const CLEARANCE_MM: f64 = 10.0;
/// Height above the tallest fixture's top where the palm comes from and goes to between
/// objects (the operator swaps them under it), mm.
pub const TRAVEL_CLEARANCE_MM: f64 = 40.0;
/// Speed of the moves above the objects, mm/s.
pub const MOVE_SPEED_MM_S: f64 = 50.0;

/// Runs the collection on the robot scene `scene` (loaded from `args.scene`).
pub fn collect_on_robot(
    args: &CollectArgs,
    scene: &Scene,
    command: String,
) -> Result<CollectSummary> {
    let WorldConfig::Mg400(robot) = &scene.world else {
        bail!("{} is not a robot scene", args.scene.display());
    };
    let Some(path) = &robot.fixtures else {
        bail!(
            "{} names no fixture file: add `fixtures: \"FILE.ron\"` to its `world: Mg400((…))`, \
             saying where each object stands (see scenes/fixtures/paper_set.ron)",
            args.scene.display()
        );
    };
    let fixtures = Fixtures::load(path)?;
    let count = |n: usize| ((n as f64 * args.scale).round() as usize).max(1);
    let per_object = (count(args.train_per_object), count(args.test_per_object));
    let record = CollectionRecord {
        seed: args.seed,
        per_object,
        depth_mm: (args.depth - args.depth_spread, args.depth + args.depth_spread),
        objects: fixtures.objects.iter().map(|f| (f.name(), f.split)).collect(),
        preprocessing: (!args.raw).then(|| scene.sensor.preprocessing.clone()),
        columns: "pose_x, pose_y, pose_Rz: the object's feature in the palm frame from the commanded pose and the fixture, mm and degrees; pose_z: the commanded depth past the fixture's top, mm".into(),
        scene: args.scene.display().to_string(),
        command,
    };
    check_resume(&args.out, &record)?;
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    let text = ron::ser::to_string_pretty(&record, ron::ser::PrettyConfig::default())?;
    write_atomic(&args.out.join(RECORD_FILE), text.as_bytes())?;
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
            let taps = plan_taps(
                args,
                scene,
                split,
                k,
                fixture,
                rows.start,
                writer.next_index(),
                n,
            )?;
            ask_for(fixture, robot, args)?;
            let run = ObjectRun {
                scene,
                robot,
                fixture,
                travel_z: travel_z_mm(&fixtures, robot)?,
                folder,
            };
            summary.written += run.tap(taps, &mut writer, args)?;
        }
    }
    Ok(summary)
}

/// The taps of object `object` (its fixture `fixture`) of `split` from row `from` on (row
/// `first` is its first): each row's pose and depth from its own seed, as on the synthetic
/// world; every pose checked against the robot's workspace before anything moves.
#[allow(clippy::too_many_arguments)]
fn plan_taps(
    args: &CollectArgs,
    scene: &Scene,
    split: Split,
    object: usize,
    fixture: &Fixture,
    first: usize,
    from: usize,
    n: usize,
) -> Result<Vec<Tap>> {
    let WorldConfig::Mg400(robot) = &scene.world else {
        bail!("not a robot scene");
    };
    let workspace = robot.robot.workspace;
    (from.max(first)..first + n)
        .map(|row| {
            let mut rng = SimRng::new(sample_seed(args.seed, split, object, row - first));
            let feature = random_feature(&fixture.spec(), &mut rng);
            let depth = args.depth + rng.uniform(-args.depth_spread, args.depth_spread);
            let target = fixture.palm_for(feature, fixture.top_z_mm - depth);
            let above = Pose {
                z: fixture.top_z_mm + CLEARANCE_MM,
                ..target
            };
            for p in [above, target] {
                workspace.check(p.x, p.y, p.z).with_context(|| {
                    format!(
                        "{}: row {row}'s tap does not fit the robot's workspace; move the \
                         fixture nearer the arm's middle reach",
                        fixture.name()
                    )
                })?;
            }
            Ok(Tap {
                index: row,
                above,
                target,
            })
        })
        .collect()
}

/// Asks the operator to put the object on its stand, unless the synthetic world places it.
fn ask_for(fixture: &Fixture, robot: &RobotWorld, args: &CollectArgs) -> Result<()> {
    if matches!(robot.frames, FrameSource::Sim(_)) || args.object.is_some() {
        return Ok(());
    }
    eprintln!(
        "place {} on its stand at ({:.1}, {:.1}) mm, yaw {:.1}°, top at z {:.1} mm, clear the \
         arm's way, then press Enter (Ctrl-C stops; a rerun goes on from here)",
        fixture.name(),
        fixture.x_mm,
        fixture.y_mm,
        fixture.yaw_deg,
        fixture.top_z_mm
    );
    let mut line = String::new();
    let read = std::io::stdin().lock().read_line(&mut line)?;
    if read == 0 {
        bail!(
            "no operator to confirm {} is in place (stdin is closed); rerun with --object {} \
             once it is",
            fixture.name(),
            fixture.name()
        );
    }
    Ok(())
}

/// The travel height: above the tallest fixture's top, within the robot's workspace.
fn travel_z_mm(fixtures: &Fixtures, robot: &RobotWorld) -> Result<f64> {
    let top = fixtures
        .objects
        .iter()
        .map(|f| f.top_z_mm)
        .fold(f64::NEG_INFINITY, f64::max);
    let z = top + TRAVEL_CLEARANCE_MM;
    let highest = robot.robot.workspace.z_max_mm;
    if z > highest {
        bail!(
            "the tallest fixture's top ({top} mm) leaves no {TRAVEL_CLEARANCE_MM} mm to travel \
             over it below the workspace's top ({highest} mm)"
        );
    }
    Ok(z)
}

/// One object's taps on the robot: the scene, its fixture, where the palm travels.
struct ObjectRun<'a> {
    scene: &'a Scene,
    robot: &'a RobotWorld,
    fixture: &'a Fixture,
    travel_z: f64,
    folder: &'a str,
}

impl ObjectRun<'_> {
    /// Runs `taps` through the scene's app and writes each frame as it is taken; returns the
    /// frames written.
    fn tap(&self, taps: Vec<Tap>, writer: &mut DatasetWriter, args: &CollectArgs) -> Result<usize> {
        let Self {
            scene,
            robot,
            fixture,
            travel_z,
            folder,
        } = *self;
        let total = taps.len();
        let mut app_scene = scene.clone();
        app_scene.perception = None;
        app_scene.strategy = None;
        app_scene.gripper = None;
        app_scene.contact.descend = false;
        app_scene.max_duration_s = f64::MAX;
        if let (WorldConfig::Mg400(r), FrameSource::Sim(sim)) =
            (&mut app_scene.world, &robot.frames)
        {
            r.frames = FrameSource::Sim(Box::new(fixture.in_world(sim)));
        }
        let settings = TapSettings {
            move_speed_mm_s: MOVE_SPEED_MM_S,
            descent_speed_mm_s: scene.contact.descent_speed_mm_s,
            settle_frames: scene.contact.settle_frames.max(2),
            move_timeout_s: 30.0,
            travel_z_mm: travel_z,
        };
        let mut app = build_app(&app_scene, &args.scene.display().to_string())?;
        app.add_plugins(TapPlugin::new(taps, settings));
        app.finish();
        app.cleanup();
        let bar = progress_bar(
            total as u64,
            &format!("collecting {folder}: {}", fixture.name()),
        );
        let mut written = 0;
        let stopped = loop {
            app.update();
            let mut queue = app.world_mut().resource_mut::<TapQueue>();
            let taken = std::mem::take(&mut queue.taken);
            let finished = queue.finished();
            for t in taken {
                let frame = if args.raw { &t.raw } else { &t.processed };
                writer.append(frame, &fixture.name(), &label(fixture, &t.commanded))?;
                written += 1;
                bar.inc(1);
            }
            if finished && written == total {
                break None;
            }
            if crate::interrupt::requested() {
                break Some("interrupted".to_string());
            }
            if app.should_exit().is_some() {
                let report = app
                    .world_mut()
                    .remove_resource::<crate::runner::RunReport>();
                break Some(report.unwrap_or_default().faults.join("; "));
            }
        };
        bar.finish_and_clear();
        // The robot's exit sequence, checked, before anything else is said.
        let exit = tacpalm_robot::shut_down_robot(app.world_mut());
        if let Some(reason) = stopped {
            bail!(
                "the collection stopped after {written} of {total} taps on {} ({reason}); rerun \
                 the same command to go on",
                fixture.name()
            );
        }
        if let Some(exit) = exit.filter(|e| !e.is_clean()) {
            bail!(
                "the taps on {} are written, and then {exit}",
                fixture.name()
            );
        }
        Ok(written)
    }
}

/// A row's labels: the object's feature seen from the commanded pose (x, y, yaw; palm frame)
/// and the depth past the fixture's top (mm).
fn label(fixture: &Fixture, commanded: &Pose) -> [f64; 4] {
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
