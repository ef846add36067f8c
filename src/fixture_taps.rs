//! Taps on the objects of a robot scene's fixture file, one object at a time, through the
//! scene's app ([`crate::taps::TapPlugin`]): what `collect` and `calibrate contact` do on the
//! robot. With `frames: Sim(…)` the synthetic world puts each object on its fixture itself;
//! with a camera the operator puts it there when asked.

use std::io::BufRead;
use std::path::Path;

use anyhow::{Context, Result, bail};
use bevy_app::App;
use mg400::Workspace;
use tacpalm_core::Pose;
use tacpalm_sim::objects::Pose2;

use crate::approach::{Approach, ApproachPlugin, ApproachSettings};
use crate::assemble::build_app;
use crate::fixtures::{Fixture, Fixtures};
use crate::progress::progress_bar;
use crate::runner::{Outcome, run_to_end};
use crate::scene::{FrameSource, RobotWorld, Scene, WorldConfig};
use crate::taps::{Tap, TapPlugin, TapQueue, TapSettings, TapTaken};

/// Height above the object's top where the palm moves between taps, mm.
pub const CLEARANCE_MM: f64 = 10.0;
/// Height above the tallest fixture's top where the palm comes from and goes to between
/// objects (the operator swaps them under it), mm.
pub const TRAVEL_CLEARANCE_MM: f64 = 40.0;
/// Speed of the moves above the objects, mm/s.
pub const MOVE_SPEED_MM_S: f64 = 50.0;
/// Longest one move may take before it gives up with a fault, s.
const MOVE_TIMEOUT_S: f64 = 30.0;

/// The robot section and the fixture file of the robot scene `scene` (loaded from `origin`).
pub fn robot_fixtures<'a>(scene: &'a Scene, origin: &Path) -> Result<(&'a RobotWorld, Fixtures)> {
    let WorldConfig::Mg400(robot) = &scene.world else {
        bail!("{} is not a robot scene", origin.display());
    };
    let Some(path) = &robot.fixtures else {
        bail!(
            "{} names no fixture file: add `fixtures: \"FILE.ron\"` to its `world: Mg400((…))`, \
             saying where each object stands (see scenes/fixtures/paper_set.ron)",
            origin.display()
        );
    };
    Ok((robot, Fixtures::load(path)?))
}

/// The tap that sees `fixture`'s feature at `feature` (palm frame), `depth_mm` past its top;
/// refused, naming row `index`, if it leaves the robot's workspace.
pub fn tap_at(
    fixture: &Fixture,
    feature: Pose2,
    depth_mm: f64,
    workspace: &Workspace,
    index: usize,
) -> Result<Tap> {
    let target = fixture.palm_for(feature, fixture.top_z_mm - depth_mm);
    let above = Pose {
        z: fixture.top_z_mm + CLEARANCE_MM,
        ..target
    };
    for p in [above, target] {
        workspace.check(p.x, p.y, p.z).with_context(|| {
            format!(
                "{}: tap {index} does not fit the robot's workspace; move the fixture nearer \
                 the arm's middle reach",
                fixture.name()
            )
        })?;
    }
    Ok(Tap {
        index,
        above,
        target,
    })
}

