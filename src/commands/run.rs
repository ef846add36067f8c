//! `tacpalm run SCENE`: a headless run of a scene.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use tacpalm_record::format::FORMAT_VERSION;
use tacpalm_record::{RecorderPlugin, RecordingHeader, RecordingStatus};

use crate::assemble::{build_app, build_dry_run_app};
use tacpalm_sim::hand::Grip;

use crate::runner::{HoldRecord, Outcome, RunReport, run_to_end};
use crate::scene::Scene;

/// Options of `run`.
#[derive(Debug, Clone, clap::Args)]
pub struct RunArgs {
    /// The scene file (RON), e.g. scenes/default.ron.
    pub scene: PathBuf,
    /// Override the scene's world seed.
    #[arg(long)]
    pub seed: Option<u64>,
    /// Robot scenes: connect to nothing, print every command that would go to the MG400
    /// (port and text); the synthetic world's arm stands in for the robot.
    #[arg(long)]
    pub dry_run: bool,
    /// Record every frame, world input and decision of the run into FILE (replaced if it
    /// exists); `tacpalm replay FILE` plays it back and checks the decisions.
    #[arg(long, value_name = "FILE")]
    pub record: Option<PathBuf>,
}

/// Runs the scene to the end and logs what happened; an error if no contact was made (or,
/// with a strategy, the palm did not reach the grasp pose).
pub fn run_scene(args: &RunArgs) -> Result<RunReport> {
    let origin = args.scene.display().to_string();
    // A recording keeps the scene with absolute paths, so it replays from anywhere.
    let path = match &args.record {
        Some(_) => std::path::absolute(&args.scene)
            .with_context(|| format!("cannot find the scene {origin}"))?,
        None => args.scene.clone(),
    };
    let mut scene = Scene::load(&path)?;
    if let Some(seed) = args.seed {
        let Some(sim) = scene.world.sim_mut() else {
            bail!("--seed sets the synthetic world's seed, and {origin} has none");
        };
        sim.seed = seed;
    }
    tracing::info!(scene = %origin, name = %scene.name, "starting");
    let mut app = if args.dry_run {
        build_dry_run_app(&scene, &origin)?
    } else {
        build_app(&scene, &origin)?
    };
    if let Some(path) = &args.record {
        app.add_plugins(recorder(&scene, &origin, path)?);
    }
    let report = run_to_end(&mut app);
    // The robot's exit sequence, checked, before anything else can fail the command.
    if let Some(exit) = tacpalm_robot::shut_down_robot(app.world_mut()) {
        if !exit.is_clean() {
            bail!("the run ended ({:?}), and then {exit}", report.outcome);
        }
        tracing::info!("{exit}");
    }
    if let Some(status) = app.world().get_resource::<RecordingStatus>() {
        match &status.error {
            None => tracing::info!(
                "recorded {} frames to {}",
                status.frames,
                status.path.display()
            ),
            Some(e) => bail!(
                "the run ended ({:?}), but its recording stopped after {} frames: {e}",
                report.outcome,
                status.frames
            ),
        }
    }
    match (&report.outcome, &report.contact) {
        (Outcome::Contact, Some(c)) => {
            let depth = c
                .true_indentation_mm
                .map_or_else(|| "unknown".to_string(), |d| format!("{d:.2} mm"));
            let mm =
                |d: Option<f64>| d.map_or_else(|| "unknown".to_string(), |d| format!("{d:.2} mm"));
            tracing::info!(
                "contact declared at SSIM {:.3} after {:.2} s, palm at z = {:.2} mm, true indentation {depth}; at rest: true indentation {}, deepest {}",
                c.ssim,
                c.time_s,
                c.pose.z,
                mm(report.final_indentation_mm),
                mm(report.max_indentation_mm)
            );
            Ok(report)
        }
        (Outcome::AtGraspPose | Outcome::Grasped, _) => {
            if let Some(g) = &report.grasp {
                let width = g
                    .width_mm
                    .map_or_else(String::new, |w| format!(", width {w:.1} mm"));
                tracing::info!(
                    "at the grasp pose after {:.2} s ({:?} top, {} touches, {} moves{width}): palm at x = {:.2}, y = {:.2} mm, yaw {:.2}°; deepest true indentation {}",
                    g.time_s,
                    g.kind,
                    g.touches,
                    g.moves,
                    g.pose.x,
                    g.pose.y,
                    g.pose.yaw,
                    report
                        .max_indentation_mm
                        .map_or_else(|| "unknown".to_string(), |d| format!("{d:.2} mm"))
                );
            }
            if let Some(h) = &report.hold {
                log_hold(h);
            }
            Ok(report)
        }
        (Outcome::Refused, _) => bail!("refused before the grasp: {}", report.faults.join("; ")),
        (Outcome::Interrupted, _) => bail!(
            "interrupted after {:.1} s; the arm was stopped and the pump outputs switched off",
            report.duration_s
        ),
        (Outcome::TimedOut, _) => bail!(
            "no contact within the scene's max_duration_s ({:.1} s); start the palm closer to the object or raise the limit",
            report.duration_s
        ),
        _ => bail!(
            "the run failed: {}",
            if report.faults.is_empty() {
                "no contact".to_string()
            } else {
                report.faults.join("; ")
            }
        ),
    }
}

/// A recorder writing to `path`, its header holding `scene` as it is run.
fn recorder(scene: &Scene, origin: &str, path: &Path) -> Result<RecorderPlugin> {
    let header = RecordingHeader {
        format: FORMAT_VERSION,
        tacpalm_version: env!("CARGO_PKG_VERSION").into(),
        origin: origin.into(),
        scene: ron::to_string(scene).context("cannot write the scene into the recording")?,
    };
    RecorderPlugin::create(path.to_path_buf(), &header)
        .with_context(|| format!("--record {}", path.display()))
}

/// Logs what became of the grasped object.
fn log_hold(h: &HoldRecord) {
    let fate = match h.grip {
        Some(Grip::Fallen { cause, time_s }) => format!("fell at {time_s:.2} s ({cause:?})"),
        Some(Grip::Carried(_)) => "still in the hand".to_string(),
        Some(_) => "standing on its support".to_string(),
        None => "unknown (no world truth)".to_string(),
    };
    let at = h.object.map_or_else(String::new, |o| {
        format!(
            " at x = {:.2}, y = {:.2} mm, yaw {:.2}°",
            o.x_mm, o.y_mm, o.yaw_deg
        )
    });
    tracing::info!(
        "grasp over ({:?}): object {fate}{at}; {} tightening steps, fingers at {:.1} kPa (estimated), true {:?} kPa",
        h.phase,
        h.tightens,
        h.pressure_kpa,
        h.finger_pressures_kpa
            .iter()
            .map(|p| (p * 10.0).round() / 10.0)
            .collect::<Vec<_>>()
    );
}
