//! `tacpalm collect`: the paper's data-collection protocol (§IV.C) on the synthetic world (on
//! a robot scene: [`super::collect_robot`]). For
//! every object, random relative poses from Table 1 at a depth of 3 ± 1 mm; each frame goes
//! through the scene's preprocessing and is written in the Bristol layout, training objects to
//! `OUT/train/`, test objects to `OUT/test/`, the parameters to `OUT/collection.ron`.
//!
//! Every sample's pose and noise come from its own seed (run seed, split, object, index), so an
//! interrupted run resumed later writes exactly what an uninterrupted one would have.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use image::GrayImage;
use serde::{Deserialize, Serialize};
use tacpalm_perception::dataset::{DatasetWriter, PoseAxis};
use tacpalm_sensor::preprocess::{Preprocessing, Preprocessor};
use tacpalm_sim::objects::{ObjectSpec, Split};
use tacpalm_sim::rng::SimRng;
use tacpalm_sim::{PlacedObject, World};

use crate::experiments::{load_objects, load_sim_scene};
use crate::output::write_atomic;
use crate::progress::progress_bar;
use crate::sensor_choice::{SensorArg, SensorPick, sensors_name};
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
    /// On a robot scene with a camera: collect only this object of the fixture file (its
    /// `family-size` name), already on its stand, with no question asked.
    #[arg(long)]
    pub object: Option<String>,
    /// The physical sensor to collect on (synthetic world only).
    #[command(flatten)]
    pub sensor: SensorArg,
    /// Collect on several physical sensors in turn, comma-separated, each `nominal` or a
    /// seed (e.g. `nominal,4,5,6`): frame k of every object is rendered on the (k mod n)-th,
    /// so that models learn what the sensors share rather than one sensor's quirks
    /// (synthetic world only; not with --sensor).
    #[arg(
        long,
        value_delimiter = ',',
        value_name = "SENSOR",
        conflicts_with = "sensor"
    )]
    pub sensors: Vec<SensorPick>,
}

/// Time from one collected frame to the next, s: the paper's taps, a few seconds each
/// (lift, move, press, settle). It sets how far a drawn sensor has crept by each frame.
pub const COLLECT_TAP_S: f64 = 2.0;

/// File name of the collection parameters, beside `train/` and `test/`.
pub const RECORD_FILE: &str = "collection.ron";

/// The collection parameters, written beside the data as `collection.ron`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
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
    /// The sensor the frames were rendered on (`nominal sensor`, `drawn sensor 2`);
    /// absent in records written before sensors were named.
    #[serde(default)]
    pub sensor: Option<String>,
    /// The command line.
    pub command: String,
}

/// What a collection run did.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CollectSummary {
    /// Frames written by this run.
    pub written: usize,
    /// Frames already there from an earlier run.
    pub resumed: usize,
    /// The dataset folder.
    pub out: PathBuf,
}

