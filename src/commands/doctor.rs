//! `tacpalm doctor`: checks, in plain words, what a robot run needs — the MG400's dashboard,
//! motion and feedback ports, and the camera — and says what is wrong and what to do.

use std::net::IpAddr;
use std::path::PathBuf;
use std::time::Duration;

use anyhow::Result;
use mg400::{Command, CommandClient, FeedbackClient, RobotMode};
use tacpalm_robot::Mg400Config;
use tacpalm_robot::guard::plausible_pose;

use crate::output::write_lines;
use crate::scene::{Scene, WorldConfig};

/// Options of `doctor`.
#[derive(Debug, Clone, clap::Args)]
pub struct DoctorArgs {
    /// A robot scene (`world: Mg400(…)`) whose robot section to check; default: the factory
    /// address 192.168.1.6 and the standard ports.
    #[arg(long)]
    pub scene: Option<PathBuf>,
    /// Check this address instead.
    #[arg(long)]
    pub host: Option<IpAddr>,
}

/// One check's outcome.
#[derive(Debug, Clone, PartialEq)]
pub struct Check {
    /// What was checked.
    pub what: String,
    /// Whether it is fine.
    pub ok: bool,
    /// What was found, and what to do if it is not fine.
    pub detail: String,
}

/// Every check's outcome, one line each on the console.
#[derive(Debug, Clone, PartialEq)]
pub struct Checks(pub Vec<Check>);

impl Checks {
    /// True when every check is fine.
    pub fn all_ok(&self) -> bool {
        self.0.iter().all(|c| c.ok)
    }
}

impl std::fmt::Display for Checks {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write_lines(f, &self.0, |f, c| {
            let mark = if c.ok { "ok " } else { "NO " };
            write!(f, "{mark} {:<28} {}", c.what, c.detail)
        })
    }
}

/// Runs every check.
pub fn doctor(args: &DoctorArgs) -> Result<Checks> {
    let mut config = match &args.scene {
        Some(path) => match Scene::load(path)?.world {
            WorldConfig::Mg400(robot) => robot.robot,
            WorldConfig::Sim(_) | WorldConfig::Folder(_) => anyhow::bail!(
                "{} has no robot (its world is the synthetic one or a replay); give a robot scene (`world: Mg400(…)`, e.g. scenes/robot_fake.ron)",
                path.display()
            ),
        },
        None => Mg400Config::default(),
    };
    if let Some(host) = args.host {
        config.host = host;
    }
    Ok(Checks(
        check_robot(&config)
            .into_iter()
            .chain([check_camera()])
            .collect(),
    ))
}

fn mode_words(mode: RobotMode) -> String {
    match mode {
        RobotMode::Disabled => "disabled (the run enables it)".into(),
        RobotMode::EnabledIdle => "enabled, idle".into(),
        RobotMode::Running => "running a motion (another program may be driving it)".into(),
        RobotMode::Error => "in error: read the alarm on the pendant or with GetErrorID(), clear it (ClearError()) once safe".into(),
        RobotMode::Other(n) => format!("mode {n}"),
    }
}

/// The robot's three ports.
pub fn check_robot(config: &Mg400Config) -> Vec<Check> {
    let timeout = Duration::from_millis(config.timeout_ms.max(1));
    let dash = std::net::SocketAddr::new(config.host, config.dashboard_port);
    let motion = std::net::SocketAddr::new(config.host, config.motion_port);
    let feedback = std::net::SocketAddr::new(config.host, config.feedback_port);
    let mut checks = Vec::new();
    let mut push = |what: String, r: Result<String, String>| {
        let ok = r.is_ok();
        checks.push(Check {
            what,
            ok,
            detail: r.unwrap_or_else(|e| e),
        })
    };
    push(
        format!("dashboard {dash}"),
        CommandClient::connect(dash, timeout)
            .and_then(|mut c| c.send(&Command::RobotMode))
            .map_err(|e| e.to_string())
            .and_then(|r| {
                r.numbers()
                    .and_then(|v| v.first().copied())
                    .map(|m| {
                        format!(
                            "answers; robot {}",
                            mode_words(RobotMode::from_number(m as u64))
                        )
                    })
                    .ok_or_else(|| {
                        format!(
                            "RobotMode() answered `{}`, not a mode number",
                            r.values.join(",")
                        )
                    })
            }),
    );
    push(
        format!("motion {motion}"),
        CommandClient::connect(motion, timeout)
            .map(|_| "accepts a connection".to_string())
            .map_err(|e| e.to_string()),
    );
    push(
        format!("feedback {feedback}"),
        FeedbackClient::connect(feedback, timeout)
            .and_then(|mut c| c.next_packet())
            .map_err(|e| e.to_string())
            .and_then(|f| {
                let [x, y, z, r] = plausible_pose(&f, &config.workspace)
                    .map_err(|b| format!("streams, but {b}"))?;
                Ok(format!(
                    "streams; tool at x {x:.1}, y {y:.1}, z {z:.1} mm, r {r:.1}°"
                ))
            }),
    );
    checks
}

