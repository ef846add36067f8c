//! Scene files: which world, which plugins, every parameter. RON, read with `implicit_some`
//! so optional fields are written plainly.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use tacpalm_capture::{CameraConfig, FolderConfig};
use tacpalm_contact::{ContactConfig, Threshold, TouchGuard};
use tacpalm_gripper::GripperConfig;
use tacpalm_robot::Mg400Config;
use tacpalm_sensor::SensorConfig;
use tacpalm_sim::SimConfig;
use tacpalm_strategy::{Approach, StrategyConfig};

use crate::calibration::{Calibration, CalibrationKind};

/// A whole scene.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scene {
    /// A short human name, shown in logs.
    #[serde(default)]
    pub name: String,
    /// Frames per second of the palm camera; the simulation advances one frame per update.
    #[serde(default = "default_frame_rate")]
    pub frame_rate_hz: f64,
    /// The run stops (as a failure) after this much application time, s.
    #[serde(default = "default_max_duration")]
    pub max_duration_s: f64,
    /// Where frames and arm feedback come from.
    pub world: WorldConfig,
    /// Frame preprocessing.
    #[serde(default)]
    pub sensor: SensorConfig,
    /// Contact detection and the descent.
    pub contact: ContactScene,
    /// Shape and pose estimation at contact; absent: none.
    #[serde(default)]
    pub perception: Option<PerceptionScene>,
    /// Pre-grasp adjustment after the first touch (needs `perception`); absent: the run ends
    /// at the first contact.
    #[serde(default)]
    pub strategy: Option<StrategyConfig>,
    /// The fingers and pump; absent: a palm without fingers.
    #[serde(default)]
    pub gripper: Option<GripperConfig>,
}

/// The perception section of a scene.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PerceptionScene {
    /// Folder of a trained model set (its `model_card.ron`); relative paths: relative to the
    /// scene file.
    pub models: PathBuf,
    /// Estimate the pose from the frame and its three mirror images, averaged (with the
    /// shipped M2, 28–43 % lower errors on the held-out objects, 31–34 % on edge distances,
    /// `results/table2.md`; the mirror images go through the networks in one batch with the
    /// frame: ≈ 0.6 ms more per touch, `BENCHMARKS.md`). Only for a skin whose pins and camera
    /// are symmetric about both palm axes, as the synthetic TacTip's are. Default: off (the
    /// paper's single estimate).
    #[serde(default)]
    pub mirror: bool,
}

fn default_frame_rate() -> f64 {
    30.0
}

fn default_max_duration() -> f64 {
    30.0
}

/// The world the app runs against.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum WorldConfig {
    /// The synthetic world.
    Sim(Box<SimConfig>),
    /// A Dobot MG400 (or `tacpalm fake-mg400`) as the arm and pump outputs, with palm frames
    /// from the synthetic world at the pose the robot reports.
    Mg400(RobotWorld),
    /// Recorded palm frames from a folder, played one per frame; the arm stands still.
    #[serde(alias = "Replay")]
    Folder(FolderConfig),
}

/// The robot path: a real (or fake) MG400 arm, and where the palm frames come from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotWorld {
    /// How to reach the controller and which outputs drive the pump.
    pub robot: Mg400Config,
    /// The palm frames' source.
    pub frames: FrameSource,
    /// Where each object stands, for `collect` and `calibrate` on the robot (a fixture file,
    /// RON; relative to the scene file). With `frames: Sim(…)` the synthetic world puts each
    /// object on its fixture.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fixtures: Option<PathBuf>,
}

/// Where a robot scene's palm frames come from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum FrameSource {
    /// The synthetic world renders them at the pose the robot reports (its arm limits are not
    /// used: the robot enforces its own), and simulates the object and the fingers.
    Sim(Box<SimConfig>),
    /// The palm's USB camera (needs a build with `--features camera`).
    Camera(CameraConfig),
}

impl WorldConfig {
    /// The synthetic world's settings (the one that renders the frames), if there is one.
    pub fn sim(&self) -> Option<&SimConfig> {
        match self {
            WorldConfig::Sim(sim) => Some(sim.as_ref()),
            WorldConfig::Mg400(RobotWorld {
                frames: FrameSource::Sim(sim),
                ..
            }) => Some(sim.as_ref()),
            WorldConfig::Mg400(_) | WorldConfig::Folder(_) => None,
        }
    }

