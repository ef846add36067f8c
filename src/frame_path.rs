//! The per-frame path as plain calls to the functions the plugins' systems call each frame:
//! a raw camera frame → preprocessing (crop, area resize, adaptive threshold) → SSIM against
//! the reference → the contact decision, the descent step and the indentation rule → (when
//! touching) the CNN → the servo's arm command. No stage has logic of its own here, so the
//! benchmark cannot drift from the plugins it times. `tacpalm bench frame` times each stage; `tests/frame_allocations.rs` checks that
//! the path allocates nothing once warm.

use image::GrayImage;
use tacpalm_contact::descent::{DescentInput, descent_step};
use tacpalm_contact::detect::{depth_limit, is_contact};
use tacpalm_contact::{ContactConfig, Descent};
use tacpalm_core::{ArmCommand, ArmIntent, Pose, SafeStop, resolve_arm_command};
use tacpalm_perception::{PoseGuess, PoseModel};
use tacpalm_sensor::preprocess::{PreprocessError, Preprocessing, Preprocessor};
use tacpalm_sensor::ssim::{SsimError, SsimScratch};
use tacpalm_strategy::{CurvedEstimate, ServoStep, StrategyConfig, servo_step};

/// Everything the path keeps between frames (buffers sized by the first frame).
pub struct FramePath {
    preprocessor: Preprocessor,
    ssim: SsimScratch,
    reference: GrayImage,
    processed: GrayImage,
    contact: ContactConfig,
    strategy: StrategyConfig,
    closing_axis_deg: f64,
}

/// What one frame decided.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrameDecision {
    /// SSIM of the frame to the reference.
    pub ssim: f64,
    /// The palm touches something.
    pub contact: bool,
    /// The command that leaves for the arm (robot base frame).
    pub command: ArmCommand,
}

/// Why the path cannot run on a frame.
#[derive(Debug, thiserror::Error)]
pub enum FramePathError {
    /// The preprocessing does not fit the frame.
    #[error("preprocessing: {0}")]
    Preprocess(#[from] PreprocessError),
    /// SSIM cannot compare the frame with the reference.
    #[error("ssim: {0}")]
    Ssim(#[from] SsimError),
}

impl FramePath {
    /// A path with `preprocessing`, the reference taken from `reference_raw` (a free-palm
    /// frame), the scene's contact settings (threshold, z floor, indentation limit) and its
    /// strategy (servo, move speed), for fingers closing along `closing_axis_deg` (palm
    /// frame, degrees from the palm's x axis: the scene's gripper's).
    pub fn new(
        preprocessing: Preprocessing,
        reference_raw: &GrayImage,
        contact: ContactConfig,
        strategy: StrategyConfig,
        closing_axis_deg: f64,
    ) -> Result<Self, FramePathError> {
        let mut preprocessor = Preprocessor::new(preprocessing)?;
        let mut reference = GrayImage::new(0, 0);
        preprocessor.process(reference_raw, &mut reference)?;
        Ok(Self {
            preprocessor,
            ssim: SsimScratch::new(),
            reference,
            processed: GrayImage::new(0, 0),
            contact,
            strategy,
            closing_axis_deg,
        })
    }

    /// Stage 1: the raw frame → the processed frame.
    pub fn preprocess(&mut self, raw: &GrayImage) -> Result<(), FramePathError> {
        Ok(self.preprocessor.process(raw, &mut self.processed)?)
    }

    /// Stage 2: SSIM of the processed frame to the reference.
    pub fn measure(&mut self) -> Result<f64, FramePathError> {
        Ok(self.ssim.ssim(&self.processed, &self.reference)?)
    }

    /// Stage 3: the contact decision, the descent's next command ([`descent_step`], as the
    /// contact plugin runs it) and the arm's owner's clamp to the indentation limit
    /// ([`resolve_arm_command`]); palm at `palm`, contact declared at `declared_z`.
    pub fn decide_contact(&self, ssim: f64, palm: &Pose, declared_z: Option<f64>) -> FrameDecision {
        let contact = is_contact(ssim, self.contact.threshold);
        let input = DescentInput {
            palm: *palm,
            contact: contact.then_some(*palm),
            arrived: false,
            fresh: true,
            guard_stop_z: None,
        };
        let step = descent_step(Descent::Descending, &input, &self.contact);
        let c = &self.contact;
        let limit = depth_limit(c.z_floor_mm, declared_z, c.max_indentation_mm);
        let intents = step.command.map(ArmIntent::contact);
        let command =
            resolve_arm_command(ArmCommand::stop(), intents, &limit, &SafeStop::default());
        FrameDecision {
            ssim,
            contact,
            command,
        }
    }

    /// Stage 4 (touching frames): the CNN's estimate of the processed frame (with `mirror`,
    /// averaged with its mirror images', as the scene's `perception.mirror` asks).
    pub fn perceive(&self, model: &mut PoseModel, mirror: bool) -> candle_core::Result<PoseGuess> {
        if mirror {
            model.estimate_mirrored(&self.processed)
        } else {
            model.estimate(&self.processed)
        }
    }

    /// Stage 5 (touching frames): the servo's command for an estimate made at `palm`.
    pub fn command(&self, palm: &Pose, estimate: &CurvedEstimate) -> ArmCommand {
        match servo_step(
            palm,
            estimate,
            0,
            self.closing_axis_deg,
            &self.strategy.servo,
        ) {
            Ok(ServoStep::Adjust([lift, _]) | ServoStep::Last([lift, _])) => {
                ArmCommand::move_to(lift, self.strategy.move_speed_mm_s)
            }
            Ok(ServoStep::Converged) | Err(_) => ArmCommand::stop(),
        }
    }

    /// The processed frame of the last [`Self::preprocess`].
    pub fn processed(&self) -> &GrayImage {
        &self.processed
    }
}
