//! `omnislam eval depth`: depth-map accuracy against the dataset's ground
//! truth, printed as JSON.
//!
//! For every frame with both a prediction `PRED/NNNNN.tiff` (inverse-depth
//! index) and ground truth `DATA/omnidepth_gt_640/NNNNN.tiff` (inverse
//! depth, 1/m): the paper's error `E = 100/N · |n − n*|` over valid GT rays
//! (finite, ≥ 0; 0 = sky, index 0), its mean, RMS and the shares of rays
//! with E > 1, 3, 5 %. The hypotheses come from `PRED/depth.json` (written
//! by `omnislam depth`), else from `--ndepth` and the config's min depth.

use crate::dataset::Dataset;
use crate::depth::eval::MetricsAccumulator;
use crate::depth::output::{read_index, DepthMeta};
use anyhow::Context;
use clap::Args;
use omnislam_core::sweep::InverseDepthHypotheses;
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

/// Runs `omnislam eval depth`: prints [`evaluate`]'s JSON.
pub fn run(args: &EvalDepthArgs) -> anyhow::Result<()> {
    println!("{}", serde_json::to_string_pretty(&evaluate(args)?)?);
    Ok(())
}

/// The metrics `omnislam eval depth` prints, as JSON (`metrics` holds the
/// mean E, RMS and shares of rays over all frames).
pub fn evaluate(args: &EvalDepthArgs) -> anyhow::Result<serde_json::Value> {
    let ds = Dataset::open(&args.data)
        .with_context(|| format!("opening the dataset {}", args.data.display()))?;
    if !args.pred.is_dir() {
        anyhow::bail!("--pred {}: no such folder", args.pred.display());
    }
    let meta = DepthMeta::read(&args.pred)?;
    if let Some(m) = &meta {
        // Checks the listed maps are there, warns about unlisted ones.
        m.listed_index_paths(&args.pred, "evaluated")?;
    }
    // With a description, only the frames it lists are predictions.
    let listed = meta.as_ref().map(|m| &m.frames);
    let hyps = match &meta {
        Some(m) => m.hypotheses(),
        None => {
            let min_depth = args.min_depth.unwrap_or(ds.config.min_depth);
            if args.ndepth < 2 || !(min_depth > 0.0 && min_depth.is_finite()) {
                anyhow::bail!("--ndepth must be >= 2 and --min-depth positive");
            }
            InverseDepthHypotheses::from_min_depth(args.ndepth, min_depth)
        }
    };
    let mut all = MetricsAccumulator::new(hyps.count);
    let mut frames = Vec::new();
    let (mut no_pred, mut no_gt) = (0usize, 0usize);
    for (i, &number) in ds.frames.iter().enumerate() {
        // A frame without ground truth counts as such, predicted or not.
        let Some(gt) = ds.load_gt_inverse_depth(i)? else {
            no_gt += 1;
            continue;
        };
        let pred = match &listed {
            Some(l) if !l.contains(&number) => None,
            _ => read_index(&args.pred, number)?,
        };
        let Some(pred) = pred else {
            no_pred += 1;
            continue;
        };
        if (pred.width, pred.height) != (gt.width, gt.height) {
            anyhow::bail!(
                "frame {number}: prediction is {}x{} but ground truth {}x{}",
                pred.width,
                pred.height,
                gt.width,
                gt.height
            );
        }
        let mut one = MetricsAccumulator::new(hyps.count);
        one.add(&pred.data, &gt.data, &hyps)
            .with_context(|| format!("frame {number}"))?;
        all.add(&pred.data, &gt.data, &hyps)
            .with_context(|| format!("frame {number}"))?;
        if args.per_frame {
            frames.push(serde_json::json!({ "frame": number, "metrics": one.metrics() }));
        }
    }
    let m = all.metrics();
    if m.frames == 0 {
        anyhow::bail!(
            "no frame has both a prediction in {} and ground truth in {} ({} without prediction, {} without ground truth)",
            args.pred.display(),
            args.data.display(),
            no_pred,
            no_gt
        );
    }
    let mut out = serde_json::json!({
        "data": args.data.display().to_string(),
        "pred": args.pred.display().to_string(),
        "ndepth": hyps.count,
        "min_depth_m": 1.0 / hyps.inv_max,
        "error": "E = 100/N * |n - n*| (percent of the index range), over valid ground-truth rays",
        "frames_without_prediction": no_pred,
        "frames_without_ground_truth": no_gt,
        "metrics": m,
    });
    if args.per_frame {
        out["per_frame"] = serde_json::Value::Array(frames);
    }
    Ok(out)
}