    /// Range-checks the world's settings that this crate's plugins own (the robot's own
    /// settings are checked by its plugin); the error names the field by its path in the
    /// scene, e.g. `world.Sim.camera.focal_px_per_rad`.
    pub fn validate(&self) -> Result<(), String> {
        match self {
            WorldConfig::Sim(sim) => sim.validate().map_err(|e| format!("world.Sim.{e}")),
            WorldConfig::Folder(folder) => {
                folder.validate().map_err(|e| format!("world.Folder.{e}"))
            }
            WorldConfig::Mg400(RobotWorld { frames, .. }) => match frames {
                FrameSource::Sim(sim) => sim
                    .validate()
                    .map_err(|e| format!("world.Mg400.frames.Sim.{e}")),
                FrameSource::Camera(camera) => camera
                    .validate()
                    .map_err(|e| format!("world.Mg400.frames.Camera.{e}")),
            },
        }
    }

    /// The same, to change.
    pub fn sim_mut(&mut self) -> Option<&mut SimConfig> {
        match self {
            WorldConfig::Sim(sim) => Some(sim.as_mut()),
            WorldConfig::Mg400(RobotWorld {
                frames: FrameSource::Sim(sim),
                ..
            }) => Some(sim.as_mut()),
            WorldConfig::Mg400(_) | WorldConfig::Folder(_) => None,
        }
    }
}

/// An SSIM threshold given directly or taken from a calibration file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum ThresholdSource {
    /// This value, in (0, 1).
    Value(f64),
    /// The threshold in this calibration file (relative paths: relative to the scene file).
    Calibrated(PathBuf),
}

/// The contact section of a scene.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ContactScene {
    /// Contact threshold.
    pub threshold: ThresholdSource,
    /// Loss-of-contact threshold; absent disables the detector.
    #[serde(default)]
    pub loss_threshold: Option<ThresholdSource>,
    /// Descent speed, mm/s.
    #[serde(default = "default_descent_speed")]
    pub descent_speed_mm_s: f64,
    /// Frames to wait before taking the reference frame.
    #[serde(default = "default_settle_frames")]
    pub settle_frames: u32,
    /// Indentation limit past the first touch (with the touch guard) or the declared contact,
    /// whichever comes first, mm; in (0, 5), the skin being 5 mm thick.
    #[serde(default = "default_max_indentation")]
    pub max_indentation_mm: f64,
    /// Lowest palm height any command may ask for, robot base frame, mm.
    pub z_floor_mm: f64,
    /// Lower the palm on start.
    #[serde(default = "yes")]
    pub descend: bool,
    /// Declare contacts (`false`: a blind run, as the random-grasp baseline).
    #[serde(default = "yes")]
    pub detect: bool,
    /// Touch-then-press instead of the paper's single threshold: declare contact at first
    /// touch, then press on to a target depth.
    #[serde(default)]
    pub touch: Option<TouchScene>,
    /// The first-touch guard's noise floor: every descent's indentation limit counts from the
    /// first frame whose SSIM falls below the free skin's noise floor, and a descent that
    /// reaches the limit without a declared contact stops with a fault. Default: from the
    /// contact calibration the scene already names.
    #[serde(default)]
    pub touch_guard: TouchGuardSource,
    /// Time from a command leaving the app to the arm acting on it, s; the descent stops short
    /// of the limit by one frame's travel plus this. Default: 0 for the synthetic arm (it acts
    /// in the frame it is given), [`MG400_LATENCY_S`] for the robot.
    #[serde(default)]
    pub actuation_latency_s: Option<f64>,
}

/// Where the first-touch guard's noise floor comes from.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub enum TouchGuardSource {
    /// The contact calibration the scene names already (`touch.calibration`, else the
    /// `Calibrated` contact threshold's file): its `touch_threshold`, and
    /// [`FELT_WITHIN_FACTOR`] × its `touch_depth_mm`.
    #[default]
    Scene,
    /// The same from this contact calibration file (relative paths: relative to the scene
    /// file).
    Calibrated(PathBuf),
    /// These values.
    Value(TouchGuardValues),
    /// No guard: the limit counts from a declared contact only, and a descent whose contact is
    /// never declared presses on to the floor (or the skin's own limit). Not for a robot.
    Off,
}