/// The camera.
#[cfg(not(feature = "camera"))]
fn check_camera() -> Check {
    Check {
        what: "camera".into(),
        ok: false,
        detail: "this build has no camera support: rebuild with `cargo build --release --features camera` (Linux: needs `apt-get install libclang-dev`)".into(),
    }
}

/// The camera.
#[cfg(feature = "camera")]
fn check_camera() -> Check {
    match tacpalm_capture::list_cameras() {
        Ok(cams) if cams.is_empty() => Check {
            what: "camera".into(),
            ok: false,
            detail: "no camera found: plug the palm's USB camera in (check `ls /dev/video*` and that your user may read it)".into(),
        },
        Ok(cams) => Check {
            what: "camera".into(),
            ok: true,
            detail: cams
                .iter()
                .map(|(i, name)| format!("{i}: {name}"))
                .collect::<Vec<_>>()
                .join("; "),
        },
        Err(e) => Check {
            what: "camera".into(),
            ok: false,
            detail: format!("cannot list cameras: {e}"),
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mg400::fake::{FakeConfig, FakeServer};

    fn config_for(fake: &FakeServer) -> Mg400Config {
        Mg400Config {
            host: fake.dashboard.ip(),
            dashboard_port: fake.dashboard.port(),
            motion_port: fake.motion.port(),
            feedback_port: fake.feedback.port(),
            timeout_ms: 500,
            ..Mg400Config::default()
        }
    }

    #[test]
    fn a_reachable_controller_passes_and_a_missing_one_says_what_to_check() {
        let fake = FakeServer::start(FakeConfig::loopback_any_port()).unwrap();
        let config = config_for(&fake);
        let checks = check_robot(&config);
        assert!(checks.iter().all(|c| c.ok), "{checks:?}");
        assert!(checks[0].detail.contains("disabled"), "{checks:?}");
        drop(fake);
        let checks = check_robot(&config);
        assert!(checks.iter().all(|c| !c.ok), "{checks:?}");
        assert!(checks[0].detail.contains("check the cable"), "{checks:?}");
        assert!(!check_camera().ok);
    }

    #[test]
    fn a_controller_that_streams_nan_poses_or_never_ends_a_reply_fails_its_checks() {
        use mg400::fake::{Faults, FeedbackFault};
        let fake = FakeServer::start(FakeConfig {
            faults: Faults {
                feedback_fault: Some((0, FeedbackFault::ToolPose([f64::NAN, 0.0, 0.0, 0.0]))),
                stream_reply_to: Some("RobotMode"),
                ..Faults::default()
            },
            ..FakeConfig::loopback_any_port()
        })
        .unwrap();
        let start = std::time::Instant::now();
        let checks = check_robot(&config_for(&fake));
        assert!(
            start.elapsed() < Duration::from_secs(3),
            "{:?}",
            start.elapsed()
        );
        assert!(
            !checks[0].ok && checks[0].detail.contains("without ending its reply"),
            "{checks:?}"
        );
        assert!(
            !checks[2].ok && checks[2].detail.contains("not a finite pose"),
            "{checks:?}"
        );
    }
}
