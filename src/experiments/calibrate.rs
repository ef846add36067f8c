//! The paper's threshold protocols.
//!
//! - `tacpalm calibrate contact` (§IV.B): on every *training* object, 50 contacts at a random
//!   Table 1 pose, each 3 mm deep; the SSIM of each contact frame to a free-palm reference
//!   frame, both preprocessed as in the scene, is averaged into the threshold. On a robot
//!   scene: [`super::calibrate_robot`], by taps on the fixture file's objects.
//! - `tacpalm calibrate loss-of-contact` (§IV.D): on every training object, 100 trials of the
//!   scene's strategy from a random Table 1 pose to the grasp pose; the SSIM of the frame
//!   there (after pose adjustment, at the touch depth) is averaged into the threshold. On a
//!   robot scene: [`super::calibrate_robot`], from starts above the fixture file's objects.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use tacpalm_core::Pose;
use tacpalm_sim::objects::Split;
use tacpalm_sim::rng::SimRng;

use crate::calibration::{Calibration, CalibrationKind};
use crate::experiments::{load_objects, load_sim_scene, load_strategy_scene};
use crate::progress::progress_bar;
use crate::sensor_choice::{SensorArg, scene_sensor_name};
use crate::trials::{
    SsimProbe, random_feature, random_starts, run_parallel, run_placed, trial_world,
};

/// Options of `calibrate contact`.
#[derive(Debug, Clone, clap::Args)]
pub struct ContactCalibrationArgs {
    /// Scene whose world, camera and preprocessing to calibrate for.
    #[arg(long, default_value = "scenes/default.ron")]
    pub scene: PathBuf,
    /// Objects file (RON); its training objects are used. Default: the paper's set.
    #[arg(long)]
    pub objects: Option<PathBuf>,
    /// Contacts per training object.
    #[arg(long, default_value_t = 50)]
    pub contacts: usize,
    /// Indentation depth of each contact, mm.
    #[arg(long, default_value_t = 3.0)]
    pub depth: f64,
    /// Seed for the poses and the sensor noise.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Where to write the calibration (RON).
    #[arg(short, long, default_value = "assets/calibration/contact.ron")]
    pub output: PathBuf,
    /// The physical sensor to calibrate (synthetic world only).
    #[command(flatten)]
    pub sensor: SensorArg,
}

/// Gap between the free reference pose and the object, mm.
const REFERENCE_GAP_MM: f64 = 10.0;
/// Free frames sampled per contact on the way down, for the noise floor.
const FREE_FRAMES: usize = 3;
/// Depth step and count of the shallow SSIM curve that locates first touch, mm.
const TOUCH_STEP_MM: f64 = 0.1;
const TOUCH_STEPS: usize = 20;

/// Mean, population standard deviation, minimum and maximum.
pub(super) fn stats(v: &[f64]) -> (f64, f64, f64, f64) {
    let n = v.len().max(1) as f64;
    let mean = v.iter().sum::<f64>() / n;
    let std = (v.iter().map(|s| (s - mean).powi(2)).sum::<f64>() / n).sqrt();
    let lo = v.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    (mean, std, lo, hi)
}