/// A first-touch guard given directly.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TouchGuardValues {
    /// The free skin's noise floor: SSIM below it ⇒ the skin touches something, in (0, 1).
    pub threshold: f64,
    /// Deepest the skin can be indented while its SSIM stays above `threshold`, mm.
    pub felt_within_mm: f64,
}

/// The guard's allowance over a calibration's mean touch depth: the skin is taken to be felt
/// by the time it is this many times the mean depth at which SSIM first fell below the noise
/// floor (in the committed calibration, 2 × 0.33 = 0.65 mm; the held-out test objects were
/// felt at 0.19–0.51 mm, one frame's travel included, `results/light-contact.md`).
pub const FELT_WITHIN_FACTOR: f64 = 2.0;

/// The default actuation latency of the MG400 path, s: a command's trip through the command
/// worker and the controller's queue (an allowance, not measured on the robot yet).
pub const MG400_LATENCY_S: f64 = 0.1;

/// Touch-then-press settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TouchScene {
    /// Calibration file holding `touch_threshold` and `touch_depth_mm` (relative paths:
    /// relative to the scene file).
    pub calibration: PathBuf,
    /// Indentation to press to, mm: the palm presses on by `target − touch_depth_mm` after
    /// touch.
    pub target_depth_mm: f64,
}

fn default_descent_speed() -> f64 {
    5.0
}
fn default_settle_frames() -> u32 {
    5
}
fn default_max_indentation() -> f64 {
    4.0
}
fn yes() -> bool {
    true
}

/// Why a scene could not be loaded.
#[derive(Debug, thiserror::Error)]
pub enum SceneError {
    /// The file could not be read.
    #[error("cannot read scene file {path}: {source}")]
    Read {
        /// The file.
        path: String,
        /// Why.
        source: std::io::Error,
    },
    /// The file is not a valid scene.
    #[error("{path}:{line}:{column}: {message}")]
    Parse {
        /// The file.
        path: String,
        /// 1-based line.
        line: usize,
        /// 1-based column.
        column: usize,
        /// What is wrong, naming the field.
        message: String,
    },
    /// A threshold file referenced by the scene failed to load.
    #[error("scene {scene}: {source}")]
    Calibration {
        /// The scene file.
        scene: String,
        /// Why the calibration failed.
        source: crate::calibration::CalibrationError,
    },
    /// A setting is out of range.
    #[error("scene {scene}: {message}")]
    Invalid {
        /// The scene file.
        scene: String,
        /// What is wrong and how to fix it.
        message: String,
    },
}

/// RON options shared by every file TacPalm reads.
pub fn ron_options() -> ron::Options {
    ron::Options::default().with_default_extension(ron::extensions::Extensions::IMPLICIT_SOME)
}

/// Parses RON text into `T`; errors carry the file, line, column and the field.
pub fn parse_ron<T: serde::de::DeserializeOwned>(text: &str, path: &Path) -> Result<T, SceneError> {
    ron_options().from_str(text).map_err(|e| SceneError::Parse {
        path: path.display().to_string(),
        line: e.span.start.line,
        column: e.span.start.col,
        message: e.code.to_string(),
    })
}

impl Scene {
    /// Reads and checks a scene file: unknown fields are parse errors, and every setting is
    /// range-checked ([`Scene::validate`]), the error naming the file and the field.
    pub fn load(path: &Path) -> Result<Self, SceneError> {
        let text = std::fs::read_to_string(path).map_err(|source| SceneError::Read {
            path: path.display().to_string(),
            source,
        })?;
        let scene: Scene = parse_ron(&text, path)?;
        let scene = scene.resolve_paths(path.parent().unwrap_or(Path::new(".")))?;
        scene.validate(&path.display().to_string())?;
        Ok(scene)
    }

