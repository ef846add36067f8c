//! `tacpalm stand-in edge`: a stand-in for a published TacTip edge dataset, rendered on the
//! synthetic world and written in the lab's own layouts, for developing and checking what
//! real data meets when the real sets are not at hand.
//!
//! Each frame is the straight edge of a cuboid (`cuboid-60`) pressed into the palm at an edge
//! angle drawn uniformly over the full circle, an offset (the palm centre's signed distance
//! to the edge along its outward normal) drawn uniformly from ±`--offset-mm` and a depth
//! drawn uniformly from `--depth-mm`, through the scene's preprocessing (binary frames). The
//! labels are the truth of the frame rendered (its relative pose and indentation), as
//! `collect` writes them. Layouts:
//! - `edge-331` (the Bristol 331-pin edge set): `csv_train/` and `csv_val/`, each with its own
//!   `images/` and a `targets.csv` of `sensor_image,obj_pose,pose_1..pose_6,move_1..move_6`,
//!   `obj_pose` a quoted list, the offset in `pose_2`, the depth in `pose_3` (mm), the angle
//!   in `pose_6` (degrees), the other poses 0; the skin has 331 pins (10 rings).
//! - `mg400-127` (the 127-pin MG400 edge set): `train/` and `test/` with a `targets.csv` of
//!   `image_name,pose_id,pose_x..pose_Rz,sensor_video` (offset `pose_y`, depth `pose_z`, angle
//!   `pose_Rz`) and a `meta.json` naming the image folder, the frames in `frames_bw/` beside;
//!   the scene's skin (127 pins).
//!
//! Every frame comes from its own seed (run seed, split, index), so a run is the same bits
//! for a seed; it is written into `OUT.partial/` and renamed to `OUT` when complete, and an
//! interrupted run resumes there (the same options) where it stopped.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use image::GrayImage;
use serde::{Deserialize, Serialize};
use tacpalm_sensor::preprocess::{AdaptiveThreshold, Preprocessing, Preprocessor, Resize};
use tacpalm_sim::objects::{Family, ObjectSpec, Pose2};
use tacpalm_sim::rng::SimRng;
use tacpalm_sim::{PlacedObject, World};

use crate::experiments::load_sim_scene;
use crate::output::write_atomic;
use crate::progress::progress_bar;

/// `stand-in`'s datasets.
#[derive(Debug, Clone, clap::Subcommand)]
pub enum StandIn {
    /// A straight edge over the full circle of edge angle, in a published edge set's layout.
    Edge(EdgeArgs),
}

/// The published layout to write.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, Serialize, Deserialize)]
pub enum Layout {
    /// The 331-pin Bristol edge set: `csv_train/` + `csv_val/`, own `images/` each, quoted
    /// `obj_pose`, offset `pose_2`, depth `pose_3`, angle `pose_6`; a 331-pin skin, 128×128.
    #[value(name = "edge-331")]
    Edge331,
    /// The 127-pin MG400 edge set: `train/` + `test/` naming `image_name`s in `frames_bw/`
    /// beside (each split's `meta.json` says so), offset `pose_y`, depth `pose_z`, angle
    /// `pose_Rz`; the scene's 127-pin skin, 256×256.
    #[value(name = "mg400-127")]
    Mg400,
}

impl Layout {
    /// The split folders, training first.
    fn splits(self) -> [&'static str; 2] {
        match self {
            Layout::Edge331 => ["csv_train", "csv_val"],
            Layout::Mg400 => ["train", "test"],
        }
    }

    /// The frame side the published set has, pixels.
    fn default_px(self) -> u32 {
        match self {
            Layout::Edge331 => 128,
            Layout::Mg400 => 256,
        }
    }

    /// The header of a split's `targets.csv`.
    fn header(self) -> Vec<String> {
        match self {
            Layout::Edge331 => ["sensor_image", "obj_pose"]
                .into_iter()
                .map(String::from)
                .chain((1..=6).map(|i| format!("pose_{i}")))
                .chain((1..=6).map(|i| format!("move_{i}")))
                .collect(),
            Layout::Mg400 => [
                "image_name",
                "pose_id",
                "pose_x",
                "pose_y",
                "pose_z",
                "pose_Rx",
                "pose_Ry",
                "pose_Rz",
                "sensor_video",
            ]
            .into_iter()
            .map(String::from)
            .collect(),
        }
    }

