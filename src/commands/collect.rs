//! `tacpalm collect`: the paper's data-collection protocol (§IV.C) on the synthetic world. For
//! every object, random relative poses from Table 1 at a depth of 3 ± 1 mm; each frame goes
//! through the scene's preprocessing and is written in the Bristol layout, training objects to
//! `OUT/train/`, test objects to `OUT/test/`, the parameters to `OUT/collection.ron`.
//!
//! Every sample's pose and noise come from its own seed (run seed, split, object, index), so an
//! interrupted run resumed later writes exactly what an uninterrupted one would have.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use image::GrayImage;
use serde::Serialize;
use tacpalm_perception::dataset::{DatasetWriter, PoseAxis};
use tacpalm_sensor::preprocess::{Preprocessing, Preprocessor};
use tacpalm_sim::objects::{ObjectSpec, Split};
use tacpalm_sim::rng::SimRng;
use tacpalm_sim::{PlacedObject, World};

use crate::commands::{load_objects, load_sim_scene};
use crate::output::write_atomic;
use crate::progress::progress_bar;
use crate::trials::random_feature;

/// Pose columns written: X, Y (mm), depth Z (mm), yaw Rz (degrees), all in the palm frame.
pub const AXES: [PoseAxis; 4] = [PoseAxis::X, PoseAxis::Y, PoseAxis::Z, PoseAxis::Rz];

/// Options of `collect`.
#[derive(Debug, Clone, clap::Args)]
pub struct CollectArgs {
    /// Scene whose skin, camera and preprocessing to use.
    #[arg(long, default_value = "scenes/default.ron")]
    pub scene: PathBuf,
    /// Objects file (RON). Default: the paper's set.
    #[arg(long)]
    pub objects: Option<PathBuf>,
    /// Frames per training object (paper: 4000), before --scale.
    #[arg(long, default_value_t = 4000)]
    pub train_per_object: usize,
    /// Frames per test object (paper: 750), before --scale.
    #[arg(long, default_value_t = 750)]
    pub test_per_object: usize,
    /// Multiply both counts by this (e.g. 0.01 for a quick set).
    #[arg(long, default_value_t = 1.0)]
    pub scale: f64,
    /// Mean indentation depth, mm.
    #[arg(long, default_value_t = 3.0)]
    pub depth: f64,
    /// Half-range of the depth, mm (depth ± this).
    #[arg(long, default_value_t = 1.0)]
    pub depth_spread: f64,
    /// Seed of every pose and of the sensor noise.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Keep raw camera frames instead of preprocessed ones.
    #[arg(long)]
    pub raw: bool,
    /// Output folder (resumed if it holds an interrupted run).
    #[arg(long, default_value = "data/synthetic")]
    pub out: PathBuf,
}

/// The collection parameters, written beside the data as `collection.ron`.
#[derive(Debug, Clone, Serialize)]
pub struct CollectionRecord {
    /// Seed.
    pub seed: u64,
    /// Frames per object: training and test.
    pub per_object: (usize, usize),
    /// Depth range, mm.
    pub depth_mm: (f64, f64),
    /// Objects and their split.
    pub objects: Vec<(String, Split)>,
    /// Preprocessing applied (`None`: raw frames).
    pub preprocessing: Option<Preprocessing>,
    /// Pose columns, their units and frame.
    pub columns: String,
    /// The scene the world came from.
    pub scene: String,
    /// The command line.
    pub command: String,
}

/// What a collection run did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CollectSummary {
    /// Frames written by this run.
    pub written: usize,
    /// Frames already there from an earlier run.
    pub resumed: usize,
}

