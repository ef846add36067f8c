//! `tacpalm bench frame`: the per-frame path ([`crate::frame_path`]) on synthetic camera frames
//! at the camera's resolution (default 1920×1080), each stage timed: preprocess, SSIM, the
//! contact decision, and on touching frames the CNN and the servo's command. Writes JSON;
//! `--frames-out DIR` also writes the frames and settings that `bench/frame_path.py` runs the
//! same path on in Python (OpenCV, scikit-image, PyTorch).
//!
//! Run it on one core (`taskset -c 0`): the path is single-threaded, and candle's threads
//! follow the cores it is given.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use image::GrayImage;
use serde::Serialize;
use tacpalm_contact::Threshold;
use tacpalm_core::{DEFAULT_CLOSING_AXIS_DEG, Pose};
use tacpalm_gripper::GripperPlugin;
use tacpalm_perception::PoseModel;
use tacpalm_sensor::preprocess::{Crop, Preprocessing};
use tacpalm_sim::World;
use tacpalm_sim::objects::{Family, ObjectSpec, Pose2};
use tacpalm_sim::render::CameraModel;
use tacpalm_strategy::CurvedEstimate;

use crate::commands::host::cpu_description;
use crate::experiments::stats::median;
use crate::frame_path::FramePath;
use crate::output::write_json;
use crate::scene::Scene;

/// Options of `bench frame`.
#[derive(Debug, Clone, clap::Args)]
pub struct FrameBenchArgs {
    /// Camera frame width, pixels.
    #[arg(long, default_value_t = 1920)]
    pub width: u32,
    /// Camera frame height, pixels.
    #[arg(long, default_value_t = 1080)]
    pub height: u32,
    /// Scene whose preprocessing (its crop scaled to this resolution), contact threshold and
    /// model set (with its `mirror` setting) the path uses.
    #[arg(long, default_value = "scenes/grasp_egg.ron")]
    pub scene: PathBuf,
    /// Timed frames (after 20 warm-up ones).
    #[arg(long, default_value_t = 300)]
    pub frames: usize,
    /// Write the result here as JSON (stdout always gets a summary).
    #[arg(long)]
    pub json: Option<PathBuf>,
    /// Also write the frames (`reference.png`, `contact_{i}.png`) and `settings.json` here, for
    /// `bench/frame_path.py`.
    #[arg(long)]
    pub frames_out: Option<PathBuf>,
}

/// One stage's times over the timed frames, ms.
#[derive(Debug, Clone, Serialize)]
pub struct StageTime {
    /// The stage.
    pub stage: &'static str,
    /// Median, ms.
    pub median_ms: f64,
    /// 90th percentile, ms.
    pub p90_ms: f64,
}

/// What `bench frame` measured.
#[derive(Debug, Clone, Serialize)]
pub struct FrameBench {
    /// Implementation measured.
    pub implementation: &'static str,
    /// Camera frame size, pixels.
    pub frame: (u32, u32),
    /// The crop at this resolution and the processed size, pixels.
    pub crop: (u32, u32, u32, u32),
    /// Processed frame size, pixels.
    pub processed: (u32, u32),
    /// The classifier's input side, pixels.
    pub cnn_input_px: usize,
    /// The input side of the regressor the touching frame's class went to, pixels (the
    /// classifier's when the set has no regressor for it).
    pub cnn_regressor_input_px: usize,
    /// Cores the process may use.
    pub cores: usize,
    /// The CPU, in words ([`cpu_description`]).
    pub cpu: String,
    /// Each stage.
    pub stages: Vec<StageTime>,
    /// Median of a whole frame without the CNN (preprocess + SSIM + decision), ms.
    pub frame_ms: f64,
    /// Median of a whole touching frame (with the CNN and the command), ms.
    pub touching_frame_ms: f64,
}

/// Frames that differ only in the sensor's noise, cycled through by the timing loop.
const CONTACT_FRAMES: usize = 4;