    /// Row `index` (from 0 within the split; `number` from 1 over the dataset) of a frame
    /// with offset, depth (mm) and edge angle (degrees).
    fn row(self, index: usize, number: usize, label: &Label) -> Vec<String> {
        let [offset, depth, angle] = [label.offset_mm, label.depth_mm, label.angle_deg];
        let image = image_name(number);
        match self {
            Layout::Edge331 => {
                let mut row = vec![image, "[0, 0, 0, 0, 0, -48]".to_string()];
                row.extend(["0".into(), num(offset), num(depth), "0".into()]);
                row.extend(["0".into(), num(angle)]);
                row.extend(std::iter::repeat_n("0".to_string(), 6));
                row
            }
            Layout::Mg400 => vec![
                image,
                (index + 1).to_string(),
                "0".into(),
                num(offset),
                num(depth),
                "0".into(),
                "0".into(),
                num(angle),
                format!("video_{number}.mp4"),
            ],
        }
    }
}

/// A label as the CSV holds it: enough digits that the value read back is the one rendered.
fn num(v: f64) -> String {
    format!("{v:.6}")
}

fn image_name(number: usize) -> String {
    format!("image_{number}.png")
}

/// Options of `stand-in edge`.
#[derive(Debug, Clone, clap::Args)]
#[command(
    about = "Render a stand-in for a published TacTip edge dataset (full-circle edge angle), \
             in the lab's layout",
    long_about = "Render a stand-in for a published TacTip edge dataset on the synthetic world: \
                  the straight edge of a 60 mm cuboid at an edge angle uniform over the full \
                  circle, an offset (the palm centre's signed distance to the edge along its \
                  outward normal) uniform in ±--offset-mm and a depth uniform in --depth-mm, \
                  each frame through the scene's preprocessing (binary), labelled with the \
                  truth of the frame rendered. Written in the published layout --layout names \
                  (no object column: a dataset of one shape), into OUT.partial/ and renamed to \
                  OUT when complete; an interrupted run resumes. Example:\n\n  \
                  tacpalm stand-in edge --out data/stand-in-edge --train 4000 --test 1000"
)]
pub struct EdgeArgs {
    /// Output folder (must not exist yet; OUT.partial/ holds an unfinished run).
    #[arg(long)]
    pub out: PathBuf,
    /// Which published layout (and skin, frame size) to write.
    #[arg(long, value_enum, default_value = "edge-331")]
    pub layout: Layout,
    /// Frames in the training split.
    #[arg(long, default_value_t = 4000)]
    pub train: usize,
    /// Frames in the held-out split.
    #[arg(long, default_value_t = 1000)]
    pub test: usize,
    /// Seed of every pose and of the sensor noise.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Half-range of the edge offset, mm (offset uniform in ±this).
    #[arg(long, default_value_t = 6.0)]
    pub offset_mm: f64,
    /// Depth range, mm: `LOW,HIGH` (uniform).
    #[arg(long, value_delimiter = ',', num_args = 2, default_values_t = [3.0, 5.0])]
    pub depth_mm: Vec<f64>,
    /// Half-range of the edge angle, degrees (uniform in ±this; 180: the full circle).
    #[arg(long, default_value_t = 180.0)]
    pub angle_deg: f64,
    /// Frame side, pixels (default: the layout's, 128 for edge-331 and 256 for mg400-127).
    #[arg(long)]
    pub px: Option<u32>,
    /// Scene whose skin, camera and preprocessing to use (the layout sets the pin count and
    /// the frame size).
    #[arg(long, default_value = "scenes/default.ron")]
    pub scene: PathBuf,
}

/// The parameters of a stand-in, written beside it as `stand_in.json` (and checked when a run
/// resumes).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StandInRecord {
    /// The layout.
    pub layout: Layout,
    /// Frames per split: training, held out.
    pub frames: (usize, usize),
    /// Seed.
    pub seed: u64,
    /// Offset range, mm.
    pub offset_mm: (f64, f64),
    /// Depth range, mm.
    pub depth_mm: (f64, f64),
    /// Edge angle range, degrees.
    pub angle_deg: (f64, f64),
    /// Frame side, pixels.
    pub px: u32,
    /// Pins on the skin.
    pub pins: u32,
    /// The object rendered.
    pub object: String,
    /// The scene the world came from.
    pub scene: String,
    /// What the label columns hold.
    pub columns: String,
}

