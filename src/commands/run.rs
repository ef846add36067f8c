//! `tacpalm run SCENE`: a headless run of a scene.

use std::path::PathBuf;

use anyhow::{Result, bail};

use crate::assemble::{build_app, build_dry_run_app};
use tacpalm_sim::hand::Grip;

use crate::runner::{HoldRecord, Outcome, RunReport, run_headless};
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
}

/// Runs the scene to the end and logs what happened; an error if no contact was made (or,
/// with a strategy, the palm did not reach the grasp pose).
pub fn run_scene(args: &RunArgs) -> Result<RunReport> {
    let origin = args.scene.display().to_string();
    let mut scene = Scene::load(&args.scene)?;
    if let Some(seed) = args.seed {
        let Some(sim) = scene.world.sim_mut() else {
            bail!("--seed sets the synthetic world's seed, and {origin} has none");
        };
        sim.seed = seed;
    }
    tracing::info!(scene = %origin, name = %scene.name, "starting");
    let app = if args.dry_run {
        build_dry_run_app(&scene, &origin)?
    } else {
        build_app(&scene, &origin)?
    };
    let report = run_headless(app);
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
