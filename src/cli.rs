//! The command line's structure (clap derive) and its dispatch: each command parses its
//! options, calls the library and prints the result's `Display`.

use anyhow::Result;
use clap::{Parser, Subcommand};
use tacpalm::commands::bench::{CnnBenchArgs, bench_cnn};
use tacpalm::commands::bench_frame::{FrameBenchArgs, bench_frame};
use tacpalm::commands::bench_grasp::{GraspBenchArgs, bench_grasp_stability};
use tacpalm::commands::collect::{CollectArgs, collect};
use tacpalm::commands::doctor::{DoctorArgs, doctor};
use tacpalm::experiments::calibrate::{
    CalibrationSummary, ContactCalibrationArgs, LossCalibrationArgs, calibrate_contact,
    calibrate_loss_of_contact,
};

use tacpalm::commands::camera::{CameraArgs, camera};
use tacpalm::commands::fake_mg400::{FakeMg400Args, fake_mg400};
use tacpalm::commands::replay::{ReplayArgs, replay};
use tacpalm::commands::report::{ReportArgs, report};
use tacpalm::commands::run::{RunArgs, run_scene};
use tacpalm::commands::stand_in::{StandIn, stand_in};
use tacpalm::commands::tools::{RenderArgs, SsimArgs, render_frame, ssim_of_files};
use tacpalm::experiments::grasp_stability::{GraspStabilityArgs, grasp_stability};
use tacpalm::experiments::light_contact::{LightContactArgs, light_contact};
use tacpalm::experiments::model_cost::{ModelCostArgs, model_cost};
use tacpalm::experiments::placement::{PlacementArgs, placement};
use tacpalm::experiments::pose_adjustment::{PoseAdjustmentArgs, pose_adjustment};
use tacpalm::experiments::pose_estimation::{EvalArgs, EvalSummary, evaluate};
use tacpalm::experiments::robustness::{RobustnessArgs, robustness};
use tacpalm::output::command_line;
use tacpalm::training::{TrainArgs, TrainSummary, train_model_set};

/// TacPalm: feel for an object with a tactile palm, then grasp it. Runs headless against the
/// synthetic world (default) or the real robot.
#[derive(Debug, Parser)]
#[command(name = "tacpalm", version, about, long_about = None)]
pub struct Cli {
    /// More log output (-v: debug, -vv: trace). RUST_LOG overrides.
    #[arg(short, long, action = clap::ArgAction::Count, global = true)]
    pub verbose: u8,
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Run a scene headless (e.g. `tacpalm run scenes/default.ron`).
    Run(RunArgs),
    /// Play a recording (`run --record FILE`) back through its scene's pipeline and check that
    /// every decision comes out identical.
    Replay(ReplayArgs),
    /// Calibrate a detector threshold on the training objects.
    #[command(subcommand)]
    Calibrate(Calibrate),
    /// Collect a tactile dataset on the synthetic world (Bristol layout, resumable).
    Collect(CollectArgs),
    /// Train a model set (shape classifier + per-class pose regressors) on a dataset.
    Train(Box<TrainArgs>),
    /// Evaluate trained model sets on held-out frames: a Table-2-style MAE table.
    Eval(EvalArgs),
    /// Run one of the paper's experiments on the synthetic world.
    #[command(subcommand)]
    Experiment(Experiment),
    /// Print the SSIM of two images (the contact detector's definition).
    Ssim(SsimArgs),
    /// Render one synthetic palm frame to a PNG.
    Render(RenderArgs),
    /// Set up the palm camera: find the skin's disc and pins in raw frames from the scene's
    /// frame source, propose the crop and threshold, write them into a copy of the scene.
    Camera(CameraArgs),
    /// Serve a fake Dobot MG400 controller (real protocol, kinematic robot, injectable faults).
    FakeMg400(FakeMg400Args),
    /// Check what a robot run needs (the MG400's ports, the camera) and say what is wrong.
    Doctor(DoctorArgs),
    /// Assemble results/REPORT.md from the latest experiment outputs, the paper's numbers
    /// beside ours.
    Report(ReportArgs),
    /// Measure speed (JSON out); see BENCHMARKS.md.
    #[command(subcommand)]
    Bench(Bench),
    /// Developer tool: render a stand-in for a published real TacTip dataset on the synthetic
    /// world, in the lab's own layout (for work on real data when it is not at hand).
    #[command(subcommand)]
    StandIn(StandIn),
}

#[derive(Debug, Subcommand)]
pub enum Bench {
    /// The paper's CNN: training images/s and single-frame inference latency.
    Cnn(CnnBenchArgs),
    /// Wall time of the whole grasp-stability experiment (aim: ≤ 60 s on 2 cores).
    GraspStability(GraspBenchArgs),
    /// The per-frame path at the camera's resolution (1920×1080): preprocess, SSIM, contact
    /// decision, CNN, command, each stage timed (run it under `taskset -c 0`).
    Frame(FrameBenchArgs),
}

