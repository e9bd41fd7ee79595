//! `omnislam bench`: timings of the main stages on this machine. Benchmarks
//! print figures; they never pass or fail.

use clap::{Args, Subcommand};

mod depth;
mod sim;
mod tsdf;
mod vo;

/// Arguments of `omnislam bench`.
#[derive(Debug, Args)]
pub struct BenchArgs {
    #[command(subcommand)]
    what: Bench,
}

#[derive(Debug, Subcommand)]
enum Bench {
    /// Simulator rendering: frame sets per second.
    Sim(sim::BenchSimArgs),
    /// Spherical sweep: every stage, CPU and Vulkan in the same run.
    Depth(depth::BenchDepthArgs),
    /// TSDF integration (rays/s, ms per frame) and meshing.
    Tsdf(tsdf::BenchTsdfArgs),
    /// Visual odometry: ms per frame set by stage.
    Vo(vo::BenchVoArgs),
}

/// Runs `omnislam bench`.
pub fn run(args: &BenchArgs) -> anyhow::Result<()> {
    match &args.what {
        Bench::Sim(a) => sim::run(a),
        Bench::Depth(a) => depth::run(a),
        Bench::Tsdf(a) => tsdf::run(a),
        Bench::Vo(a) => vo::run(a),
    }
}
