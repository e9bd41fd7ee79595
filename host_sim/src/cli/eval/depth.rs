//! `omnislam eval depth`: depth-map accuracy against the dataset's ground
//! truth, printed as JSON.
//!
//! For every frame with both a prediction `PRED/NNNNN.tiff` (inverse-depth
//! index) and ground truth `DATA/omnidepth_gt_640/NNNNN.tiff` (inverse
//! depth, 1/m): the paper's error `E = 100/N · |n − n*|` over valid GT rays
//! (finite, ≥ 0; 0 = sky, index 0), its mean, RMS and the shares of rays
//! with E > 1, 3, 5 %. The hypotheses come from `PRED/depth.json` (written
//! by `omnislam depth`), else from `--ndepth` and the config's min depth:
//! the job [`evaluate_dataset`] with its options parsed.

use crate::depth::dataset_eval::{evaluate_dataset, DepthEvalParams};
use clap::Args;
use std::path::PathBuf;

/// Arguments of `omnislam eval depth`.
#[derive(Debug, Args)]
pub struct EvalDepthArgs {
    /// Dataset folder with ground truth (`omnidepth_gt_640/`).
    #[arg(long)]
    pub data: PathBuf,
    /// Folder of predicted index maps (`NNNNN.tiff`, from `omnislam depth`).
    #[arg(long)]
    pub pred: PathBuf,
    /// Hypotheses of the predictions when `PRED/depth.json` is missing.
    #[arg(long, default_value_t = 192)]
    pub ndepth: usize,
    /// Closest sweep depth (metres) when `PRED/depth.json` is missing
    /// (default: the config's `omnimvs_sweep_min_depth`).
    #[arg(long)]
    pub min_depth: Option<f64>,
    /// Also list every frame's metrics.
    #[arg(long)]
    pub per_frame: bool,
}

/// Runs `omnislam eval depth`: prints [`evaluate_dataset`]'s result as JSON.
pub fn run(args: &EvalDepthArgs) -> anyhow::Result<()> {
    let params = DepthEvalParams {
        ndepth: args.ndepth,
        min_depth: args.min_depth,
        per_frame: args.per_frame,
    };
    let evaluation = evaluate_dataset(&args.data, &args.pred, &params)?;
    println!(
        "{}",
        serde_json::to_string_pretty(&serde_json::to_value(evaluation)?)?
    );
    Ok(())
}