/// Runs the contact calibration and writes the file.
pub fn calibrate_contact(args: &ContactCalibrationArgs, command: String) -> Result<Calibration> {
    if args.contacts == 0 {
        bail!("--contacts must be at least 1");
    }
    if !(args.depth > 0.0 && args.depth <= 4.0) {
        bail!(
            "--depth must lie in (0, 4] mm (the palm's indentation limit), got {}",
            args.depth
        );
    }
    let loaded = crate::scene::Scene::load(&args.scene)?;
    if matches!(loaded.world, crate::scene::WorldConfig::Mg400(_)) {
        args.sensor.refuse_on_robot()?;
        return super::calibrate_robot::calibrate_contact_on_robot(args, &loaded, command);
    }
    let (scene, mut sim) = load_sim_scene(&args.scene)?;
    args.sensor.apply_to_sim(&mut sim);
    let scene = args.sensor.apply(scene);
    let objects = load_objects(args.objects.as_deref())?.split(Split::Train);
    if objects.is_empty() {
        bail!("the objects file has no training objects (split: Train)");
    }
    let mut probe = SsimProbe::new(scene.sensor.preprocessing.clone())
        .context("the scene's sensor.preprocessing is invalid")?;
    let mut rng = SimRng::new(args.seed);
    let period = scene.frame_period_s();
    let t_ref = f64::from(scene.contact.settle_frames + 1) * period;
    let speed = scene.contact.descent_speed_mm_s;
    let t_contact = t_ref + (REFERENCE_GAP_MM + args.depth) / scene.contact.descent_speed_mm_s;

    let bar = progress_bar(
        (objects.len() * args.contacts) as u64,
        "calibrating contact",
    );
    let mut all = Vec::new();
    let mut free_ssims = Vec::new();
    let mut shallow: Vec<[f64; TOUCH_STEPS]> = Vec::new();
    let mut per_object_mean = Vec::new();
    for spec in &objects {
        let mut sum = 0.0;
        for _ in 0..args.contacts {
            let palm = sim.arm_start;
            let feature = random_feature(spec, &mut rng);
            let (mut world, _) = trial_world(&sim, *spec, &palm, feature, rng.next_u64())?;
            let touch_z = world
                .palm_z_for_depth(&palm, 0.0)
                .with_context(|| format!("{} is not under the palm", spec.name()))?;
            let free = Pose {
                z: touch_z + REFERENCE_GAP_MM,
                ..palm
            };
            probe.take_reference(&mut world, &free, t_ref)?;
            // SSIM to the reference of a frame `depth` mm deep (negative: still free) at time t.
            let mut measure_at = |depth: f64, t: f64| {
                probe.measure(
                    &mut world,
                    &Pose {
                        z: touch_z - depth,
                        ..palm
                    },
                    t,
                )
            };
            // Free frames on the way down: noise and drift only.
            for k in 1..=FREE_FRAMES {
                let gap = REFERENCE_GAP_MM * (1.0 - k as f64 / (FREE_FRAMES + 1) as f64);
                free_ssims.push(measure_at(-gap, t_ref + (REFERENCE_GAP_MM - gap) / speed)?);
            }
            let mut curve = [0.0; TOUCH_STEPS];
            for (i, v) in curve.iter_mut().enumerate() {
                let depth = (i + 1) as f64 * TOUCH_STEP_MM;
                *v = measure_at(depth, t_ref + (REFERENCE_GAP_MM + depth) / speed)?;
            }
            shallow.push(curve);
            let s = measure_at(args.depth, t_contact)?;
            sum += s;
            all.push(s);
            bar.inc(1);
        }
        per_object_mean.push(sum / args.contacts as f64);
    }
    bar.finish_and_clear();
    let (mean, std, lo, hi) = stats(&all);
    let (free_mean, free_std, free_min, _) = stats(&free_ssims);
    let touch_threshold = free_mean - 6.0 * free_std;
    // Depth at which each sampled contact first fell below the touch threshold.
    let crossings: Vec<f64> = shallow
        .iter()
        .map(|curve| {
            let i = curve
                .iter()
                .position(|&s| s < touch_threshold)
                .unwrap_or(TOUCH_STEPS - 1);
            (i + 1) as f64 * TOUCH_STEP_MM
        })
        .collect();
    let (touch_depth_mm, ..) = stats(&crossings);
    let cal = Calibration {
        kind: CalibrationKind::Contact,
        threshold: mean,
        ssim_std: std,
        ssim_range: (lo, hi),
        samples: all.len(),
        contacts_per_object: args.contacts,
        depth_mm: args.depth,
        seed: args.seed,
        objects: objects.iter().map(|o| o.name()).collect(),
        per_object_mean,
        free_ssim_mean: Some(free_mean),
        free_ssim_std: Some(free_std),
        free_ssim_min: Some(free_min),
        touch_threshold: Some(touch_threshold),
        touch_depth_mm: Some(touch_depth_mm),
        sensor: Some(scene_sensor_name(&scene)),
        preprocessing: scene.sensor.preprocessing.clone(),
        command,
    };
    cal.save(&args.output)?;
    Ok(cal)
}

/// Options of `calibrate loss-of-contact`.
#[derive(Debug, Clone, clap::Args)]
pub struct LossCalibrationArgs {
    /// Scene with `perception` and `strategy` whose adjustment to run (its object and start
    /// pose are replaced per trial; only trials whose servo converges count, so its
    /// `grasp_at_limit` is turned off). A robot scene runs on the arm, on its fixture file's
    /// training objects, each trial from a random start above the fixture (about 15 s a
    /// trial on the fake; the paper's 100 per object take hours).
    #[arg(long, default_value = "scenes/adjust_egg.ron")]
    pub scene: PathBuf,
    /// Objects file (RON); its training objects are used. Default: the paper's set.
    #[arg(long)]
    pub objects: Option<PathBuf>,
    /// Trials per training object (paper: 100).
    #[arg(long, default_value_t = 100)]
    pub trials: usize,
    /// Gap between the palm's start and first touch, mm.
    #[arg(long, default_value_t = 4.0)]
    pub gap: f64,
    /// Seed for the poses and the sensor noise.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Where to write the calibration (RON).
    #[arg(short, long, default_value = "assets/calibration/loss_of_contact.ron")]
    pub output: PathBuf,
    /// The physical sensor to calibrate (synthetic world only).
    #[command(flatten)]
    pub sensor: SensorArg,
}