impl std::fmt::Display for CollectSummary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "wrote {} frames ({} were already there) to {}",
            self.written,
            self.resumed,
            describe(&self.out)
        )
    }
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
    let scene = crate::scene::Scene::load(&args.scene)?;
    if matches!(scene.world, crate::scene::WorldConfig::Mg400(_)) {
        if args.objects.is_some() {
            bail!(
                "--objects applies to the synthetic world; on a robot scene the objects are \
                 those of its fixture file"
            );
        }
        args.sensor.refuse_on_robot()?;
        if !args.sensors.is_empty() {
            bail!(
                "--sensors draws synthetic sensors, but this scene runs on a robot with its own palm camera; leave --sensors out"
            );
        }
        return super::collect_robot::collect_on_robot(args, &scene, command);
    }
    if args.object.is_some() {
        bail!("--object applies to robot scenes, whose objects come from a fixture file");
    }
    let (scene, mut sim) = load_sim_scene(&args.scene)?;
    args.sensor.apply_to_sim(&mut sim);
    let sims: Vec<_> = match args.sensors.as_slice() {
        [] => vec![sim],
        picks => picks
            .iter()
            .map(|p| {
                let mut one = sim.clone();
                p.apply_to_sim(&mut one);
                one
            })
            .collect(),
    };
    let set = load_objects(args.objects.as_deref())?;
    let per_object = per_object(args);
    check_counts(&set, per_object, args.objects.as_deref())?;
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
        sensor: Some(sensors_name(&sims)),
        command,
    };
    begin(&args.out, &record)?;

    let mut worlds = sims
        .iter()
        .map(|s| World::for_sensor(s.table_z_mm, None, s.sensor(), args.seed))
        .collect::<Result<Vec<_>, _>>()?;
    let mut summary = CollectSummary {
        written: 0,
        resumed: 0,
        out: args.out.clone(),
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
            if crate::interrupt::requested() {
                bar.finish_and_clear();
                bail!(
                    "interrupted after {} frames of {folder}; rerun the same command to go on",
                    row
                );
            }
            let (spec, k) = (objects[row / n], row % n);
            let pose = sample_frame(
                &mut worlds[k % sims.len()],
                &sims[0].arm_start,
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

/// Frames per object (training, test) that `args` ask for: each count times `--scale`,
/// rounded, at least 1.
pub(super) fn per_object(args: &CollectArgs) -> (usize, usize) {
    let count = |n: usize| ((n as f64 * args.scale).round() as usize).max(1);
    (count(args.train_per_object), count(args.test_per_object))
}

/// Starts (or resumes) a collection into `out`: refuses other options than the ones its
/// record holds ([`check_resume`]), then writes `record` as `collection.ron`.
pub(super) fn begin(out: &Path, record: &CollectionRecord) -> Result<()> {
    check_resume(out, record)?;
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let text = ron::ser::to_string_pretty(record, ron::ser::PrettyConfig::default())?;
    write_atomic(&out.join(RECORD_FILE), text.as_bytes())?;
    Ok(())
}

/// Most frames one split (`train/` or `test/`) may hold: 100 million.
const MAX_FRAMES: usize = 100_000_000;

/// Refuses an objects list with no object (`objects`: its file; `None`, the built-in set),
/// and per-object counts (train, test) that would take a split past [`MAX_FRAMES`].
fn check_counts(
    set: &tacpalm_sim::objects::ObjectSet,
    per_object: (usize, usize),
    objects: Option<&Path>,
) -> Result<()> {
    if set.objects.is_empty() {
        bail!(
            "the objects file {} lists no objects: there is nothing to collect",
            objects.map_or_else(|| "(built in)".into(), |p| p.display().to_string())
        );
    }
    for (split, n) in [(Split::Train, per_object.0), (Split::Test, per_object.1)] {
        let objects = set.split(split).len();
        if objects.checked_mul(n).is_none_or(|t| t > MAX_FRAMES) {
            bail!(
                "{n} frames for each of {objects} objects is more than the {MAX_FRAMES} frames \
                 one split may hold; lower --scale or the per-object counts"
            );
        }
    }
    Ok(())
}

/// Refuses to resume into `out` with other options than those its `collection.ron`
/// records, when it already holds frames: the rows written would mix two datasets. The
/// message names the option, the recorded value and the one given, and how to start afresh.
/// No record, or no frame written yet, is no refusal.
fn check_resume(out: &Path, wanted: &CollectionRecord) -> Result<()> {
    let path = out.join(RECORD_FILE);
    let has_frames = ["train", "test"].iter().any(|split| {
        std::fs::read_to_string(
            out.join(split)
                .join(tacpalm_perception::dataset::TARGETS_FILE),
        )
        .is_ok_and(|t| t.lines().skip(1).any(|l| !l.trim().is_empty()))
    });
    if !path.is_file() || !has_frames {
        return Ok(());
    }
    let afresh = format!(
        "to start afresh, remove {} (or write to another --out)",
        out.display()
    );
    let text = std::fs::read_to_string(&path)
        .with_context(|| format!("cannot read {}; {afresh}", path.display()))?;
    let recorded: CollectionRecord = ron::from_str(&text).with_context(|| {
        format!(
            "{} holds frames but its {RECORD_FILE} cannot be read; {afresh}",
            out.display()
        )
    })?;
    match first_changed_option(&recorded, wanted) {
        None => Ok(()),
        Some((option, was, now)) => bail!(
            "{} holds frames collected with {option} {was}, not {now}: resuming would mix two \
             datasets. Rerun with the recorded options (see {}), or, {afresh}",
            out.display(),
            path.display()
        ),
    }
}

/// The first option whose value differs between a recorded collection and a new one: its
/// name as given on the command line, the recorded value and the new one, as text.
fn first_changed_option(
    recorded: &CollectionRecord,
    wanted: &CollectionRecord,
) -> Option<(&'static str, String, String)> {
    fn show<T: Serialize>(v: &T) -> String {
        ron::to_string(v).unwrap_or_else(|e| format!("<not writable: {e}>"))
    }
    let raw = |p: &Option<Preprocessing>| match p {
        None => "given (raw frames)".to_string(),
        Some(_) => "not given (preprocessed frames)".to_string(),
    };
    let preprocessing = match (&recorded.preprocessing, &wanted.preprocessing) {
        (Some(was), Some(now)) => ("the scene's preprocessing", show(was), show(now)),
        (was, now) => ("--raw", raw(was), raw(now)),
    };
    [
        ("--seed", show(&recorded.seed), show(&wanted.seed)),
        (
            "--depth ± --depth-spread (range, mm)",
            show(&recorded.depth_mm),
            show(&wanted.depth_mm),
        ),
        (
            "frames per object (train, test; --train-per-object, --test-per-object, --scale)",
            show(&recorded.per_object),
            show(&wanted.per_object),
        ),
        ("--scene", show(&recorded.scene), show(&wanted.scene)),
        ("--sensor", show(&recorded.sensor), show(&wanted.sensor)),
        preprocessing,
        ("--objects", show(&recorded.objects), show(&wanted.objects)),
    ]
    .into_iter()
    .find(|(_, was, now)| was != now)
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
    let mut rng = SimRng::new(sample_seed(args.seed, split, object, k));
    let feature = random_feature(&spec, &mut rng);
    let depth = args.depth + rng.uniform(-args.depth_spread, args.depth_spread);
    let palm = *palm_start;
    world.place(Some(PlacedObject::with_feature_at(spec, &palm, feature)));
    world.reseed(rng.next_u64());
    let z = world
        .palm_z_for_depth(&palm, depth)
        .with_context(|| format!("{} is not under the palm", spec.name()))?;
    // A random moment, so the lighting drift varies across the set; each object's frames
    // are one session of the sensor, a tap every `COLLECT_TAP_S`, for a drawn sensor's creep.
    let t = rng.uniform(0.0, 60.0);
    world.start_session_at(k as f64 * COLLECT_TAP_S);
    let truth = world.render(&tacpalm_core::Pose { z, ..palm }, t, raw);
    let rel = truth.relative_pose.unwrap_or(feature);
    Ok([rel.x, rel.y, truth.indentation_mm, rel.yaw_deg])
}

/// The seed of sample `k` of object number `object` of `split`, from the run's `seed`.
pub(super) fn sample_seed(seed: u64, split: Split, object: usize, k: usize) -> u64 {
    let split_tag = match split {
        Split::Train => 1u64,
        Split::Test => 2,
    };
    seed ^ split_tag.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ ((object as u64) << 40) ^ k as u64
}

/// The sensor a dataset in `data` was collected on, as its `collection.ron` names it; `None`
/// for a folder with no record (a real set), an unreadable one, or one that names none.
pub fn recorded_sensor(data: &Path) -> Option<String> {
    let text = std::fs::read_to_string(data.join(RECORD_FILE)).ok()?;
    ron::from_str::<CollectionRecord>(&text).ok()?.sensor
}

/// The folder a dataset of this command lives in, for messages.
pub fn describe(out: &Path) -> String {
    format!("{} (train/, test/, collection.ron)", out.display())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn record(seed: u64) -> CollectionRecord {
        CollectionRecord {
            seed,
            per_object: (12, 5),
            depth_mm: (2.0, 4.0),
            objects: vec![("ellipsoid-80".into(), Split::Train)],
            preprocessing: Some(Preprocessing::default()),
            columns: "x".into(),
            scene: "scenes/default.ron".into(),
            sensor: Some("nominal sensor".into()),
            command: "collect".into(),
        }
    }

    #[test]
    fn each_changed_option_is_named_with_both_values() {
        assert_eq!(first_changed_option(&record(1), &record(1)), None);
        let changed = CollectionRecord {
            command: "another command line".into(),
            ..record(1)
        };
        assert_eq!(first_changed_option(&record(1), &changed), None);
        assert_eq!(
            first_changed_option(&record(1), &record(2)),
            Some(("--seed", "1".into(), "2".into()))
        );
        let raw = CollectionRecord {
            preprocessing: None,
            ..record(1)
        };
        let (option, was, now) = first_changed_option(&record(1), &raw).expect("differs");
        assert_eq!(option, "--raw");
        assert!(
            was.starts_with("not given") && now.starts_with("given"),
            "{was} {now}"
        );
        let deeper = CollectionRecord {
            depth_mm: (2.5, 4.0),
            ..record(1)
        };
        let (option, was, now) = first_changed_option(&record(1), &deeper).expect("differs");
        assert!(option.starts_with("--depth"), "{option}");
        assert_eq!((was.as_str(), now.as_str()), ("(2.0,4.0)", "(2.5,4.0)"));
        let scene = CollectionRecord {
            scene: "scenes/other.ron".into(),
            ..record(1)
        };
        assert_eq!(
            first_changed_option(&record(1), &scene).expect("differs").0,
            "--scene"
        );
    }

    #[test]
    fn a_resume_with_other_options_is_refused_once_frames_are_there() {
        let dir = tempfile::tempdir().expect("a temporary folder");
        let out = dir.path();
        let text = ron::ser::to_string_pretty(&record(1), ron::ser::PrettyConfig::default())
            .expect("written as RON");
        std::fs::write(out.join(RECORD_FILE), text).expect("written");
        // no frames yet: nothing to mix
        check_resume(out, &record(2)).expect("nothing written yet");
        std::fs::create_dir_all(out.join("train")).expect("created");
        std::fs::write(
            out.join("train").join("targets.csv"),
            "sensor_image,object,pose_x\nimage_0.png,a,1.0\n",
        )
        .expect("written");
        check_resume(out, &record(1)).expect("the same options resume");
        let e = format!("{:#}", check_resume(out, &record(2)).expect_err("refused"));
        assert!(
            e.contains("--seed 1, not 2") && e.contains("start afresh"),
            "{e}"
        );
        std::fs::write(out.join(RECORD_FILE), "(seed: oops").expect("written");
        let e = format!("{:#}", check_resume(out, &record(1)).expect_err("refused"));
        assert!(
            e.contains("cannot be read") && e.contains("start afresh"),
            "{e}"
        );
    }
}
