//! A mesh file measured against a ground-truth mesh or point set
//! ([`evaluate_map`] on their vertices): the job of `omnislam eval map`.

use super::{evaluate_map, read_ply, MapEvaluation};
use anyhow::bail;
use std::path::Path;

/// The thresholds (metres) a map is measured at unless told otherwise.
pub const DEFAULT_THRESHOLDS: [f64; 3] = [0.05, 0.1, 0.2];

/// Completeness and accuracy of the mesh `pred` against the vertices of
/// `gt` (PLY files; only vertices are used) at each of `thresholds`
/// (positive metres, at least one).
pub fn evaluate_mesh_files(
    pred: &Path,
    gt: &Path,
    thresholds: &[f64],
) -> anyhow::Result<MapEvaluation> {
    if thresholds.is_empty() {
        bail!("--thresholds needs at least one value");
    }
    if let Some(t) = thresholds.iter().find(|t| !(t.is_finite() && **t > 0.0)) {
        bail!("--thresholds must be positive metres, got {t}");
    }
    let pred_mesh = read_ply(pred)?;
    let gt_mesh = read_ply(gt)?;
    if pred_mesh.vertices.is_empty() {
        bail!("{}: no vertices", pred.display());
    }
    if gt_mesh.vertices.is_empty() {
        bail!("{}: no vertices", gt.display());
    }
    Ok(evaluate_map(
        &pred_mesh.vertices,
        &gt_mesh.vertices,
        thresholds,
    ))
}
