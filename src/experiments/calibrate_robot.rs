//! `tacpalm calibrate contact` on a robot scene, by the paper's protocol (§IV.B): on every
//! training object of the scene's fixture file, contacts at random Table 1 poses, each a tap
//! to the given depth past the fixture's top ([`crate::fixture_taps`]); the SSIM of each
//! settled frame to the free reference the contact plugin took, averaged into the threshold.
//! The free skin's noise floor comes from the frames above each pose and on the way down
//! until 2 mm above the top, the first-touch depth from the arm's z on the way down against
//! the fixture's top. Nothing reads a simulator.
//!
//! `tacpalm calibrate loss-of-contact` on a robot scene (§IV.D): trials of the scene's
//! strategy from random starts above each training fixture; the SSIM at the grasp pose.

use anyhow::{Result, bail};
use tacpalm_sim::objects::Split;
use tacpalm_sim::rng::SimRng;

use super::calibrate::{ContactCalibrationArgs, LossCalibrationArgs, loss_calibration, stats};
use crate::calibration::{Calibration, CalibrationKind};
use crate::fixture_taps::{FixtureRun, ask_for, robot_fixtures, tap_at, travel_z_mm};
use crate::fixtures::{Fixture, Fixtures};
use crate::progress::progress_bar;
use crate::scene::Scene;
use crate::sensor_choice::scene_sensor_name;
use crate::taps::TapTaken;
use crate::trials::{random_feature, random_starts};

/// What one contact gave: the depth past the top at which SSIM first fell below a level.
struct Contact {
    top_z_mm: f64,
    taken: TapTaken,
}

/// Frames on the way down at least this far above the fixture's top count as free (its
/// measured height may be a little off), mm.
const FREE_ABOVE_MM: f64 = 2.0;

impl Contact {
    /// The SSIMs of the frames that saw the free skin: at rest above the pose, and on the way
    /// down while [`FREE_ABOVE_MM`] or more above the top (noise and lighting drift only).
    fn free_ssims(&self) -> impl Iterator<Item = f64> + '_ {
        let descent = self.taken.descent.iter();
        let high = descent.filter(|(z, _)| *z >= self.top_z_mm + FREE_ABOVE_MM);
        self.taken
            .free_ssim
            .into_iter()
            .chain(high.map(|(_, s)| *s))
    }

    /// Depth past the top of the first frame on the way down whose SSIM fell below `level`,
    /// mm (the bottom's, if none did).
    fn first_below(&self, level: f64) -> f64 {
        let z = self
            .taken
            .descent
            .iter()
            .find(|(_, ssim)| *ssim < level)
            .map_or(self.taken.commanded.z, |(z, _)| *z);
        self.top_z_mm - z
    }
}

/// The training objects of a fixture file, in its order; an error if it has none.
fn training_fixtures(fixtures: &Fixtures) -> Result<Vec<&Fixture>> {
    let training: Vec<_> = fixtures
        .objects
        .iter()
        .filter(|f| f.split == Split::Train)
        .collect();
    if training.is_empty() {
        bail!("the fixture file has no training objects (split: Train)");
    }
    Ok(training)
}