    /// Makes relative calibration paths relative to `dir` (the scene file's folder).
    fn resolve_paths(mut self, dir: &Path) -> Result<Self, SceneError> {
        let fix = |t: &mut ThresholdSource| {
            if let ThresholdSource::Calibrated(p) = t
                && p.is_relative()
            {
                *p = dir.join(&*p);
            }
        };
        fix(&mut self.contact.threshold);
        if let Some(p) = &mut self.perception
            && p.models.is_relative()
        {
            p.models = dir.join(&p.models);
        }
        if let Some(touch) = &mut self.contact.touch
            && touch.calibration.is_relative()
        {
            touch.calibration = dir.join(&touch.calibration);
        }
        if let Some(t) = &mut self.contact.loss_threshold {
            fix(t);
        }
        if let TouchGuardSource::Calibrated(p) = &mut self.contact.touch_guard
            && p.is_relative()
        {
            *p = dir.join(&*p);
        }
        if let WorldConfig::Folder(r) = &mut self.world
            && r.folder.is_relative()
        {
            r.folder = dir.join(&r.folder);
        }
        if let WorldConfig::Mg400(RobotWorld {
            fixtures: Some(f), ..
        }) = &mut self.world
            && f.is_relative()
        {
            *f = dir.join(&*f);
        }
        Ok(self)
    }

    /// The simulation step, s.
    pub fn frame_period_s(&self) -> f64 {
        1.0 / self.frame_rate_hz
    }

    /// Checks the scene-level settings; `origin` names the file in messages.
    pub fn validate(&self, origin: &str) -> Result<(), SceneError> {
        let invalid = |message: String| SceneError::Invalid {
            scene: origin.to_string(),
            message,
        };
        if !(self.frame_rate_hz > 0.0 && self.frame_rate_hz <= 1000.0) {
            return Err(invalid(format!(
                "frame_rate_hz must lie in (0, 1000], got {}",
                self.frame_rate_hz
            )));
        }
        if !(self.max_duration_s > 0.0 && self.max_duration_s.is_finite()) {
            return Err(invalid(format!(
                "max_duration_s must be positive, got {}",
                self.max_duration_s
            )));
        }
        if let Some(strategy) = &self.strategy {
            if strategy.approach == Approach::Adjust && self.perception.is_none() {
                return Err(invalid(
                    "the strategy adjusts from pose estimates: add a `perception: (models: \"...\")` section, or set `strategy: (approach: Touch)`".into(),
                ));
            }
            if strategy.grasp.is_some() && self.gripper.is_none() {
                return Err(invalid(
                    "the strategy grasps but the scene has no fingers: add a `gripper: (fingers: 2)` section, or remove `strategy.grasp`".into(),
                ));
            }
            strategy.validate().map_err(|e| invalid(e.to_string()))?;
        }
        if let Some(gripper) = &self.gripper {
            gripper
                .validate()
                .map_err(|e| invalid(format!("gripper: {e}")))?;
        }
        self.world.validate().map_err(invalid)?;
        self.sensor
            .validate()
            .map_err(|e| invalid(format!("sensor.{e}")))?;
        Ok(())
    }

    /// The contact plugin's settings, with thresholds read from their calibration files.
    pub fn contact_config(&self, origin: &str) -> Result<ContactConfig, SceneError> {
        let resolve = |t: &ThresholdSource,
                       kind: CalibrationKind|
         -> Result<Threshold, SceneError> {
            let value = match t {
                ThresholdSource::Value(v) => *v,
                ThresholdSource::Calibrated(path) => {
                    let cal =
                        Calibration::load(path).map_err(|source| SceneError::Calibration {
                            scene: origin.to_string(),
                            source,
                        })?;
                    if cal.preprocessing != self.sensor.preprocessing {
                        tracing::warn!(
                            file = %path.display(),
                            "the calibration was made with other preprocessing than this scene uses; recalibrate with `tacpalm calibrate`"
                        );
                    }
                    if cal.kind != kind {
                        return Err(SceneError::Invalid {
                            scene: origin.to_string(),
                            message: format!(
                                "{} holds a {:?} calibration where a {kind:?} threshold is needed",
                                path.display(),
                                cal.kind
                            ),
                        });
                    }
                    cal.threshold
                }
            };
            Threshold::new(value).map_err(|e| SceneError::Invalid {
                scene: origin.to_string(),
                message: e.to_string(),
            })
        };
        let c = &self.contact;
        let (threshold, press_mm) = match &c.touch {
            None => (resolve(&c.threshold, CalibrationKind::Contact)?, None),
            Some(touch) => {
                let cal = Calibration::load(&touch.calibration).map_err(|source| {
                    SceneError::Calibration {
                        scene: origin.to_string(),
                        source,
                    }
                })?;
                let invalid = |message: String| SceneError::Invalid {
                    scene: origin.to_string(),
                    message,
                };
                let (Some(touch_depth_mm), Some(touch_threshold)) =
                    (cal.touch_depth_mm, cal.touch_threshold)
                else {
                    return Err(invalid(format!(
                        "touch.calibration {} has no touch threshold (it is a {:?} calibration); run `tacpalm calibrate contact` and name its file",
                        touch.calibration.display(),
                        cal.kind
                    )));
                };
                let press = touch.target_depth_mm - touch_depth_mm;
                if press.is_nan() || press < 0.0 {
                    return Err(invalid(format!(
                        "touch.target_depth_mm ({}) is shallower than the calibrated touch depth ({touch_depth_mm:.2} mm)",
                        touch.target_depth_mm
                    )));
                }
                let t = Threshold::new(touch_threshold).map_err(|e| invalid(e.to_string()))?;
                (t, Some(press))
            }
        };
        let touch_guard = self.touch_guard(origin)?;
        Ok(ContactConfig {
            threshold,
            press_mm,
            touch_guard,
            loss_threshold: c
                .loss_threshold
                .as_ref()
                .map(|t| resolve(t, CalibrationKind::LossOfContact))
                .transpose()?,
            descent_speed_mm_s: c.descent_speed_mm_s,
            settle_frames: c.settle_frames,
            max_indentation_mm: c.max_indentation_mm,
            z_floor_mm: c.z_floor_mm,
            descend: c.descend,
            detect: c.detect,
        })
    }

