//! Small tools for TacTip users: `tacpalm ssim A B` and `tacpalm render …`.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use image::GrayImage;
use tacpalm_core::Pose;
use tacpalm_sensor::preprocess::{Crop, Preprocessing, Preprocessor};
use tacpalm_sim::objects::{Family, ObjectSpec, Pose2};
use tacpalm_sim::{SimConfig, World};

use crate::experiments::load_sim_scene;
use crate::output::write_png;
use crate::trials::trial_world;

/// Options of `ssim`.
#[derive(Debug, Clone, clap::Args)]
pub struct SsimArgs {
    /// First image (PNG; colour is converted to gray).
    pub a: PathBuf,
    /// Second image, same size as the first.
    pub b: PathBuf,
    /// Apply this scene's preprocessing to both images first, as the contact detector does.
    #[arg(long)]
    pub scene: Option<PathBuf>,
}

/// SSIM of two image files (Wang et al. 2004; the contact detector's definition).
pub fn ssim_of_files(args: &SsimArgs) -> Result<f64> {
    let load = |p: &Path| -> Result<GrayImage> {
        Ok(image::open(p)
            .with_context(|| format!("cannot read image {}", p.display()))?
            .to_luma8())
    };
    let (mut a, mut b) = (load(&args.a)?, load(&args.b)?);
    if let Some(reason) = size_mismatch(&args.a, &a, &args.b, &b) {
        bail!(reason);
    }
    if let Some(scene) = &args.scene {
        let (scene, _) = load_sim_scene(scene)?;
        let mut pre = Preprocessor::new(scene.sensor.preprocessing)?;
        let (mut pa, mut pb) = (GrayImage::new(1, 1), GrayImage::new(1, 1));
        pre.process(&a, &mut pa)
            .with_context(|| format!("preprocessing {}", args.a.display()))?;
        pre.process(&b, &mut pb)
            .with_context(|| format!("preprocessing {}", args.b.display()))?;
        (a, b) = (pa, pb);
    }
    tacpalm_sensor::ssim::ssim(&a, &b)
        .with_context(|| format!("comparing {} with {}", args.a.display(), args.b.display()))
}

/// Why two images cannot be compared: they differ in size (SSIM compares pixel by pixel,
/// and a scene's preprocessing expects one camera's frames), naming both files and sizes.
fn size_mismatch(a_path: &Path, a: &GrayImage, b_path: &Path, b: &GrayImage) -> Option<String> {
    (a.dimensions() != b.dimensions()).then(|| {
        format!(
            "{} is {}x{} pixels but {} is {}x{}: SSIM compares two images of the same size \
             (frames of one camera)",
            a_path.display(),
            a.width(),
            a.height(),
            b_path.display(),
            b.width(),
            b.height()
        )
    })
}

/// Options of `render`.
#[derive(Debug, Clone, clap::Args)]
pub struct RenderArgs {
    /// Object family: hemisphere, lateral-cylinder, ellipsoid, curved-edge, cuboid.
    #[arg(long)]
    pub object: String,
    /// Object size, mm (diameter; ellipsoid: long axis; cuboid: width).
    #[arg(long)]
    pub size: f64,
    /// Relative X of the object's feature in the palm frame, mm.
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    pub x: f64,
    /// Relative Y, mm.
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    pub y: f64,
    /// Relative yaw, degrees.
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    pub yaw: f64,
    /// Indentation depth, mm (negative: a gap above the object).
    #[arg(long, default_value_t = 3.0, allow_hyphen_values = true)]
    pub depth: f64,
    /// Output PNG.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Take camera, skin and preprocessing from this scene (default: built-in defaults).
    #[arg(long)]
    pub scene: Option<PathBuf>,
    /// Write the preprocessed frame (what SSIM and the CNN see) instead of the raw one.
    #[arg(long)]
    pub processed: bool,
    /// Seed of the sensor noise.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
}

/// Renders one synthetic frame to a PNG.
pub fn render_frame(args: &RenderArgs) -> Result<()> {
    let spec = ObjectSpec::new(Family::from_name(&args.object)?, args.size)?;
    if !(args.depth <= 5.0 && args.depth > -50.0) {
        bail!(
            "--depth must lie in (-50, 5] mm (the skin is 5 mm thick), got {}",
            args.depth
        );
    }
    let (sim, preprocessing) = match &args.scene {
        Some(path) => {
            let (scene, sim) = load_sim_scene(path)?;
            (sim, scene.sensor.preprocessing)
        }
        None => {
            let sim = SimConfig::default();
            let pre = default_preprocessing(&sim)?;
            (sim, pre)
        }
    };
    let palm = sim.arm_start;
    let feature = Pose2 {
        x: args.x,
        y: args.y,
        yaw_deg: args.yaw,
    };
    let (mut world, _) = trial_world(&sim, spec, &palm, feature, args.seed)?;
    let z = world
        .palm_z_for_depth(&palm, args.depth)
        .with_context(|| format!("at that pose, {} is not under the palm", spec.name()))?;
    let mut frame = GrayImage::new(1, 1);
    world.render(&Pose { z, ..palm }, 0.0, &mut frame);
    if args.processed {
        let mut out = GrayImage::new(1, 1);
        Preprocessor::new(preprocessing)?.process(&frame, &mut out)?;
        frame = out;
    }
    write_png(&frame, &args.output)
}

/// Bristol preprocessing with a square crop around the skin's disc of `sim`'s camera.
pub fn default_preprocessing(sim: &SimConfig) -> Result<Preprocessing> {
    let world = World::for_sensor(sim.table_z_mm, None, sim.sensor(), 0)?;
    let r = world.renderer().disc_radius_px().ceil() as u32;
    let (w, h) = (sim.camera.width, sim.camera.height);
    let side = (2 * r).min(w).min(h);
    Ok(Preprocessing::bristol(Some(Crop {
        x: (w - side) / 2,
        y: (h - side) / 2,
        width: side,
        height: side,
    })))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn images_of_two_sizes_are_refused_by_name_and_size() {
        let dir = tempfile::tempdir().expect("a temporary folder");
        let (a, b) = (dir.path().join("a.png"), dir.path().join("b.png"));
        GrayImage::new(64, 48).save(&a).expect("written");
        GrayImage::new(32, 48).save(&b).expect("written");
        for scene in [None, Some(PathBuf::from("scenes/default.ron"))] {
            let args = SsimArgs {
                a: a.clone(),
                b: b.clone(),
                scene,
            };
            let e = ssim_of_files(&args).expect_err("refused").to_string();
            assert!(
                e.contains("a.png is 64x48") && e.contains("b.png is 32x48"),
                "{e}"
            );
        }
        let same = GrayImage::new(64, 48);
        assert_eq!(size_mismatch(&a, &same, &b, &same), None);
    }
}
