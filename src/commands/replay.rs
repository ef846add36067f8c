//! `tacpalm replay FILE`: a recorded run fed back through its scene's pipeline, every decision
//! checked against the recording.

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use tacpalm_record::playback::count_unplayed;
use tacpalm_record::{PlaybackCheck, PlaybackPlugin, RecordingReader};

use crate::assemble::build_playback_app;
use crate::runner::{RunReport, run_to_end};
use crate::scene::{Scene, parse_ron};

/// Options of `replay`.
#[derive(Debug, Clone, clap::Args)]
pub struct ReplayArgs {
    /// The recording (`tacpalm run SCENE --record FILE`).
    pub file: PathBuf,
    /// Play it through this scene's pipeline instead of the recorded one (to see where changed
    /// settings would decide differently); its world is ignored.
    #[arg(long)]
    pub scene: Option<PathBuf>,
}

/// Replays the recording; the replayed run's report and the check of its decisions.
pub fn replay_recording(args: &ReplayArgs) -> Result<(RunReport, PlaybackCheck)> {
    let (reader, header) = RecordingReader::open(&args.file)?;
    let (scene, origin) = match &args.scene {
        Some(path) => (Scene::load(path)?, path.display().to_string()),
        None => {
            let origin = format!("{} (recorded from {})", args.file.display(), header.origin);
            let scene: Scene = parse_ron(&header.scene, &args.file)
                .with_context(|| format!("the scene recorded in {}", args.file.display()))?;
            (scene, origin)
        }
    };
    let mut app = build_playback_app(&scene, &origin, PlaybackPlugin::new(reader))?;
    let report = run_to_end(&mut app);
    let check = count_unplayed(app.world_mut())?;
    Ok((report, check))
}

/// `replay` on the command line: an error unless every decision came out the same.
pub fn replay(args: &ReplayArgs) -> Result<String> {
    let (report, check) = replay_recording(args)?;
    let file = args.file.display();
    if let Some(d) = &check.divergence {
        bail!(
            "{file}: the replay decided differently at {d}; {} frames matched before it",
            check.frames_compared.saturating_sub(1)
        );
    }
    if let Some(e) = &check.error {
        bail!(
            "{file}: {e}; the {} frames before it replayed identically",
            check.frames_compared
        );
    }
    if check.unplayed > 0 {
        bail!(
            "{file}: the replayed run ended ({:?}) with {} recorded frames left: it stopped earlier than the recorded one",
            report.outcome,
            check.unplayed
        );
    }
    Ok(format!(
        "{file}: {} frames replayed, every decision identical (outcome {:?}, {} touches, faults: {})",
        check.frames_compared,
        report.outcome,
        report.touches.len(),
        if report.faults.is_empty() {
            "none".to_string()
        } else {
            report.faults.join("; ")
        }
    ))
}