    /// The first-touch guard's settings: its noise floor from [`ContactScene::touch_guard`],
    /// the latency from [`ContactScene::actuation_latency_s`] or the world's default.
    fn touch_guard(&self, origin: &str) -> Result<Option<TouchGuard>, SceneError> {
        let invalid = |message: String| SceneError::Invalid {
            scene: origin.to_string(),
            message,
        };
        let c = &self.contact;
        let from_file = |path: &Path| -> Result<(f64, f64), SceneError> {
            let cal = Calibration::load(path).map_err(|source| SceneError::Calibration {
                scene: origin.to_string(),
                source,
            })?;
            match (cal.kind, cal.touch_threshold, cal.touch_depth_mm) {
                (CalibrationKind::Contact, Some(threshold), Some(depth)) => {
                    Ok((threshold, FELT_WITHIN_FACTOR * depth))
                }
                _ => Err(invalid(format!(
                    "contact.touch_guard: {} has no touch threshold (it is a {:?} calibration); run `tacpalm calibrate contact` and name its file in `touch_guard: Calibrated(\"…\")`",
                    path.display(),
                    cal.kind
                ))),
            }
        };
        let (threshold, felt_within_mm) = match &c.touch_guard {
            TouchGuardSource::Off => return Ok(None),
            TouchGuardSource::Value(v) => (v.threshold, v.felt_within_mm),
            TouchGuardSource::Calibrated(path) => from_file(path)?,
            TouchGuardSource::Scene => match (&c.touch, &c.threshold) {
                (Some(touch), _) => from_file(&touch.calibration)?,
                (None, ThresholdSource::Calibrated(path)) => from_file(path)?,
                (None, ThresholdSource::Value(_)) => {
                    return Err(invalid(
                        "contact.touch_guard: the scene names no contact calibration to take the free skin's noise floor from; add `touch_guard: Calibrated(\"…/contact.ron\")`, or `touch_guard: Value((threshold: 0.96, felt_within_mm: 0.65))`, or (not on a robot) `touch_guard: Off`".into(),
                    ));
                }
            },
        };
        let threshold = Threshold::new(threshold)
            .map_err(|e| invalid(format!("contact.touch_guard.threshold: {e}")))?;
        let latency_s = c.actuation_latency_s.unwrap_or(match self.world {
            WorldConfig::Mg400(_) => MG400_LATENCY_S,
            WorldConfig::Sim(_) | WorldConfig::Folder(_) => 0.0,
        });
        if !(0.0..=tacpalm_contact::detect::MAX_LATENCY_S).contains(&latency_s) {
            return Err(invalid(format!(
                "contact.actuation_latency_s must lie in [0, {}] s, got {latency_s}",
                tacpalm_contact::detect::MAX_LATENCY_S
            )));
        }
        Ok(Some(TouchGuard {
            threshold,
            felt_within_mm,
            latency_s,
        }))
    }
}
