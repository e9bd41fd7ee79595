//! The `omnislam` command line: one file per subcommand, each with its
//! `Args` struct and its `run` function.

use clap::{Parser, Subcommand};

mod bench;
mod calib;
mod capture;
mod demo;
mod depth;
mod eval;
mod map;
mod progress;
mod run;
mod sim;
mod vo;
mod vocab;

/// Omnidirectional localization and dense mapping for a rig of four 220°
/// fisheye cameras.
#[derive(Debug, Parser)]
#[command(name = "omnislam", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Run the whole pipeline on built-in defaults: simulate, estimate
    /// depth, fuse a map, evaluate both against ground truth.
    Demo(demo::DemoArgs),
    /// Inspect a rig calibration; project and unproject points through it.
    Calib(calib::CalibArgs),
    /// Render a synthetic rig sequence with ground truth (OmniMVS layout).
    Sim(sim::SimArgs),
    /// Estimate 360° inverse-depth maps by spherical sweeping.
    Depth(depth::DepthArgs),
    /// Fuse depth maps and poses into a TSDF volume and a mesh.
    Map(map::MapArgs),
    /// Capture synchronized frame sets from four V4L2 cameras.
    Capture(capture::CaptureArgs),
    /// Measure estimates against ground truth (prints JSON).
    Eval(eval::EvalArgs),
    /// Time the main stages on this machine.
    Bench(bench::BenchArgs),
    /// Visual odometry of the rig over a dataset (trajectory, keyframes).
    Vo(vo::VoArgs),
    /// The system over a dataset: odometry, 360° depth and the TSDF map at
    /// the estimated poses, with metrics and a report.
    Run(run::RunArgs),
    /// Place-recognition vocabulary: train, inspect, evaluate.
    Vocab(vocab::VocabArgs),
}

/// Parses the process arguments and runs the chosen command.
pub fn run() -> anyhow::Result<()> {
    let cli = Cli::parse();
    match &cli.command {
        Command::Demo(args) => demo::run(args),
        Command::Calib(args) => calib::run(args),
        Command::Sim(args) => sim::run(args),
        Command::Depth(args) => depth::run(args),
        Command::Map(args) => map::run(args),
        Command::Capture(args) => capture::run(args),
        Command::Eval(args) => eval::run(args),
        Command::Bench(args) => bench::run(args),
        Command::Vo(args) => vo::run(args),
        Command::Run(args) => run::run(args),
        Command::Vocab(args) => vocab::run(args),
    }
}
