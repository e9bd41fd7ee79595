//! A folder of depth maps measured against a dataset's ground truth: the
//! job of `omnislam eval depth`.
//!
//! For every frame with both a prediction `PRED/NNNNN.tiff` (inverse-depth
//! index) and ground truth `DATA/omnidepth_gt_640/NNNNN.tiff` (inverse
//! depth, 1/m): the paper's error `E = 100/N · |n − n*|` over valid GT rays
//! ([`super::eval`]). The hypotheses come from `PRED/depth.json`, else from
//! [`DepthEvalParams`].

use super::eval::{DepthMetrics, MetricsAccumulator};
use crate::dataset::Dataset;
use crate::io::depth_output::{read_index, DepthMeta};
use anyhow::Context;
use omnislam_core::sweep::InverseDepthHypotheses;
use std::path::Path;

/// How predictions without a `depth.json` are decoded, and what is listed.
#[derive(Clone, Debug, PartialEq)]
pub struct DepthEvalParams {
    /// Hypotheses of the predictions when `PRED/depth.json` is missing;
    /// default 192.
    pub ndepth: usize,
    /// Closest sweep depth (metres) when `PRED/depth.json` is missing;
    /// default `None`: the config's `omnimvs_sweep_min_depth`.
    pub min_depth: Option<f64>,
    /// Also list every frame's metrics; default off.
    pub per_frame: bool,
}

impl Default for DepthEvalParams {
    fn default() -> Self {
        Self {
            ndepth: 192,
            min_depth: None,
            per_frame: false,
        }
    }
}

/// One frame's metrics.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct FrameMetrics {
    /// The frame number.
    pub frame: u64,
    /// Its metrics.
    pub metrics: DepthMetrics,
}

/// What [`evaluate_dataset`] measured (`omnislam eval depth` prints it as
/// JSON).
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct DepthEvaluation {
    /// The dataset, as given.
    pub data: String,
    /// The predictions' folder, as given.
    pub pred: String,
    /// Hypotheses the predictions were decoded with.
    pub ndepth: usize,
    /// Their closest depth, metres.
    pub min_depth_m: f64,
    /// What the error is.
    pub error: &'static str,
    /// Frames with ground truth but no prediction.
    pub frames_without_prediction: usize,
    /// Frames without ground truth.
    pub frames_without_ground_truth: usize,
    /// Mean E, RMS and the shares of rays over all frames.
    pub metrics: DepthMetrics,
    /// Every frame's metrics, with [`DepthEvalParams::per_frame`].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub per_frame: Option<Vec<FrameMetrics>>,
}

/// Measures the index maps in `pred` against the ground truth of the
/// dataset `data`; an error when no frame has both.
pub fn evaluate_dataset(
    data: &Path,
    pred: &Path,
    params: &DepthEvalParams,
) -> anyhow::Result<DepthEvaluation> {
    let ds =
        Dataset::open(data).with_context(|| format!("opening the dataset {}", data.display()))?;
    if !pred.is_dir() {
        anyhow::bail!("--pred {}: no such folder", pred.display());
    }
    let meta = DepthMeta::read(pred)?;
    if let Some(m) = &meta {
        // Checks the listed maps are there, warns about unlisted ones.
        m.listed_index_paths(pred, "evaluated")?;
    }
    // With a description, only the frames it lists are predictions.
    let listed = meta.as_ref().map(|m| &m.frames);
    let hyps = match &meta {
        Some(m) => m.hypotheses(),
        None => {
            let min_depth = params.min_depth.unwrap_or(ds.config.min_depth);
            if params.ndepth < 2 || !(min_depth > 0.0 && min_depth.is_finite()) {
                anyhow::bail!("--ndepth must be >= 2 and --min-depth positive");
            }
            InverseDepthHypotheses::from_min_depth(params.ndepth, min_depth)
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
        let map = match &listed {
            Some(l) if !l.contains(&number) => None,
            _ => read_index(pred, number)?,
        };
        let Some(map) = map else {
            no_pred += 1;
            continue;
        };
        if (map.width, map.height) != (gt.width, gt.height) {
            anyhow::bail!(
                "frame {number}: prediction is {}x{} but ground truth {}x{}",
                map.width,
                map.height,
                gt.width,
                gt.height
            );
        }
        let mut one = MetricsAccumulator::new(hyps.count);
        one.add(&map.data, &gt.data, &hyps)
            .with_context(|| format!("frame {number}"))?;
        all.add(&map.data, &gt.data, &hyps)
            .with_context(|| format!("frame {number}"))?;
        if params.per_frame {
            frames.push(FrameMetrics {
                frame: number,
                metrics: one.metrics(),
            });
        }
    }
    let m = all.metrics();
    if m.frames == 0 {
        anyhow::bail!(
            "no frame has both a prediction in {} and ground truth in {} ({} without prediction, {} without ground truth)",
            pred.display(),
            data.display(),
            no_pred,
            no_gt
        );
    }
    Ok(DepthEvaluation {
        data: data.display().to_string(),
        pred: pred.display().to_string(),
        ndepth: hyps.count,
        min_depth_m: 1.0 / hyps.inv_max,
        error: "E = 100/N * |n - n*| (percent of the index range), over valid ground-truth rays",
        frames_without_prediction: no_pred,
        frames_without_ground_truth: no_gt,
        metrics: m,
        per_frame: params.per_frame.then_some(frames),
    })
}