/// File name of the stand-in's parameters, beside its splits.
pub const RECORD_FILE: &str = "stand_in.json";

/// The object whose straight edge the stand-in renders.
const OBJECT: (Family, f64) = (Family::Cuboid, 60.0);

/// One frame's truth.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Label {
    /// Signed distance from the palm centre to the edge along its outward normal, mm.
    pub offset_mm: f64,
    /// Indentation depth, mm.
    pub depth_mm: f64,
    /// Edge angle (its outward normal's yaw in the palm frame), degrees in [−180, 180).
    pub angle_deg: f64,
}

/// What a stand-in run did.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct StandInSummary {
    /// Frames rendered by this run.
    pub written: usize,
    /// Frames an interrupted run had written.
    pub resumed: usize,
    /// The dataset folder.
    pub out: PathBuf,
    /// The split folders.
    pub splits: [&'static str; 2],
}

impl std::fmt::Display for StandInSummary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "wrote {} frames ({} were already there) to {} ({}/, {}/, {RECORD_FILE})",
            self.written,
            self.resumed,
            self.out.display(),
            self.splits[0],
            self.splits[1]
        )
    }
}

/// Runs `stand-in`.
pub fn stand_in(command: &StandIn) -> Result<StandInSummary> {
    match command {
        StandIn::Edge(args) => stand_in_edge(args),
    }
}