/// Runs the contact calibration on the robot scene `scene` and writes the file.
pub fn calibrate_contact_on_robot(
    args: &ContactCalibrationArgs,
    scene: &Scene,
    command: String,
) -> Result<Calibration> {
    if args.objects.is_some() {
        bail!(
            "--objects applies to the synthetic world; on a robot scene the objects are its fixture file's"
        );
    }
    let (robot, fixtures) = robot_fixtures(scene, &args.scene)?;
    let training = training_fixtures(&fixtures)?;
    let travel = travel_z_mm(&fixtures, robot)?;
    let mut rng = SimRng::new(args.seed);
    let mut contacts: Vec<Contact> = Vec::new();
    let mut per_object_mean = Vec::new();
    for fixture in &training {
        let taps = (0..args.contacts)
            .map(|i| {
                let feature = random_feature(&fixture.spec(), &mut rng);
                tap_at(fixture, feature, args.depth, &robot.robot.workspace, i)
            })
            .collect::<Result<Vec<_>>>()?;
        ask_for(fixture, robot, None)?;
        let run = FixtureRun {
            scene,
            origin: &args.scene,
            fixture,
            travel_z_mm: travel,
        };
        let first = contacts.len();
        run.tap(
            taps,
            &format!("calibrating contact: {}", fixture.name()),
            |taken| {
                if taken.ssim.is_none() {
                    bail!(
                        "tap {}: no SSIM at the bottom (no reference frame)",
                        taken.tap.index
                    );
                }
                contacts.push(Contact {
                    top_z_mm: fixture.top_z_mm,
                    taken,
                });
                Ok(())
            },
        )?;
        let ssims: Vec<f64> = contacts[first..]
            .iter()
            .filter_map(|c| c.taken.ssim)
            .collect();
        per_object_mean.push(stats(&ssims).0);
    }
    let all: Vec<f64> = contacts.iter().filter_map(|c| c.taken.ssim).collect();
    let free: Vec<f64> = contacts.iter().flat_map(Contact::free_ssims).collect();
    let (mean, std, lo, hi) = stats(&all);
    let (free_mean, free_std, free_min, _) = stats(&free);
    let touch_threshold = free_mean - 6.0 * free_std;
    let depths: Vec<f64> = contacts
        .iter()
        .map(|c| c.first_below(touch_threshold))
        .collect();
    let cal = Calibration {
        kind: CalibrationKind::Contact,
        threshold: mean,
        ssim_std: std,
        ssim_range: (lo, hi),
        samples: all.len(),
        contacts_per_object: args.contacts,
        depth_mm: args.depth,
        seed: args.seed,
        objects: training.iter().map(|f| f.name()).collect(),
        per_object_mean,
        free_ssim_mean: Some(free_mean),
        free_ssim_std: Some(free_std),
        free_ssim_min: Some(free_min),
        touch_threshold: Some(touch_threshold),
        touch_depth_mm: Some(stats(&depths).0),
        sensor: Some(scene_sensor_name(scene)),
        preprocessing: scene.sensor.preprocessing.clone(),
        command,
    };
    cal.save(&args.output)?;
    Ok(cal)
}

/// Runs the loss-of-contact calibration on the robot scene `scene` (§IV.D) and writes the
/// file: on every training fixture, `args.trials` trials, each from a random Table 1 pose
/// `args.gap` above the fixture's top. Each trial's app takes its free reference there, and
/// the scene's strategy touches and adjusts until it converges (no grasp, no grasp at the
/// adjustment limit); the SSIM of the frame at the grasp pose goes into the mean. The depth
/// there is the arm's z against the fixture's top. Trials that do not converge are left out
/// and counted; after each trial the palm rises to the travel height.
pub fn calibrate_loss_of_contact_on_robot(
    args: &LossCalibrationArgs,
    mut scene: Scene,
    command: String,
) -> Result<Calibration> {
    if args.objects.is_some() {
        bail!(
            "--objects applies to the synthetic world; on a robot scene the objects are its fixture file's"
        );
    }
    let Some(strategy) = scene
        .strategy
        .as_mut()
        .filter(|_| scene.perception.is_some())
    else {
        bail!(
            "{} has no `strategy` or no `perception` section: the threshold is the SSIM after \
             pose adjustment (see scenes/robot_fake.ron)",
            args.scene.display()
        );
    };
    strategy.grasp = None;
    strategy.servo.grasp_at_limit = false;
    let (robot, fixtures) = robot_fixtures(&scene, &args.scene)?;
    let training = training_fixtures(&fixtures)?;
    let travel = travel_z_mm(&fixtures, robot)?;
    let specs: Vec<_> = training.iter().map(|f| f.spec()).collect();
    let starts = random_starts(&specs, args.trials, args.seed);
    let mut trials = Vec::with_capacity(starts.len());
    for (i, fixture) in training.iter().enumerate() {
        let mine: Vec<_> = starts.iter().filter(|s| s.object == i).collect();
        let label = format!("calibrating loss of contact: {}", fixture.name());
        ask_for(fixture, robot, None)?;
        let run = FixtureRun {
            scene: &scene,
            origin: &args.scene,
            fixture,
            travel_z_mm: travel,
        };
        let bar = progress_bar(mine.len() as u64, &label);
        for start in mine {
            let from = tap_at(
                fixture,
                start.feature,
                -args.gap,
                &robot.robot.workspace,
                start.run,
            )?;
            run.approach(from.target)?;
            let at_grasp = run.strategy_trial(start.seed)?;
            let depth = at_grasp.map(|(ssim, z)| (ssim, fixture.top_z_mm - z));
            trials.push((i, depth));
            bar.inc(1);
        }
        bar.finish_and_clear();
    }
    let names = training.iter().map(|f| f.name()).collect();
    let cal = loss_calibration(&trials, names, args, &scene, command)?;
    cal.save(&args.output)?;
    Ok(cal)
}
