//! Trials on the synthetic world: poses drawn from the paper's Table 1 ranges, worlds built
//! for them, and SSIM measured on their frames.

use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

use anyhow::Result;
use bevy_app::App;
use image::GrayImage;
use tacpalm_core::Pose;
use tacpalm_sensor::preprocess::{PreprocessError, Preprocessing, Preprocessor};
use tacpalm_sensor::ssim::SsimScratch;
use tacpalm_sim::objects::{ObjectSpec, Pose2};
use tacpalm_sim::render::RenderError;
use tacpalm_sim::rng::SimRng;
use tacpalm_sim::{PlacedObject, SimConfig, World};

use crate::assemble::build_app;
use crate::progress::progress_bar;
use crate::runner::{RunReport, run_headless};
use crate::scene::Scene;

/// A relative feature pose drawn uniformly from the family's Table 1 ranges (palm frame).
pub fn random_feature(spec: &ObjectSpec, rng: &mut SimRng) -> Pose2 {
    let r = spec.family.pose_ranges();
    Pose2 {
        x: rng.uniform(r.x.0, r.x.1),
        y: rng.uniform(r.y.0, r.y.1),
        yaw_deg: rng.uniform(r.yaw.0, r.yaw.1),
    }
}

/// Where one of a series of trials starts: which object (an index into the series' list),
/// which run of it, the feature's relative pose and the world's noise seed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrialStart {
    /// Index of the object in the list the starts were drawn for.
    pub object: usize,
    /// Run number on that object, from 0.
    pub run: usize,
    /// The feature's relative pose, drawn from the object's Table 1 ranges (palm frame).
    pub feature: Pose2,
    /// Seed of the trial's world noise.
    pub seed: u64,
    /// How far into the sensor's session the trial starts, s: the series' trials follow one
    /// another [`TRIAL_SPACING_S`] apart, so a drawn sensor creeps across the series.
    pub session_s: f64,
}

/// Time from the start of one trial of a series to the next, s: about a grasp trial's length
/// on the robot (touch, adjust, grasp, lift, hold), for a drawn sensor's creep.
pub const TRIAL_SPACING_S: f64 = 30.0;

/// `runs` random Table 1 starts per object of `specs`, object by object, drawn from `seed`.
pub fn random_starts(specs: &[ObjectSpec], runs: usize, seed: u64) -> Vec<TrialStart> {
    let mut rng = SimRng::new(seed);
    let mut starts = Vec::with_capacity(specs.len() * runs);
    for (object, spec) in specs.iter().enumerate() {
        for run in 0..runs {
            let feature = random_feature(spec, &mut rng);
            starts.push(TrialStart {
                object,
                run,
                feature,
                seed: rng.next_u64(),
                session_s: starts.len() as f64 * TRIAL_SPACING_S,
            });
        }
    }
    starts
}

/// Every start of `starts` under every variant of `variants` (an ablation group, a fault
/// kind), variant by variant: the trials of an experiment that compares variants on the same
/// starts.
pub fn crossed<'a, V: Copy>(variants: &[V], starts: &'a [TrialStart]) -> Vec<(V, &'a TrialStart)> {
    variants
        .iter()
        .flat_map(|&v| starts.iter().map(move |s| (v, s)))
        .collect()
}

/// The variants named on the command line (`names`, each parsed by `parse`), or `all` when
/// none is named.
pub fn named_or_all<V: Copy>(
    names: &[String],
    all: &[V],
    parse: impl Fn(&str) -> Result<V>,
) -> Result<Vec<V>> {
    if names.is_empty() {
        return Ok(all.to_vec());
    }
    names.iter().map(|n| parse(n)).collect()
}

/// A world holding `spec` with its feature at `feature` as seen from `palm`, using the
/// skin, camera and table of `base`, and its noise seeded by `seed`.
pub fn trial_world(
    base: &SimConfig,
    spec: ObjectSpec,
    palm: &Pose,
    feature: Pose2,
    seed: u64,
) -> Result<(World, PlacedObject), RenderError> {
    let placed = PlacedObject::with_feature_at(spec, palm, feature);
    let world = World::for_sensor(base.table_z_mm, Some(placed), base.sensor(), seed)?;
    Ok((world, placed))
}

/// Runs `scene` once with `spec` (of mass `mass_g`, or printed) placed so that, from the
/// scene's start pose, its feature has the relative pose `feature`; the palm starts `gap_mm`
/// above first touch (negative: pressed in), the world's noise seeded by `seed`, its sensor
/// `session_s` s into its session. `origin` names the scene in errors.
pub fn run_placed(
    scene: &Scene,
    origin: &str,
    spec: ObjectSpec,
    mass_g: Option<f64>,
    feature: Pose2,
    (seed, session_s): (u64, f64),
    gap_mm: f64,
) -> Result<(RunReport, PlacedObject)> {
    let (app, placed) = build_placed(
        scene,
        origin,
        spec,
        mass_g,
        feature,
        (seed, session_s),
        gap_mm,
    )?;
    Ok((run_headless(app), placed))
}