/// Runs the collection (resuming where an earlier run stopped).
pub fn collect(args: &CollectArgs, command: String) -> Result<CollectSummary> {
    if !(args.scale > 0.0 && args.scale.is_finite()) {
        bail!("--scale must be a positive number, got {}", args.scale);
    }
    if !(args.depth_spread >= 0.0
        && args.depth - args.depth_spread > 0.0
        && args.depth + args.depth_spread <= 4.0)
    {
        bail!(
            "depth {} ± {} mm must stay within (0, 4] mm, the palm's indentation limit",
            args.depth,
            args.depth_spread
        );
    }
    let (scene, sim) = load_sim_scene(&args.scene)?;
    let set = load_objects(args.objects.as_deref())?;
    let count = |n: usize| ((n as f64 * args.scale).round() as usize).max(1);
    let per_object = (count(args.train_per_object), count(args.test_per_object));
    let preprocessing = (!args.raw).then(|| scene.sensor.preprocessing.clone());
    let mut preprocessor = match &preprocessing {
        Some(p) => Some(
            Preprocessor::new(p.clone()).context("the scene's sensor.preprocessing is invalid")?,
        ),
        None => None,
    };
    let record = CollectionRecord {
        seed: args.seed,
        per_object,
        depth_mm: (args.depth - args.depth_spread, args.depth + args.depth_spread),
        objects: set.objects.iter().map(|o| (format!("{}-{}", o.family.name(), o.size_mm), o.split)).collect(),
        preprocessing,
        columns: "pose_x, pose_y: the object's feature in the palm frame, mm (a lateral cylinder's along and across its axis: pose_y is the axis's distance from the palm centre); pose_z: indentation depth, mm; pose_Rz: yaw, degrees".into(),
        scene: args.scene.display().to_string(),
        command,
    };
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    let text = ron::ser::to_string_pretty(&record, ron::ser::PrettyConfig::default())?;
    write_atomic(&args.out.join("collection.ron"), text.as_bytes())?;

    let mut world = World::new(sim.table_z_mm, None, sim.skin, sim.camera, args.seed)?;
    let mut summary = CollectSummary {
        written: 0,
        resumed: 0,
    };
    for (split, folder, n) in [
        (Split::Train, "train", per_object.0),
        (Split::Test, "test", per_object.1),
    ] {
        let objects = set.split(split);
        if objects.is_empty() {
            continue;
        }
        let dir = args.out.join(folder);
        let mut writer = DatasetWriter::create_or_resume(&dir, &AXES)?;
        let done = writer.next_index();
        let total = objects.len() * n;
        if done > total {
            bail!(
                "{} holds {done} frames, more than the {total} asked for; write to another folder",
                dir.display()
            );
        }
        summary.resumed += done;
        let bar = progress_bar(total as u64, &format!("collecting {folder}"));
        bar.set_position(done as u64);
        let (mut raw, mut processed) = (GrayImage::new(1, 1), GrayImage::new(1, 1));
        for row in done..total {
            let (spec, k) = (objects[row / n], row % n);
            let pose = sample_frame(
                &mut world,
                &sim.arm_start,
                spec,
                args,
                split,
                row / n,
                k,
                &mut raw,
            )?;
            let frame = match preprocessor.as_mut() {
                Some(p) => {
                    p.process(&raw, &mut processed)?;
                    &processed
                }
                None => &raw,
            };
            writer.append(frame, &spec.name(), &pose)?;
            summary.written += 1;
            bar.inc(1);
        }
        bar.finish_and_clear();
    }
    Ok(summary)
}

/// Renders sample `k` of object number `object` of `split` into `raw`; returns its pose row
/// (X, Y, depth, yaw).
#[allow(clippy::too_many_arguments)]
fn sample_frame(
    world: &mut World,
    palm_start: &tacpalm_core::Pose,
    spec: ObjectSpec,
    args: &CollectArgs,
    split: Split,
    object: usize,
    k: usize,
    raw: &mut GrayImage,
) -> Result<[f64; 4]> {
    let split_tag = match split {
        Split::Train => 1u64,
        Split::Test => 2,
    };
    let mut rng = SimRng::new(
        args.seed
            ^ split_tag.wrapping_mul(0x9E37_79B9_7F4A_7C15)
            ^ ((object as u64) << 40)
            ^ k as u64,
    );
    let feature = random_feature(&spec, &mut rng);
    let depth = args.depth + rng.uniform(-args.depth_spread, args.depth_spread);
    let palm = *palm_start;
    world.place(Some(PlacedObject::with_feature_at(spec, &palm, feature)));
    world.reseed(rng.next_u64());
    let z = world
        .palm_z_for_depth(&palm, depth)
        .with_context(|| format!("{} is not under the palm", spec.name()))?;
    // A random moment, so the lighting drift varies across the set.
    let t = rng.uniform(0.0, 60.0);
    let truth = world.render(&tacpalm_core::Pose { z, ..palm }, t, raw);
    let rel = truth.relative_pose.unwrap_or(feature);
    Ok([rel.x, rel.y, truth.indentation_mm, rel.yaw_deg])
}

/// The folder a dataset of this command lives in, for messages.
pub fn describe(out: &Path) -> String {
    format!("{} (train/, test/, collection.ron)", out.display())
}