/// Runs the benchmark.
pub fn bench_frame(args: &FrameBenchArgs) -> Result<FrameBench> {
    if args.frames == 0 {
        bail!("--frames must be at least 1");
    }
    let scene = Scene::load(&args.scene)?;
    let origin = args.scene.display().to_string();
    let camera = CameraModel::with_resolution(args.width, args.height);
    let base = scene.world.sim().map(|s| s.camera).unwrap_or_default();
    let preprocessing = scaled_preprocessing(&scene.sensor.preprocessing, &base, &camera);
    let (reference, contacts) = frames(camera)?;
    let contact = scene.contact_config(&origin)?;
    let threshold = contact.threshold;
    let strategy = scene
        .strategy
        .with_context(|| format!("{origin} has no strategy section to take the servo from"))?;
    let models = scene
        .perception
        .as_ref()
        .with_context(|| format!("{origin} has no perception section to take the models from"))?;
    let mut model = PoseModel::load(&models.models)?;
    let closing_axis_deg = match scene.gripper {
        Some(gripper) => GripperPlugin::new(gripper)
            .with_context(|| format!("{origin}: gripper"))?
            .morphology()
            .closing_axis_deg(),
        None => DEFAULT_CLOSING_AXIS_DEG,
    };
    let mut path = FramePath::new(
        preprocessing.clone(),
        &reference,
        contact,
        strategy,
        closing_axis_deg,
    )?;
    if let Some(dir) = &args.frames_out {
        write_frames(dir, &reference, &contacts, &preprocessing, threshold)?;
    }

    let palm = Pose::new(300.0, 0.0, -40.0, 0.0);
    let mut times: [Vec<f64>; 5] = Default::default();
    let (mut frame_ms, mut touching_ms) = (Vec::new(), Vec::new());
    let mut class = 0;
    let ms = |t: Instant| t.elapsed().as_secs_f64() * 1e3;
    for i in 0..args.frames + 20 {
        let raw = &contacts[i % CONTACT_FRAMES];
        let t0 = Instant::now();
        path.preprocess(raw)?;
        let t1 = Instant::now();
        let ssim = path.measure()?;
        let t2 = Instant::now();
        let decision = path.decide_contact(ssim, &palm, None);
        let t3 = Instant::now();
        let guess = path.perceive(&mut model, models.mirror)?;
        let t4 = Instant::now();
        class = guess.class;
        let estimate = CurvedEstimate {
            x_mm: guess.estimate.x_mm,
            y_mm: guess.estimate.y_mm,
            yaw_deg: guess.estimate.yaw_deg,
        };
        let command = path.command(&palm, &estimate);
        let t5 = Instant::now();
        std::hint::black_box((decision, command));
        if i < 20 {
            continue;
        }
        for (k, (a, b)) in [(t0, t1), (t1, t2), (t2, t3), (t3, t4), (t4, t5)]
            .into_iter()
            .enumerate()
        {
            times[k].push((b - a).as_secs_f64() * 1e3);
        }
        frame_ms.push((t3 - t0).as_secs_f64() * 1e3);
        touching_ms.push(ms(t0));
    }
    let names = ["preprocess", "ssim", "decide", "cnn", "command"];
    let stages = names
        .iter()
        .zip(times)
        .map(|(&stage, t)| StageTime {
            stage,
            median_ms: median(t.clone()).unwrap_or(f64::NAN),
            p90_ms: percentile(t, 0.9),
        })
        .collect();
    let crop = preprocessing
        .crop
        .map_or((0, 0, args.width, args.height), |c| {
            (c.x, c.y, c.width, c.height)
        });
    let regressor_px = model.regressor_input_px(class);
    let classifier_px = model.classifier_input_px().or(regressor_px).unwrap_or(0);
    let result = FrameBench {
        implementation: "tacpalm",
        frame: (args.width, args.height),
        crop,
        processed: path.processed().dimensions(),
        cnn_input_px: classifier_px,
        cnn_regressor_input_px: regressor_px.unwrap_or(classifier_px),
        cores: std::thread::available_parallelism().map_or(1, |n| n.get()),
        cpu: cpu_description(),
        stages,
        frame_ms: median(frame_ms).unwrap_or(f64::NAN),
        touching_frame_ms: median(touching_ms).unwrap_or(f64::NAN),
    };
    if let Some(path) = &args.json {
        write_json(path, &result)?;
    }
    Ok(result)
}

