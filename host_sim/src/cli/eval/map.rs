//! `omnislam eval map`: completeness and accuracy of a mesh against a
//! ground-truth mesh or point set, as the OmniSLAM paper defines them
//! (nearest-vertex distances, thresholds in metres); prints JSON.

use crate::map::{evaluate_map, read_ply};
use anyhow::bail;
use clap::Args;
use std::path::PathBuf;

/// Arguments of `omnislam eval map`.
#[derive(Debug, Args)]
pub struct EvalMapArgs {
    /// The estimated mesh (PLY, e.g. `OUT/mesh.ply`).
    #[arg(long)]
    pub pred: PathBuf,
    /// The ground-truth mesh or point cloud (PLY; only its vertices are used).
    #[arg(long)]
    pub gt: PathBuf,
    /// Comma-separated thresholds, metres.
    #[arg(long, value_delimiter = ',', default_value = "0.05,0.1,0.2")]
    pub thresholds: Vec<f64>,
}

/// Runs `omnislam eval map`.
pub fn run(args: &EvalMapArgs) -> anyhow::Result<()> {
    if args.thresholds.is_empty() {
        bail!("--thresholds needs at least one value");
    }
    if let Some(t) = args
        .thresholds
        .iter()
        .find(|t| !(t.is_finite() && **t > 0.0))
    {
        bail!("--thresholds must be positive metres, got {t}");
    }
    let pred = read_ply(&args.pred)?;
    let gt = read_ply(&args.gt)?;
    if pred.vertices.is_empty() {
        bail!("{}: no vertices", args.pred.display());
    }
    if gt.vertices.is_empty() {
        bail!("{}: no vertices", args.gt.display());
    }
    let e = evaluate_map(&pred.vertices, &gt.vertices, &args.thresholds);
    println!("{}", serde_json::to_string_pretty(&e)?);
    Ok(())
}