/// The travel height: above the tallest fixture's top, within the robot's workspace.
pub fn travel_z_mm(fixtures: &Fixtures, robot: &RobotWorld) -> Result<f64> {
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

/// Asks the operator to put the object on its stand, unless the synthetic world places it or
/// `--object` said it is there.
pub fn ask_for(fixture: &Fixture, robot: &RobotWorld, object: Option<&str>) -> Result<()> {
    if matches!(robot.frames, FrameSource::Sim(_)) || object.is_some() {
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

/// One object's taps on the robot: the scene (loaded from `origin`), the object's fixture,
/// where the palm travels.
pub struct FixtureRun<'a> {
    /// The robot scene.
    pub scene: &'a Scene,
    /// Its file, for messages.
    pub origin: &'a Path,
    /// The object's fixture.
    pub fixture: &'a Fixture,
    /// The travel height, robot base frame z, mm ([`travel_z_mm`]).
    pub travel_z_mm: f64,
}

impl FixtureRun<'_> {
    /// The scene's app for the taps: no perception, strategy or fingers, no descent of its
    /// own, no time limit; synthetic frames with the object on its fixture.
    fn app_scene(&self) -> Scene {
        let mut scene = self.scene_with_object(None);
        scene.perception = None;
        scene.strategy = None;
        scene.gripper = None;
        scene.contact.descend = false;
        scene.max_duration_s = f64::MAX;
        scene
    }

    /// The scene with this object on its fixture, if its frames are synthetic (their noise
    /// drawn from `seed`, or the scene's).
    fn scene_with_object(&self, seed: Option<u64>) -> Scene {
        let mut scene = self.scene.clone();
        if let WorldConfig::Mg400(r) = &mut scene.world
            && let FrameSource::Sim(sim) = &r.frames
        {
            let mut placed = self.fixture.in_world(sim);
            placed.seed = seed.unwrap_or(placed.seed);
            r.frames = FrameSource::Sim(Box::new(placed));
        }
        scene
    }

    /// Runs `taps` through the scene's app, handing each tap to `on_tap` as it is taken
    /// (`label` on the progress bar); returns the taps taken. A fault, a lost link or Ctrl-C
    /// stops it with the reason; either way the robot's exit sequence runs and is checked.
    pub fn tap(
        &self,
        taps: Vec<Tap>,
        label: &str,
        mut on_tap: impl FnMut(TapTaken) -> Result<()>,
    ) -> Result<usize> {
        let total = taps.len();
        let settings = TapSettings {
            move_speed_mm_s: MOVE_SPEED_MM_S,
            descent_speed_mm_s: self.scene.contact.descent_speed_mm_s,
            settle_frames: self.scene.contact.settle_frames.max(2),
            move_timeout_s: MOVE_TIMEOUT_S,
            travel_z_mm: self.travel_z_mm,
        };
        let mut app = build_app(&self.app_scene(), &self.origin.display().to_string())?;
        app.add_plugins(TapPlugin::new(taps, settings));
        let bar = progress_bar(total as u64, label);
        let mut taken = 0;
        let name = self.fixture.name();
        let stopped = drive(app, &format!("the taps on {name} are done"), |app| {
            let mut queue = app.world_mut().resource_mut::<TapQueue>();
            let done = std::mem::take(&mut queue.taken);
            let finished = queue.finished();
            for t in done {
                on_tap(t)?;
                taken += 1;
                bar.inc(1);
            }
            Ok(finished && taken == total)
        });
        bar.finish_and_clear();
        if let Some(reason) = stopped? {
            bail!(
                "stopped after {taken} of {total} taps on {name} ({reason}); rerun the same \
                 command to go on"
            );
        }
        Ok(taken)
    }

    /// Moves the palm through the scene's app up to the travel height, across, and down onto
    /// `target` ([`ApproachPlugin`]), from a free start: the palm's first frame must show the
    /// free skin (the skin check) and is the contact detector's reference on the way.
    pub fn approach(&self, target: Pose) -> Result<()> {
        self.move_palm(self.app_scene(), Some(target))
    }

    /// Raises the palm straight up to the travel height from where a trial left it, pressed
    /// into the object: the skin check is off (that first frame shows contact, not a worn
    /// skin), and rising needs no contact detector.
    pub fn rise(&self) -> Result<()> {
        let mut scene = self.app_scene();
        scene.sensor.health.min_pins = None;
        self.move_palm(scene, None)
    }

    /// The app of `scene` with an [`ApproachPlugin`] to `target`; stopped by a fault, a lost
    /// link or Ctrl-C, with the reason. The robot's exit sequence runs and is checked.
    fn move_palm(&self, scene: Scene, target: Option<Pose>) -> Result<()> {
        let mut app = build_app(&scene, &self.origin.display().to_string())?;
        app.add_plugins(ApproachPlugin(ApproachSettings {
            target,
            travel_z_mm: self.travel_z_mm,
            speed_mm_s: MOVE_SPEED_MM_S,
            leg_timeout_s: MOVE_TIMEOUT_S,
        }));
        let name = self.fixture.name();
        let stopped = drive(app, &format!("the move over {name} is done"), |app| {
            Ok(app.world().resource::<Approach>().arrived)
        })?;
        if let Some(reason) = stopped {
            bail!("the move over {name} stopped ({reason})");
        }
        Ok(())
    }

    /// One run of the scene's own app — its perception and strategy — from where the palm
    /// is, with this object's synthetic frames drawn from `seed`, then the palm raised to the
    /// travel height ([`Self::rise`]): the SSIM and the palm's z (mm) at the grasp pose,
    /// `None` if the strategy gave up or ran out of time. Any other fault, a lost link or
    /// Ctrl-C stops it with the reason; the robot's exit sequence runs and is checked.
    pub fn strategy_trial(&self, seed: u64) -> Result<Option<(f64, f64)>> {
        let scene = self.scene_with_object(Some(seed));
        let mut app = build_app(&scene, &self.origin.display().to_string())?;
        let report = run_to_end(&mut app);
        let exit = tacpalm_robot::shut_down_robot(app.world_mut());
        let name = self.fixture.name();
        if report.outcome == Outcome::Interrupted {
            bail!("interrupted during a trial on {name}; the arm stopped where it was");
        }
        let others: Vec<&str> = report
            .faults
            .iter()
            .map(String::as_str)
            .filter(|f| !f.starts_with("strategy: "))
            .collect();
        if !others.is_empty() {
            bail!("a trial on {name} stopped ({})", others.join("; "));
        }
        if let Some(exit) = exit.filter(|e| !e.is_clean()) {
            bail!("a trial on {name} ended, and then {exit}");
        }
        self.rise()?;
        Ok(match (report.outcome, report.grasp) {
            (Outcome::AtGraspPose, Some(g)) => g.ssim.map(|s| (s, g.pose.z)),
            _ => None,
        })
    }
}

/// Steps `app` until `step` says it is done, Ctrl-C, or the app ends on a fault; then runs
/// the robot's exit sequence, checked. `Ok(Some(reason))` if it stopped before it was done;
/// an error if `step` failed, or if the exit sequence did not end clean after `done` (what
/// was done, for the message).
fn drive(
    mut app: App,
    done: &str,
    mut step: impl FnMut(&mut App) -> Result<bool>,
) -> Result<Option<String>> {
    app.finish();
    app.cleanup();
    let stopped = loop {
        app.update();
        match step(&mut app) {
            Ok(true) => break Ok(None),
            Ok(false) => {}
            Err(e) => break Err(e),
        }
        if crate::interrupt::requested() {
            break Ok(Some("interrupted".to_string()));
        }
        if app.should_exit().is_some() {
            let report = app
                .world_mut()
                .remove_resource::<crate::runner::RunReport>();
            break Ok(Some(report.unwrap_or_default().faults.join("; ")));
        }
    };
    // The robot's exit sequence, checked, before anything else is said.
    let exit = tacpalm_robot::shut_down_robot(app.world_mut());
    let stopped = stopped?;
    if stopped.is_none()
        && let Some(exit) = exit.filter(|e| !e.is_clean())
    {
        bail!("{done}, and then {exit}");
    }
    Ok(stopped)
}
