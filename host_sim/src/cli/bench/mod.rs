//! `omnislam bench`: timings of the main stages on this machine. Benchmarks
//! print figures; they never pass or fail.

use super::progress::Bar;
use crate::sim::{simulate, SceneKind, SimParams};
use anyhow::Context;
use clap::{Args, Subcommand};
use std::path::PathBuf;

mod depth;
mod run;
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
    /// The system (`omnislam run`): frame sets per second and per stage,
    /// with the depth beside the odometry and in front of it.
    Run(run::BenchRunArgs),
}

/// Runs `omnislam bench`.
pub fn run(args: &BenchArgs) -> anyhow::Result<()> {
    match &args.what {
        Bench::Sim(a) => sim::run(a),
        Bench::Depth(a) => depth::run(a),
        Bench::Tsdf(a) => tsdf::run(a),
        Bench::Vo(a) => vo::run(a),
        Bench::Run(a) => run::run(a),
    }
}

/// The benchmark's sequence: `data` where given, else `frames` frame sets
/// of the urban scene simulated into a fresh temporary folder; returns the
/// sequence and the temporary folder (to remove after the benchmark).
fn sequence(
    bench: &str,
    data: Option<&PathBuf>,
    frames: usize,
) -> anyhow::Result<(PathBuf, PathBuf)> {
    let scratch =
        std::env::temp_dir().join(format!("omnislam-bench-{bench}-{}", std::process::id()));
    let data = match data {
        Some(d) => d.clone(),
        None => {
            let data = scratch.join("data");
            let bar = Bar::new("simulating {bar:30} {pos}/{len} frame sets").cleared();
            simulate(&SimParams::new(SceneKind::Urban, frames), &data, &bar)
                .context("simulating the benchmark sequence")?;
            data
        }
    };
    Ok((data, scratch))
}
