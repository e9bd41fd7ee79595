//! `omnislam eval`: measure estimates against ground truth, print JSON.

use clap::{Args, Subcommand};

pub mod depth;
pub mod map;
pub mod traj;

/// Arguments of `omnislam eval`.
#[derive(Debug, Args)]
pub struct EvalArgs {
    #[command(subcommand)]
    what: Eval,
}

#[derive(Debug, Subcommand)]
enum Eval {
    /// Depth maps against the dataset's ground-truth inverse depth.
    Depth(depth::EvalDepthArgs),
    /// A mesh against a ground-truth mesh or surface sample.
    Map(map::EvalMapArgs),
    /// A trajectory against a ground-truth trajectory (TUM files).
    Traj(traj::EvalTrajArgs),
}

/// Runs `omnislam eval`.
pub fn run(args: &EvalArgs) -> anyhow::Result<()> {
    match &args.what {
        Eval::Depth(a) => depth::run(a),
        Eval::Map(a) => map::run(a),
        Eval::Traj(a) => traj::run(a),
    }
}