/// The app [`run_placed`] runs, not yet run.
pub fn build_placed(
    scene: &Scene,
    origin: &str,
    spec: ObjectSpec,
    mass_g: Option<f64>,
    feature: Pose2,
    (seed, session_s): (u64, f64),
    gap_mm: f64,
) -> Result<(App, PlacedObject)> {
    let mut scene = scene.clone();
    let sim = scene
        .world
        .sim_mut()
        .ok_or_else(|| anyhow::anyhow!("{origin} has no synthetic world to place objects in"))?;
    let palm = sim.arm_start;
    let (mut world, mut placed) = trial_world(sim, spec, &palm, feature, seed)?;
    placed.mass_g = mass_g;
    let touch_z = world
        .palm_z_for_depth(&palm, 0.0)
        .ok_or_else(|| anyhow::anyhow!("{} is not under the palm", spec.name()))?;
    sim.object = Some(placed);
    sim.arm_start = Pose {
        z: touch_z + gap_mm,
        ..palm
    };
    sim.seed = seed;
    sim.session_start_s = session_s;
    Ok((build_app(&scene, origin)?, placed))
}

/// SSIM of synthetic frames to a free-palm reference frame, through a scene's preprocessing:
/// the measurement the contact detector makes, for calibrations and diagnostics.
pub struct SsimProbe {
    preprocessor: Preprocessor,
    ssim: SsimScratch,
    raw: GrayImage,
    reference: GrayImage,
    frame: GrayImage,
}

impl SsimProbe {
    /// A probe that preprocesses frames with `preprocessing`.
    pub fn new(preprocessing: Preprocessing) -> Result<Self, PreprocessError> {
        Ok(Self {
            preprocessor: Preprocessor::new(preprocessing)?,
            ssim: SsimScratch::new(),
            raw: GrayImage::new(1, 1),
            reference: GrayImage::new(1, 1),
            frame: GrayImage::new(1, 1),
        })
    }

    /// Renders `world` with the palm at `palm` at time `time_s` (s) and keeps it as the reference.
    pub fn take_reference(
        &mut self,
        world: &mut World,
        palm: &Pose,
        time_s: f64,
    ) -> anyhow::Result<()> {
        world.render(palm, time_s, &mut self.raw);
        self.preprocessor.process(&self.raw, &mut self.reference)?;
        Ok(())
    }

    /// `base`'s world with `spec` placed so that its feature has the relative pose `feature`
    /// from the start pose ([`trial_world`], noise seeded by `seed`), and this probe's
    /// reference taken there `gap_mm` mm above first touch at `time_s` s. Returns the world
    /// and the palm's z at first touch, mm (base frame).
    pub fn reference_above(
        &mut self,
        base: &SimConfig,
        spec: ObjectSpec,
        feature: Pose2,
        seed: u64,
        (gap_mm, time_s): (f64, f64),
    ) -> anyhow::Result<(World, f64)> {
        let palm = base.arm_start;
        let (mut world, _) = trial_world(base, spec, &palm, feature, seed)?;
        let touch_z = world.palm_z_for_depth(&palm, 0.0).ok_or_else(|| {
            anyhow::anyhow!("{} is not under the palm at {feature:?}", spec.name())
        })?;
        let free = Pose {
            z: touch_z + gap_mm,
            ..palm
        };
        self.take_reference(&mut world, &free, time_s)?;
        Ok((world, touch_z))
    }

    /// SSIM to the reference of the frame with the palm at `palm` at time `time_s` (s).
    pub fn measure(&mut self, world: &mut World, palm: &Pose, time_s: f64) -> anyhow::Result<f64> {
        world.render(palm, time_s, &mut self.raw);
        self.preprocessor.process(&self.raw, &mut self.frame)?;
        Ok(self.ssim.ssim(&self.frame, &self.reference)?)
    }
}

/// Runs `f` on every item on all cores, keeping the items' order, with a progress bar
/// labelled `what`.
pub fn run_parallel<T: Sync, R: Send>(
    items: &[T],
    what: &str,
    f: impl Fn(&T) -> Result<R> + Sync,
) -> Result<Vec<R>> {
    let bar = progress_bar(items.len() as u64, what);
    let threads = std::thread::available_parallelism()
        .map_or(1, |n| n.get())
        .min(items.len().max(1));
    let next = AtomicUsize::new(0);
    let results: Mutex<Vec<Option<Result<R>>>> =
        Mutex::new((0..items.len()).map(|_| None).collect());
    std::thread::scope(|s| {
        for _ in 0..threads {
            s.spawn(|| {
                loop {
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    let Some(item) = items.get(i) else { break };
                    let r = f(item);
                    bar.inc(1);
                    if let Ok(mut all) = results.lock() {
                        all[i] = Some(r);
                    }
                }
            });
        }
    });
    bar.finish_and_clear();
    let all = results
        .into_inner()
        .map_err(|_| anyhow::anyhow!("a trial thread panicked"))?;
    all.into_iter()
        .map(|r| r.unwrap_or_else(|| Err(anyhow::anyhow!("a trial did not run"))))
        .collect()
}
