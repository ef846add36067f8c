//! The `tacpalm` command line.

use std::process::ExitCode;

use anyhow::Result;
use clap::{Parser, Subcommand};
use tacpalm::commands::bench::{CnnBenchArgs, bench_cnn};
use tacpalm::commands::bench_frame::{FrameBenchArgs, bench_frame};
use tacpalm::commands::bench_grasp::{GraspBenchArgs, bench_grasp_stability};
use tacpalm::commands::calibrate::{
    ContactCalibrationArgs, LossCalibrationArgs, calibrate_contact, calibrate_loss_of_contact,
};
use tacpalm::commands::collect::{CollectArgs, collect, describe};
use tacpalm::commands::doctor::{DoctorArgs, doctor};
use tacpalm::commands::eval::{EvalArgs, evaluate};
use tacpalm::commands::fake_mg400::{FakeMg400Args, fake_mg400};
use tacpalm::commands::grasp_stability::{GraspStabilityArgs, grasp_stability};
use tacpalm::commands::light_contact::{IDEAL_DEPTH_MM, LightContactArgs, light_contact};
use tacpalm::commands::model_cost::{ModelCostArgs, model_cost};
use tacpalm::commands::placement::{PlacementArgs, placement};
use tacpalm::commands::pose_adjustment::{PoseAdjustmentArgs, pose_adjustment};
use tacpalm::commands::replay::{ReplayArgs, replay};
use tacpalm::commands::report::{ReportArgs, report};
use tacpalm::commands::robustness::{RobustnessArgs, robustness};
use tacpalm::commands::run::{RunArgs, run_scene};
use tacpalm::commands::tools::{RenderArgs, SsimArgs, render_frame, ssim_of_files};
use tacpalm::commands::train::{TrainArgs, train_model_set};

/// TacPalm: feel for an object with a tactile palm, then grasp it. Runs headless against the
/// synthetic world (default) or the real robot.
#[derive(Debug, Parser)]
#[command(name = "tacpalm", version, about, long_about = None)]
struct Cli {
    /// More log output (-v: debug, -vv: trace). RUST_LOG overrides.
    #[arg(short, long, action = clap::ArgAction::Count, global = true)]
    verbose: u8,
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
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
}

#[derive(Debug, Subcommand)]
enum Bench {
    /// The paper's CNN: training images/s and single-frame inference latency.
    Cnn(CnnBenchArgs),
    /// Wall time of the whole grasp-stability experiment (aim: ≤ 60 s on 2 cores).
    GraspStability(GraspBenchArgs),
    /// The per-frame path at the camera's resolution (1920×1080): preprocess, SSIM, contact
    /// decision, CNN, command, each stage timed (run it under `taskset -c 0`).
    Frame(FrameBenchArgs),
}

#[derive(Debug, Subcommand)]
enum Calibrate {
    /// Light-contact threshold: mean SSIM of random 3 mm contacts on every training object.
    Contact(ContactCalibrationArgs),
    /// Loss-of-contact threshold: mean SSIM at the grasp pose after the strategy's pose
    /// adjustment, 100 trials per training object.
    LossOfContact(LossCalibrationArgs),
}

#[derive(Debug, Subcommand)]
enum Experiment {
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

/// Colour only on a terminal, and not when `NO_COLOR` is set (no-color.org).
fn colour_on_stderr() -> bool {
    use std::io::IsTerminal;
    std::io::stderr().is_terminal() && std::env::var_os("NO_COLOR").is_none_or(|v| v.is_empty())
}

fn main() -> ExitCode {
    keep_freed_memory();
    let cli = Cli::parse();
    let default_level = match (&cli.command, cli.verbose) {
        (_, 2..) => "trace",
        (_, 1) => "debug",
        (Command::Run(_), 0) => "info",
        _ => "warn",
    };
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new(default_level));
    tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .with_ansi(colour_on_stderr())
        .init();
    if matches!(cli.command, Command::Run(_)) {
        tacpalm::interrupt::install();
    }
    match execute(cli.command) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {}", error_chain(&e));
            ExitCode::FAILURE
        }
    }
}