#[derive(Debug, Subcommand)]
pub enum Calibrate {
    /// Light-contact threshold: mean SSIM of random 3 mm contacts on every training object.
    Contact(ContactCalibrationArgs),
    /// Loss-of-contact threshold: mean SSIM at the grasp pose after the strategy's pose
    /// adjustment, 100 trials per training object.
    LossOfContact(LossCalibrationArgs),
}

#[derive(Debug, Subcommand)]
pub enum Experiment {
    /// Light-contact test: random poses on the test objects, true depth at detection.
    LightContact(LightContactArgs),
    /// Accuracy vs cost of the CNN: trains one class's regressor per input size, widths and
    /// dataset size, and scores it on the held-out objects.
    ModelCost(ModelCostArgs),
    /// Pre-grasp adjustment test (Fig. 12): random start poses on an egg, bottle rims and a
    /// box; the strategy runs to the grasp pose; errors at each touch, width and centring.
    PoseAdjustment(PoseAdjustmentArgs),
    /// Grasp-stability ablation (Fig. 13): random grasp, + contact detection, + pose
    /// adjustment, + loss-of-contact control, on every test and everyday-like object; success =
    /// still in the hand 5 s after the lift.
    GraspStability(GraspStabilityArgs),
    /// Placement test (Fig. 14): grasp from a fixture's 7 mm peg, carry to a second fixture,
    /// release; placed when the peg fits the object's 8 mm slot. Random grasp vs the full
    /// strategy.
    Placement(PlacementArgs),
    /// Robustness: the full strategy under each fault the synthetic world can inject (frame
    /// drops, camera outage, frozen camera, noise burst, lighting drift, worn pins, slippery
    /// object, arm error); grasp success and safe stops per fault.
    Robustness(RobustnessArgs),
}

/// Runs `command` and prints what it made.
pub fn execute(command: Command) -> Result<()> {
    match command {
        Command::Run(args) => {
            run_scene(&args)?;
        }
        Command::Replay(args) => println!("{}", replay(&args)?),
        Command::Report(args) => println!("{}", report(&args)?),
        Command::Calibrate(Calibrate::Contact(args)) => {
            let cal = calibrate_contact(&args, command_line())?;
            println!("{}", CalibrationSummary::new(cal, &args.output));
        }
        Command::Calibrate(Calibrate::LossOfContact(args)) => {
            let cal = calibrate_loss_of_contact(&args, command_line())?;
            println!("{}", CalibrationSummary::new(cal, &args.output));
        }
        Command::Experiment(experiment) => run_experiment(experiment)?,
        Command::Collect(args) => println!("{}", collect(&args, command_line())?),
        Command::StandIn(args) => println!("{}", stand_in(&args)?),
        Command::Train(args) => {
            let card = train_model_set(&args, command_line())?;
            println!("{}", TrainSummary::new(&card, &args.out));
        }
        Command::Eval(args) => println!("{}", EvalSummary::new(evaluate(&args)?, &args.out)),
        Command::Ssim(args) => println!("{:.6}", ssim_of_files(&args)?),
        Command::Camera(args) => println!("{}", camera(&args)?),
        Command::FakeMg400(args) => fake_mg400(&args)?,
        Command::Doctor(args) => {
            let checks = doctor(&args)?;
            println!("{checks}");
            if !checks.all_ok() {
                anyhow::bail!("some checks failed (see above)");
            }
        }
        Command::Render(args) => {
            render_frame(&args)?;
            println!("wrote {}", args.output.display());
        }
        Command::Bench(Bench::Frame(args)) => println!("{}", bench_frame(&args)?),
        Command::Bench(Bench::GraspStability(args)) => {
            println!("{}", bench_grasp_stability(&args)?);
        }
        Command::Bench(Bench::Cnn(args)) => println!("{}", bench_cnn(&args)?),
    }
    Ok(())
}

/// Runs an experiment and prints its summary and where its files went.
fn run_experiment(experiment: Experiment) -> Result<()> {
    let out = match experiment {
        Experiment::LightContact(args) => {
            println!("{}", light_contact(&args)?.1);
            args.trial.out
        }
        Experiment::ModelCost(args) => {
            println!("{}", model_cost(&args)?);
            return Ok(());
        }
        Experiment::GraspStability(args) => {
            println!("{}", grasp_stability(&args)?.1);
            args.trial.out
        }
        Experiment::Robustness(args) => {
            println!("{}", robustness(&args)?.1);
            args.trial.out
        }
        Experiment::Placement(args) => {
            println!("{}", placement(&args)?.1);
            args.trial.out
        }
        Experiment::PoseAdjustment(args) => {
            println!("{}", pose_adjustment(&args)?.1);
            args.trial.out
        }
    };
    println!("  wrote {}", out.display());
    Ok(())
}