/// Renders and writes the edge stand-in (resuming an interrupted run).
pub fn stand_in_edge(args: &EdgeArgs) -> Result<StandInSummary> {
    let (lo, hi) = match args.depth_mm[..] {
        [lo, hi] => (lo, hi),
        _ => bail!("--depth-mm takes LOW,HIGH"),
    };
    if !(lo > 0.0 && lo <= hi && hi.is_finite()) {
        bail!("--depth-mm {lo},{hi} must be 0 < LOW ≤ HIGH, mm");
    }
    if !(args.offset_mm >= 0.0 && args.offset_mm <= 12.0) {
        bail!(
            "--offset-mm {} must lie in [0, 12] (the palm's perceptual field)",
            args.offset_mm
        );
    }
    if !(args.angle_deg >= 0.0 && args.angle_deg <= 180.0) {
        bail!("--angle-deg {} must lie in [0, 180]", args.angle_deg);
    }
    if args.train == 0 || args.test == 0 {
        bail!("--train and --test must each be at least 1 frame");
    }
    if args.out.exists() {
        bail!(
            "{} exists already; remove it or write to another --out",
            args.out.display()
        );
    }
    let (scene, mut sim) = load_sim_scene(&args.scene)?;
    let px = args.px.unwrap_or(args.layout.default_px());
    if !(32..=1024).contains(&px) {
        bail!("--px {px} must lie in [32, 1024]");
    }
    if args.layout == Layout::Edge331 {
        // 331 pins: 10 hexagonal rings, spaced (and sized) to cover the same disc as the
        // scene's 6 rings of 3 mm do.
        let scale = f64::from(sim.skin.pin_rings) / 10.0;
        sim.skin.pin_rings = 10;
        sim.skin.pin_spacing_mm *= scale;
        sim.skin.pin_diameter_mm *= scale;
    }
    let rings = sim.skin.pin_rings;
    let pins = 3 * rings * (rings + 1) + 1;
    let preprocessing = preprocessing_at(&scene.sensor.preprocessing, px);
    let mut preprocessor =
        Preprocessor::new(preprocessing).context("the scene's sensor.preprocessing is invalid")?;
    let spec = ObjectSpec::new(OBJECT.0, OBJECT.1)?;
    let record = StandInRecord {
        layout: args.layout,
        frames: (args.train, args.test),
        seed: args.seed,
        offset_mm: (-args.offset_mm, args.offset_mm),
        depth_mm: (lo, hi),
        angle_deg: (-args.angle_deg, args.angle_deg),
        px,
        pins,
        object: spec.name(),
        scene: args.scene.display().to_string(),
        columns: match args.layout {
            Layout::Edge331 => "pose_2: edge offset (palm centre to edge along its outward normal), mm; pose_3: depth, mm; pose_6: edge angle, degrees; other poses 0",
            Layout::Mg400 => "pose_y: edge offset (palm centre to edge along its outward normal), mm; pose_z: depth, mm; pose_Rz: edge angle, degrees; other poses 0",
        }
        .into(),
    };
    let partial = partial_dir(&args.out);
    start_or_resume(&partial, &record)?;
    let mut world = World::for_sensor(sim.table_z_mm, None, sim.sensor(), args.seed)?;
    let mut summary = StandInSummary {
        written: 0,
        resumed: 0,
        out: args.out.clone(),
        splits: args.layout.splits(),
    };
    let (mut raw, mut frame) = (GrayImage::new(1, 1), GrayImage::new(1, 1));
    let mut first_number = 1;
    for (si, (split, n)) in args
        .layout
        .splits()
        .into_iter()
        .zip([args.train, args.test])
        .enumerate()
    {
        let dir = partial.join(split);
        let images = match args.layout {
            Layout::Edge331 => dir.join("images"),
            Layout::Mg400 => partial.join("frames_bw"),
        };
        std::fs::create_dir_all(&images)
            .with_context(|| format!("creating {}", images.display()))?;
        if args.layout == Layout::Mg400 {
            let meta = serde_json::json!({
                "image_dir": format!("../frames_bw"),
                "sensor": "tactip-127 (stand-in: TacPalm's synthetic world)",
                "robot": "MG400",
            });
            write_atomic(
                &dir.join("meta.json"),
                serde_json::to_string_pretty(&meta)?.as_bytes(),
            )?;
        }
        let mut rows = RowsFile::open(&dir.join("targets.csv"), &args.layout.header())?;
        let done = rows.rows;
        if done > n {
            bail!("{} holds more rows than asked for", dir.display());
        }
        summary.resumed += done;
        let bar = progress_bar(n as u64, &format!("rendering {split}"));
        bar.set_position(done as u64);
        for index in done..n {
            let mut rng = SimRng::new(
                args.seed
                    ^ (si as u64 + 1).wrapping_mul(0x9E37_79B9_7F4A_7C15)
                    ^ ((index as u64) << 20),
            );
            let wanted = Label {
                offset_mm: rng.uniform(-args.offset_mm, args.offset_mm),
                depth_mm: rng.uniform(lo, hi),
                angle_deg: rng.uniform(-args.angle_deg, args.angle_deg),
            };
            let noise_seed = rng.next_u64();
            let t = rng.uniform(0.0, 60.0);
            let label = render_edge(
                &mut world,
                &sim.arm_start,
                spec,
                &wanted,
                (noise_seed, t),
                &mut raw,
            )?;
            preprocessor.process(&raw, &mut frame)?;
            // Each split of edge-331 numbers its own images from 1; mg400-127's share a folder.
            let number = match args.layout {
                Layout::Edge331 => index + 1,
                Layout::Mg400 => first_number + index,
            };
            let path = images.join(image_name(number));
            frame
                .save(&path)
                .with_context(|| format!("writing {}", path.display()))?;
            rows.append(&args.layout.row(index, number, &label))?;
            summary.written += 1;
            bar.inc(1);
        }
        bar.finish_and_clear();
        first_number += n;
    }
    std::fs::rename(&partial, &args.out)
        .with_context(|| format!("renaming {} to {}", partial.display(), args.out.display()))?;
    Ok(summary)
}

/// The scene's preprocessing with its resize set to `px`×`px` and its threshold block scaled
/// with it (the scene's block is for 128×128 frames), kept odd.
fn preprocessing_at(scene: &Preprocessing, px: u32) -> Preprocessing {
    let mut p = scene.clone();
    let from = p.resize.map_or(128, |r| r.width.max(1));
    p.resize = Some(Resize {
        width: px,
        height: px,
    });
    if let Some(t) = p.threshold.as_mut() {
        let block = (f64::from(t.block) * f64::from(px) / f64::from(from)).round() as u32;
        *t = AdaptiveThreshold {
            block: (block | 1).max(3),
            ..*t
        };
    }
    p
}