/// Runs the loss-of-contact calibration and writes the file. Trials that do not reach the
/// grasp pose are left out of the mean (and counted: `samples` < objects × trials).
pub fn calibrate_loss_of_contact(
    args: &LossCalibrationArgs,
    command: String,
) -> Result<Calibration> {
    if args.trials == 0 {
        bail!("--trials must be at least 1");
    }
    if !(args.gap > 0.0 && args.gap <= 20.0) {
        bail!(
            "--gap must lie in (0, 20] mm (the palm starts that far above first touch), got {}",
            args.gap
        );
    }
    let loaded = crate::scene::Scene::load(&args.scene)?;
    if matches!(loaded.world, crate::scene::WorldConfig::Mg400(_)) {
        args.sensor.refuse_on_robot()?;
        return super::calibrate_robot::calibrate_loss_of_contact_on_robot(args, loaded, command);
    }
    let mut scene = args.sensor.apply(load_strategy_scene(
        &args.scene,
        ": the threshold is the SSIM after pose adjustment",
    )?);
    // Only trials whose servo converged count (paper: the SSIM after pose adjustment).
    if let Some(strategy) = scene.strategy.as_mut() {
        strategy.servo.grasp_at_limit = false;
    }
    let objects = load_objects(args.objects.as_deref())?.split(Split::Train);
    if objects.is_empty() {
        bail!("the objects file has no training objects (split: Train)");
    }
    let starts = random_starts(&objects, args.trials, args.seed);
    let origin = args.scene.display().to_string();
    let ssims = run_parallel(&starts, "calibrating loss of contact", |start| {
        let spec = objects[start.object];
        let (report, _) = run_placed(
            &scene,
            &origin,
            spec,
            None,
            start.feature,
            (start.seed, start.session_s),
            args.gap,
        )?;
        // SSIM and true indentation at the grasp pose.
        let at_grasp = report
            .grasp
            .and_then(|g| g.ssim)
            .map(|s| (s, report.final_indentation_mm.unwrap_or(f64::NAN)));
        Ok((start.object, at_grasp))
    })?;
    let names = objects.iter().map(|o| o.name()).collect();
    let cal = loss_calibration(&ssims, names, args, &scene, command)?;
    cal.save(&args.output)?;
    Ok(cal)
}

/// The loss-of-contact calibration from each trial's (object index, SSIM and depth at the
/// grasp pose, if it got there) on the objects `names`, by `args` on `scene`.
pub(super) fn loss_calibration(
    trials: &[(usize, Option<(f64, f64)>)],
    names: Vec<String>,
    args: &LossCalibrationArgs,
    scene: &crate::scene::Scene,
    command: String,
) -> Result<Calibration> {
    let all: Vec<f64> = trials.iter().filter_map(|&(_, s)| s.map(|s| s.0)).collect();
    let depths: Vec<f64> = trials.iter().filter_map(|&(_, s)| s.map(|s| s.1)).collect();
    if all.is_empty() {
        bail!(
            "no trial reached the grasp pose; check the scene's strategy with `tacpalm experiment pose-adjustment`"
        );
    }
    let per_object_mean = (0..names.len())
        .map(|i| {
            let mine: Vec<f64> = trials
                .iter()
                .filter(|(j, _)| *j == i)
                .filter_map(|&(_, s)| s.map(|s| s.0))
                .collect();
            if mine.is_empty() {
                f64::NAN
            } else {
                stats(&mine).0
            }
        })
        .collect();
    let (mean, std, lo, hi) = stats(&all);
    Ok(Calibration {
        kind: CalibrationKind::LossOfContact,
        threshold: mean,
        ssim_std: std,
        ssim_range: (lo, hi),
        samples: all.len(),
        contacts_per_object: args.trials,
        // The mean depth at the grasp pose: true (synthetic world) or from the arm's z
        // against the fixture's top (robot).
        depth_mm: stats(&depths).0,
        seed: args.seed,
        objects: names,
        per_object_mean,
        free_ssim_mean: None,
        free_ssim_std: None,
        free_ssim_min: None,
        touch_threshold: None,
        touch_depth_mm: None,
        sensor: Some(scene_sensor_name(scene)),
        preprocessing: scene.sensor.preprocessing.clone(),
        command,
    })
}

/// A calibration and where it was written, as the console shows it.
#[derive(Debug, Clone)]
pub struct CalibrationSummary {
    /// The calibration.
    pub calibration: Calibration,
    /// The file it was written to.
    pub written: PathBuf,
}

impl CalibrationSummary {
    /// `calibration`, written to `written`.
    pub fn new(calibration: Calibration, written: &Path) -> Self {
        Self {
            calibration,
            written: written.to_path_buf(),
        }
    }
}

impl std::fmt::Display for CalibrationSummary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let cal = &self.calibration;
        match cal.kind {
            CalibrationKind::Contact => write!(
                f,
                "contact threshold {:.4} (SSIM mean of {} contacts at {} mm; std {:.4}, range {:.3}–{:.3}); wrote {}",
                cal.threshold,
                cal.samples,
                cal.depth_mm,
                cal.ssim_std,
                cal.ssim_range.0,
                cal.ssim_range.1,
                self.written.display()
            ),
            CalibrationKind::LossOfContact => write!(
                f,
                "loss-of-contact threshold {:.4} (SSIM mean at {} adjusted grasp poses of {} trials, mean depth {:.2} mm; std {:.4}, range {:.3}–{:.3}); wrote {}",
                cal.threshold,
                cal.samples,
                cal.contacts_per_object * cal.objects.len(),
                cal.depth_mm,
                cal.ssim_std,
                cal.ssim_range.0,
                cal.ssim_range.1,
                self.written.display()
            ),
        }
    }
}