/// Candle allocates and frees blocks of tens of MiB for every tensor operation; by default glibc
/// hands such blocks back to the kernel (mmap/munmap, heap trimming), and training then spent
/// more time in page faults than in arithmetic (measured here: a small `train` run took 66 s with the defaults, 34 s with this).
/// Keep freed memory in the process instead.
#[cfg(all(target_os = "linux", target_env = "gnu"))]
fn keep_freed_memory() {
    // SAFETY: mallopt only changes glibc allocator parameters; it runs first thing in main,
    // before any other thread exists.
    unsafe {
        libc::mallopt(libc::M_MMAP_MAX, 0);
        libc::mallopt(libc::M_TRIM_THRESHOLD, i32::MAX);
    }
}

#[cfg(not(all(target_os = "linux", target_env = "gnu")))]
fn keep_freed_memory() {}

/// The error and its causes, `: `-separated, leaving out causes already quoted by the message
/// before them.
fn error_chain(e: &anyhow::Error) -> String {
    let mut text = String::new();
    for cause in e.chain() {
        let msg = cause.to_string();
        if !text.contains(&msg) {
            if !text.is_empty() {
                text.push_str(": ");
            }
            text.push_str(&msg);
        }
    }
    text
}

fn execute(command: Command) -> Result<()> {
    match command {
        Command::Run(args) => {
            run_scene(&args)?;
        }
        Command::Replay(args) => println!("{}", replay(&args)?),
        Command::Report(args) => {
            let missing = report(&args)?;
            println!("wrote {}", args.out.display());
            if !missing.is_empty() {
                println!("  not run yet: {}", missing.join(", "));
            }
        }
        Command::Calibrate(Calibrate::Contact(args)) => {
            let line = std::env::args().collect::<Vec<_>>().join(" ");
            let cal = calibrate_contact(&args, line)?;
            println!(
                "contact threshold {:.4} (SSIM mean of {} contacts at {} mm; std {:.4}, range {:.3}–{:.3}); wrote {}",
                cal.threshold,
                cal.samples,
                cal.depth_mm,
                cal.ssim_std,
                cal.ssim_range.0,
                cal.ssim_range.1,
                args.output.display()
            );
        }
        Command::Calibrate(Calibrate::LossOfContact(args)) => {
            let line = std::env::args().collect::<Vec<_>>().join(" ");
            let cal = calibrate_loss_of_contact(&args, line)?;
            println!(
                "loss-of-contact threshold {:.4} (SSIM mean at {} adjusted grasp poses of {} trials, mean true depth {:.2} mm; std {:.4}, range {:.3}–{:.3}); wrote {}",
                cal.threshold,
                cal.samples,
                cal.contacts_per_object * cal.objects.len(),
                cal.depth_mm,
                cal.ssim_std,
                cal.ssim_range.0,
                cal.ssim_range.1,
                args.output.display()
            );
        }
        Command::Experiment(Experiment::LightContact(args)) => {
            let (_, s) = light_contact(&args)?;
            println!(
                "light contact, threshold {:.4}, {} trials:",
                s.threshold, s.trials
            );
            for o in &s.per_object {
                println!(
                    "  {:<22} detected {:>2}/{:<2}  contact depth mean {:.2} mm  range {:.2}–{:.2} mm",
                    o.object, o.detected, o.trials, o.mean_depth_mm, o.min_depth_mm, o.max_depth_mm
                );
            }
            println!(
                "  all: detected {}/{}, false detections {}, mean depth at detection {:.2} mm; contact depth within {}–{} mm {}/{}, mean {:.2} mm (paper 2.9); deepest indentation {:.2} mm",
                s.detected,
                s.trials,
                s.false_detections,
                s.mean_detection_depth_mm,
                IDEAL_DEPTH_MM.0,
                IDEAL_DEPTH_MM.1,
                s.within_ideal,
                s.detected,
                s.mean_depth_mm,
                s.max_indentation_mm
            );
            println!("  wrote {}", args.out.display());
        }
        Command::Experiment(Experiment::ModelCost(args)) => {
            let rows = model_cost(&args)?;
            println!(
                "{} configurations; wrote {}",
                rows.len(),
                args.out.join("model-cost.md").display()
            );
        }
        Command::Experiment(Experiment::GraspStability(args)) => {
            let (_, summaries) = grasp_stability(&args)?;
            for s in summaries.iter().filter(|s| s.object == "all") {
                println!(
                    "  {:<8} {:>4}/{:<4} = {:5.1} %  (deepest indentation {})",
                    s.group.name(),
                    s.successes,
                    s.runs,
                    100.0 * s.rate,
                    s.max_indentation_mm
                        .map_or("—".into(), |d| format!("{d:.2} mm"))
                );
            }
            println!("  wrote {}", args.out.display());
        }
        Command::Experiment(Experiment::Robustness(args)) => {
            let (_, summaries) = robustness(&args)?;
            for s in &summaries {
                println!(
                    "  {:<15} success {:>3}/{:<3} = {:5.1} %   dropped {:>2}   safe stops {:>3}/{:<3}   unsafe {}   (deepest indentation {:.2} mm)",
                    s.fault.name(),
                    s.successes,
                    s.trials,
                    100.0 * s.success_rate,
                    s.dropped,
                    s.safe_stops,
                    s.stops,
                    s.unsafe_endings,
                    s.max_indentation_mm
                );
            }
            println!("  wrote {}", args.out.display());
        }
        Command::Experiment(Experiment::Placement(args)) => {
            let (_, summaries) = placement(&args)?;
            for s in summaries.iter().filter(|s| s.object == "all") {
                println!(
                    "  {:<8} placed {:>4}/{:<4} held grasps = {:5.1} % ({:5.1} % of all {} trials; deepest indentation {})",
                    s.group.name(),
                    s.placed,
                    s.grasped,
                    100.0 * s.rate_of_grasped,
                    100.0 * s.rate_of_all,
                    s.runs,
                    s.max_indentation_mm
                        .map_or("—".into(), |d| format!("{d:.2} mm"))
                );
            }
            println!("  wrote {}", args.out.display());
        }
        Command::Experiment(Experiment::PoseAdjustment(args)) => {
            let (_, summaries) = pose_adjustment(&args)?;
            let list = |v: &[f64], unit: &str| {
                v.iter()
                    .map(|e| format!("{e:.2}"))
                    .collect::<Vec<_>>()
                    .join(" → ")
                    + unit
            };
            for s in &summaries {
                let mut line = format!(
                    "  {:<18} reached {:>2}/{:<2}  median moves {}",
                    s.object,
                    s.reached,
                    s.runs,
                    s.median_moves.map_or("—".into(), |m| format!("{m:.1}"))
                );
                if !s.median_offset_mm.is_empty() {
                    line += &format!("  median offset {}", list(&s.median_offset_mm, " mm"));
                }
                if !s.median_yaw_deg.is_empty() {
                    line += &format!("  yaw {}", list(&s.median_yaw_deg, "°"));
                }
                if let (Some(w), Some(c)) = (s.width_error_mm, s.centring_error_mm) {
                    line += &format!(
                        "  width error mean {:.2} max {:.2} mm, centring mean {:.2} max {:.2} mm",
                        w.0, w.1, c.0, c.1
                    );
                }
                line += &format!(
                    "  median time {}  deepest {:.2} mm",
                    s.median_time_s.map_or("—".into(), |t| format!("{t:.1} s")),
                    s.max_indentation_mm
                );
                println!("{line}");
            }
            println!("  wrote {}", args.out.display());
        }
        Command::Collect(args) => {
            let line = std::env::args().collect::<Vec<_>>().join(" ");
            let s = collect(&args, line)?;
            println!(
                "wrote {} frames ({} were already there) to {}",
                s.written,
                s.resumed,
                describe(&args.out)
            );
        }
        Command::Train(args) => {
            let line = std::env::args().collect::<Vec<_>>().join(" ");
            let card = train_model_set(&args, line)?;
            for n in &card.networks {
                println!(
                    "  {:<12} {:>6} samples  best epoch {:>3}/{:<3}  validation loss {:.4}",
                    n.name, n.samples, n.best_epoch, n.epochs_run, n.best_val_loss
                );
            }
            println!("wrote {}", args.out.display());
        }
        Command::Eval(args) => {
            let scores = evaluate(&args)?;
            let mm = |v: Option<f64>| v.map_or("—".to_string(), |v| format!("{v:.2}"));
            for (set, objects) in &scores {
                for (object, s) in objects {
                    println!(
                        "  {set} {object:<22} shape {:>3}/{:<3}  X {} mm  Y {} mm  yaw {}°",
                        s.shape_correct,
                        s.frames,
                        mm(s.x_mae_mm),
                        mm(s.y_mae_mm),
                        mm(s.yaw_mae_deg)
                    );
                }
            }
            println!("wrote {}", args.out.join("table2.md").display());
        }
        Command::Ssim(args) => println!("{:.6}", ssim_of_files(&args)?),
        Command::FakeMg400(args) => fake_mg400(&args)?,
        Command::Doctor(args) => {
            let checks = doctor(&args)?;
            for c in &checks {
                println!(
                    "{} {:<28} {}",
                    if c.ok { "ok " } else { "NO " },
                    c.what,
                    c.detail
                );
            }
            if checks.iter().any(|c| !c.ok) {
                anyhow::bail!("some checks failed (see above)");
            }
        }
        Command::Render(args) => {
            render_frame(&args)?;
            println!("wrote {}", args.output.display());
        }
        Command::Bench(Bench::Frame(args)) => {
            let b = bench_frame(&args)?;
            println!(
                "per-frame path, {}×{} → crop {}×{} → {}×{} (CNN at {}²), {} core(s):",
                b.frame.0,
                b.frame.1,
                b.crop.2,
                b.crop.3,
                b.processed.0,
                b.processed.1,
                b.cnn_input_px,
                b.cores
            );
            for s in &b.stages {
                println!(
                    "  {:<11} median {:7.3} ms   p90 {:7.3} ms",
                    s.stage, s.median_ms, s.p90_ms
                );
            }
            println!(
                "  frame (preprocess + SSIM + decision) {:.3} ms; touching frame (+ CNN + command) {:.3} ms",
                b.frame_ms, b.touching_frame_ms
            );
        }
        Command::Bench(Bench::GraspStability(args)) => {
            let b = bench_grasp_stability(&args)?;
            println!(
                "grasp stability: {} grasps in {:.1} s on {} CPUs ({:.1} grasps/s; {})",
                b.grasps, b.wall_s, b.cpus, b.grasps_per_s, b.cpu
            );
        }
        Command::Bench(Bench::Cnn(args)) => {
            let b = bench_cnn(&args)?;
            println!(
                "CNN {}×{} channels {:?}, {} threads: training {:.1} images/s (batch {}; per step: forward {:.1} ms, backward {:.1} ms, Adam {:.1} ms), inference {:.2} ms median / {:.2} ms p90 per frame",
                b.input_px,
                b.input_px,
                b.channels,
                b.threads,
                b.train_images_per_s,
                b.batch,
                b.step_forward_ms,
                b.step_backward_ms,
                b.step_optimizer_ms,
                b.infer_ms_median,
                b.infer_ms_p90
            );
        }
    }
    Ok(())
}
