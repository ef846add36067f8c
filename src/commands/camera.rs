//! `tacpalm camera`: set up a palm camera. It grabs raw frames of the free skin from the
//! scene's frame source (the synthetic world, the robot's camera, a folder), finds the skin's
//! disc and pins, proposes the crop (the square around the disc) and the adaptive threshold
//! that shows the pipeline every pin, reports pin count, brightness and noise, saves a raw and
//! a processed frame to look at, and writes the proposal into a copy of the scene.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use bevy_ecs::query::With;
use image::GrayImage;
use tacpalm_core::{Palm, SensorFrame};
use tacpalm_sensor::preprocess::{Preprocessing, Preprocessor, Resize};
use tacpalm_sensor::setup::{Proposal, propose};

use crate::assemble::build_app;
use crate::output::{write_atomic, write_png};
use crate::scene::{Scene, parse_ron};

/// Options of `camera`.
#[derive(Debug, Clone, clap::Args)]
pub struct CameraArgs {
    /// Scene whose frame source to read (its world: `Sim`, `Mg400` with its `frames`, or
    /// `Folder`); the palm must touch nothing while the frames are taken.
    #[arg(long, default_value = "scenes/default.ron")]
    pub scene: PathBuf,
    /// Frames to grab (two or more also measure the noise).
    #[arg(long, default_value_t = 5)]
    pub frames: usize,
    /// Side of the processed frame, pixels (the network input's and SSIM's frame).
    #[arg(long, default_value_t = 128)]
    pub side: u32,
    /// Folder for `raw.png` and `processed.png`.
    #[arg(long, default_value = "out/camera")]
    pub out: PathBuf,
    /// Where to write the scene with the proposed preprocessing; default: beside the scene,
    /// `<name>-camera.ron` (relative paths in a scene are relative to its folder).
    #[arg(long)]
    pub write_scene: Option<PathBuf>,
}

/// What `camera` found and wrote.
#[derive(Debug, Clone)]
pub struct CameraSummary {
    /// The proposal.
    pub proposal: Proposal,
    /// The raw frames' size, pixels.
    pub frame: (u32, u32),
    /// The scene copy written.
    pub scene: PathBuf,
    /// The folder of the two frames.
    pub out: PathBuf,
}

impl std::fmt::Display for CameraSummary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let p = &self.proposal;
        let (w, h) = self.frame;
        writeln!(
            f,
            "frame {w}x{h}; skin disc at ({:.1}, {:.1}) px, radius {:.1} px",
            p.disc.centre_px.0, p.disc.centre_px.1, p.disc.radius_px
        )?;
        writeln!(
            f,
            "pins: {} in the raw frame (above grey level {}), {} after preprocessing",
            p.pins_in_frame, p.pin_level, p.pins_processed
        )?;
        let noise = p
            .noise_sigma
            .map_or("— (one frame)".to_string(), |n| format!("{n:.2}"));
        writeln!(
            f,
            "brightness {:.1} grey levels inside the disc; noise {noise}",
            p.brightness
        )?;
        let ron = ron::to_string(&p.preprocessing).map_err(|_| std::fmt::Error)?;
        writeln!(f, "preprocessing: {ron}")?;
        writeln!(
            f,
            "(the same pin count for offsets {} to {})",
            p.offset_range.0, p.offset_range.1
        )?;
        write!(
            f,
            "wrote {} and {}/raw.png, processed.png",
            self.scene.display(),
            self.out.display()
        )
    }
}

/// Runs the set-up.
pub fn camera(args: &CameraArgs) -> Result<CameraSummary> {
    if args.frames == 0 {
        bail!("--frames must be at least 1");
    }
    if !(16..=tacpalm_sensor::preprocess::MAX_RESIZE_SIDE).contains(&args.side) {
        bail!(
            "--side must lie in 16..={}, got {}",
            tacpalm_sensor::preprocess::MAX_RESIZE_SIDE,
            args.side
        );
    }
    let scene = Scene::load(&args.scene)?;
    let frames = grab_frames(&scene, &args.scene, args.frames)?;
    let resize = Resize {
        width: args.side,
        height: args.side,
    };
    let proposal = propose(&frames, resize).with_context(|| {
        format!(
            "looking at {} frames of {}",
            frames.len(),
            args.scene.display()
        )
    })?;
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    let mut processed = GrayImage::new(1, 1);
    Preprocessor::new(proposal.preprocessing.clone())?.process(&frames[0], &mut processed)?;
    write_png(&frames[0], &args.out.join("raw.png"))?;
    write_png(&processed, &args.out.join("processed.png"))?;
    let scene_out = args
        .write_scene
        .clone()
        .unwrap_or_else(|| beside(&args.scene));
    write_scene_copy(&args.scene, &scene_out, &proposal.preprocessing)?;
    Ok(CameraSummary {
        frame: frames[0].dimensions(),
        proposal,
        scene: scene_out,
        out: args.out.clone(),
    })
}

/// `n` new raw frames from the scene's frame source, taken before anything moves the palm:
/// the scene runs with no preprocessing, perception, strategy or fingers.
fn grab_frames(scene: &Scene, path: &Path, n: usize) -> Result<Vec<GrayImage>> {
    let mut raw = scene.clone();
    raw.sensor.preprocessing = Preprocessing::default();
    raw.sensor.health.min_pins = None;
    raw.perception = None;
    raw.strategy = None;
    raw.gripper = None;
    let mut app = build_app(&raw, &path.display().to_string())?;
    app.finish();
    app.cleanup();
    let mut frames = Vec::with_capacity(n);
    let mut last = None;
    // Every frame period a new frame, at most: a few periods per frame are plenty.
    for _ in 0..(n * 20).max(100) {
        app.update();
        let mut q = app.world_mut().query_filtered::<&SensorFrame, With<Palm>>();
        let frame = q
            .single(app.world())
            .context("the scene has no palm camera")?;
        if frame.image.width() > 1 && last != Some(frame.sequence) {
            last = Some(frame.sequence);
            frames.push(frame.image.clone());
            if frames.len() == n {
                return Ok(frames);
            }
        }
    }
    bail!(
        "{} gave {} of the {n} frames asked for; is the camera delivering frames?",
        path.display(),
        frames.len()
    )
}

/// `<name>-camera.ron` beside the scene `path`.
fn beside(path: &Path) -> PathBuf {
    let stem = path.file_stem().and_then(|s| s.to_str()).unwrap_or("scene");
    path.with_file_name(format!("{stem}-camera.ron"))
}

/// Writes the scene at `from` into `to` with `preprocessing`, every other setting as the file
/// sets it or by its default, written out in full (comments are not kept).
fn write_scene_copy(from: &Path, to: &Path, preprocessing: &Preprocessing) -> Result<()> {
    let text =
        std::fs::read_to_string(from).with_context(|| format!("reading {}", from.display()))?;
    let mut scene: Scene = parse_ron(&text, from)?;
    scene.sensor.preprocessing = preprocessing.clone();
    let pretty = ron::ser::PrettyConfig::default();
    let header = format!(
        "// {} with the preprocessing `tacpalm camera` proposed.\n",
        from.display()
    );
    let body = ron::ser::to_string_pretty(&scene, pretty)?;
    write_atomic(to, format!("{header}{body}\n").as_bytes())
        .with_context(|| format!("writing {}", to.display()))
}