/// The scene's preprocessing for a camera of another resolution: the crop scaled about the
/// frame's centre by the lens's scale (the skin's disc grows with the shorter side).
pub fn scaled_preprocessing(
    scene: &Preprocessing,
    base: &CameraModel,
    camera: &CameraModel,
) -> Preprocessing {
    let k = f64::from(camera.width.min(camera.height)) / f64::from(base.width.min(base.height));
    let crop = scene.crop.map(|c| {
        let (w, h) = (
            (f64::from(c.width) * k).round(),
            (f64::from(c.height) * k).round(),
        );
        let cx = f64::from(camera.width) / 2.0 - (f64::from(base.width) / 2.0 - f64::from(c.x)) * k;
        let cy =
            f64::from(camera.height) / 2.0 - (f64::from(base.height) / 2.0 - f64::from(c.y)) * k;
        let fit = |v: f64, size: f64, limit: u32| v.round().clamp(0.0, f64::from(limit) - size);
        Crop {
            x: fit(cx, w, camera.width) as u32,
            y: fit(cy, h, camera.height) as u32,
            width: w as u32,
            height: h as u32,
        }
    });
    Preprocessing { crop, ..*scene }
}

/// A free-palm reference frame and [`CONTACT_FRAMES`] frames of a 3 mm contact on a 55 mm
/// hemisphere, 2 mm off-centre.
fn frames(camera: CameraModel) -> Result<(GrayImage, Vec<GrayImage>)> {
    let spec = ObjectSpec {
        family: Family::Hemisphere,
        size_mm: 55.0,
    };
    let palm = Pose::new(300.0, 0.0, 0.0, 0.0);
    let feature = Pose2 {
        x: 2.0,
        y: -1.0,
        yaw_deg: 0.0,
    };
    let placed = tacpalm_sim::PlacedObject::with_feature_at(spec, &palm, feature);
    let mut world = World::new(-100.0, Some(placed), Default::default(), camera, 7)?;
    let touch = world
        .palm_z_for_depth(&palm, 3.0)
        .context("the benchmark's object is not under the palm")?;
    let mut reference = GrayImage::new(0, 0);
    world.render(
        &Pose {
            z: touch + 8.0,
            ..palm
        },
        0.0,
        &mut reference,
    );
    let contacts = (0..CONTACT_FRAMES)
        .map(|i| {
            let mut frame = GrayImage::new(0, 0);
            world.render(&Pose { z: touch, ..palm }, 0.1 * i as f64, &mut frame);
            frame
        })
        .collect();
    Ok((reference, contacts))
}

/// The frames and the settings, for the Python side.
fn write_frames(
    dir: &std::path::Path,
    reference: &GrayImage,
    contacts: &[GrayImage],
    preprocessing: &Preprocessing,
    threshold: Threshold,
) -> Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let save = |img: &GrayImage, name: String| {
        img.save(dir.join(&name))
            .with_context(|| format!("writing {}", dir.join(name).display()))
    };
    save(reference, "reference.png".into())?;
    for (i, c) in contacts.iter().enumerate() {
        save(c, format!("contact_{i}.png"))?;
    }
    let settings = serde_json::json!({
        "preprocessing": preprocessing,
        "threshold": threshold.get(),
    });
    write_json(&dir.join("settings.json"), &settings)
}

fn percentile(mut v: Vec<f64>, q: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    v.get(((v.len() as f64 - 1.0) * q).round() as usize)
        .copied()
        .unwrap_or(f64::NAN)
}
impl std::fmt::Display for FrameBench {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(
            f,
            "per-frame path, {}×{} → crop {}×{} → {}×{} (CNN at {}²), {} core(s):",
            self.frame.0,
            self.frame.1,
            self.crop.2,
            self.crop.3,
            self.processed.0,
            self.processed.1,
            self.cnn_input_px,
            self.cores
        )?;
        for s in &self.stages {
            writeln!(
                f,
                "  {:<11} median {:7.3} ms   p90 {:7.3} ms",
                s.stage, s.median_ms, s.p90_ms
            )?;
        }
        write!(
            f,
            "  frame (preprocess + SSIM + decision) {:.3} ms; touching frame (+ CNN + command) {:.3} ms",
            self.frame_ms, self.touching_frame_ms
        )
    }
}