/// Renders the edge of `spec` at the offset and angle `wanted` asks for, pressed in by its
/// depth, with the sensor noise of `(seed, time)`, into `raw`; returns the truth of the frame
/// rendered (its relative pose and indentation).
pub fn render_edge(
    world: &mut World,
    palm: &tacpalm_core::Pose,
    spec: ObjectSpec,
    wanted: &Label,
    (seed, time_s): (u64, f64),
    raw: &mut GrayImage,
) -> Result<Label> {
    let feature = Pose2 {
        x: wanted.offset_mm,
        y: 0.0,
        yaw_deg: wanted.angle_deg,
    };
    world.place(Some(PlacedObject::with_feature_at(spec, palm, feature)));
    world.reseed(seed);
    let z = world
        .palm_z_for_depth(palm, wanted.depth_mm)
        .with_context(|| format!("{} is not under the palm", spec.name()))?;
    let truth = world.render(&tacpalm_core::Pose { z, ..*palm }, time_s, raw);
    let rel = truth.relative_pose.unwrap_or(feature);
    Ok(Label {
        offset_mm: rel.x,
        depth_mm: truth.indentation_mm,
        angle_deg: tacpalm_core::wrap_deg(rel.yaw_deg, 360.0),
    })
}

/// `OUT.partial`, where an unfinished run writes.
fn partial_dir(out: &Path) -> PathBuf {
    let mut name = out.file_name().unwrap_or_default().to_os_string();
    name.push(".partial");
    out.with_file_name(name)
}

/// Creates `partial` with `record`, or checks that the unfinished run there was started with
/// the same parameters.
fn start_or_resume(partial: &Path, record: &StandInRecord) -> Result<()> {
    let path = partial.join(RECORD_FILE);
    if path.is_file() {
        let text = std::fs::read_to_string(&path)?;
        let was: StandInRecord = serde_json::from_str(&text).with_context(|| {
            format!(
                "{} cannot be read; remove {}",
                path.display(),
                partial.display()
            )
        })?;
        if was != *record {
            bail!(
                "{} holds an unfinished stand-in with other options ({}); rerun with those, or \
                 remove it to start afresh",
                partial.display(),
                text.trim()
            );
        }
        return Ok(());
    }
    std::fs::create_dir_all(partial).with_context(|| format!("creating {}", partial.display()))?;
    write_atomic(&path, serde_json::to_string_pretty(record)?.as_bytes())?;
    Ok(())
}

/// A split's `targets.csv`, appended row by row (each flushed), resumed after its last
/// complete row.
struct RowsFile {
    writer: csv::Writer<std::fs::File>,
    rows: usize,
}

impl RowsFile {
    fn open(path: &Path, header: &[String]) -> Result<Self> {
        let text = std::fs::read_to_string(path).unwrap_or_default();
        // Complete lines only (no field holds a line break); the header must match.
        let complete = &text[..text.rfind('\n').map_or(0, |i| i + 1)];
        let mut lines = complete.lines();
        let mut rows = 0;
        let mut header_line = String::new();
        {
            let mut w = csv::Writer::from_writer(Vec::new());
            w.write_record(header)?;
            header_line.push_str(String::from_utf8(w.into_inner()?)?.trim_end());
        }
        let keep = match lines.next() {
            Some(h) if h == header_line => {
                rows = lines.filter(|l| !l.is_empty()).count();
                complete.to_string()
            }
            _ => format!("{header_line}\n"),
        };
        std::fs::write(path, &keep).with_context(|| format!("writing {}", path.display()))?;
        let file = std::fs::OpenOptions::new()
            .append(true)
            .open(path)
            .with_context(|| format!("opening {}", path.display()))?;
        Ok(Self {
            writer: csv::WriterBuilder::new()
                .has_headers(false)
                .from_writer(file),
            rows,
        })
    }

    fn append(&mut self, row: &[String]) -> Result<()> {
        self.writer.write_record(row)?;
        self.writer.flush()?;
        self.rows += 1;
        Ok(())
    }
}
