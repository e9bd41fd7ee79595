//! `metrics.json` of a run on a dataset with ground truth: the depth
//! maps' error, the trajectory's, and the map's completeness and accuracy
//! against the map of ground-truth depth at ground-truth poses (the
//! paper's reference map), fused from the same frame sets as the run's.

use super::RunJob;
use crate::dataset::Dataset;
use crate::depth::dataset_eval::{evaluate_dataset, DepthEvalParams};
use crate::io::TumPose;
use crate::map::job::{integrator_config, mesh_config};
use crate::map::{evaluate_mesh_files, write_ply, HostTsdf};
use crate::progress::Progress;
use crate::trajectory::{evaluate, EvalOptions};
use anyhow::Context;
use omnislam_core::sweep::EquirectGrid;
use omnislam_core::tsdf::DepthEncoding;
use serde_json::{json, Value};
use std::path::Path;

/// `v[path[0]][path[1]]…` as a number, `None` where it is missing or not
/// a number (how the CLI and the report read `metrics.json`).
pub fn number(v: &Value, path: &[&str]) -> Option<f64> {
    path.iter().try_fold(v, |v, k| v.get(k))?.as_f64()
}

/// The reference map's folder inside `OUT`.
pub const REFERENCE_DIR: &str = "map_gt";

/// A metric that could not be computed is recorded with its reason instead
/// of failing the run (a sequence too short for an RPE segment, no depth
/// map with ground truth).
fn or_reason(r: anyhow::Result<Value>) -> Value {
    r.unwrap_or_else(|e| json!({ "error": format!("{e:#}") }))
}

/// Measures the run in `out` (its `depth/`, `mesh.ply` and `trajectory`)
/// against the ground truth of `ds`; `fused` are the indices of the frame
/// sets whose depth was fused. Writes `out/map_gt/mesh.ply` (the reference
/// map) and returns what goes into `metrics.json`.
pub fn evaluate_run(
    job: &RunJob,
    ds: &Dataset,
    gt: &[TumPose],
    trajectory: &[TumPose],
    fused: &[usize],
    progress: &dyn Progress,
) -> anyhow::Result<Value> {
    let out = &job.out;
    progress.message("evaluating against the ground truth");
    let depth = or_reason(
        evaluate_dataset(&job.data, &out.join("depth"), &DepthEvalParams::default())
            .and_then(|d| Ok(serde_json::to_value(d)?)),
    );
    let traj = or_reason(
        evaluate(trajectory, gt, &EvalOptions::default())
            .map_err(anyhow::Error::new)
            .and_then(|t| Ok(serde_json::to_value(t)?)),
    );
    let map = or_reason((|| {
        let reference = out.join(REFERENCE_DIR);
        fuse_reference(job, ds, gt, fused, &reference)?;
        let eval = evaluate_mesh_files(
            &out.join("mesh.ply"),
            &reference.join("mesh.ply"),
            &job.thresholds,
        )?;
        Ok(serde_json::to_value(eval)?)
    })());
    Ok(json!({
        "depth": depth,
        "trajectory": traj,
        "map": map,
        "map_reference": format!(
            "{REFERENCE_DIR}/mesh.ply: the dataset's ground-truth depth at its ground-truth poses, the same {} frame sets, the same TSDF settings",
            fused.len()
        ),
    }))
}

/// Fuses the ground-truth depth of frame sets `fused` at their
/// ground-truth poses into `dir/mesh.ply`.
fn fuse_reference(
    job: &RunJob,
    ds: &Dataset,
    gt: &[TumPose],
    fused: &[usize],
    dir: &Path,
) -> anyhow::Result<()> {
    anyhow::ensure!(!fused.is_empty(), "no depth map was fused");
    let params = job.map_params();
    let cfg = integrator_config(&params)?;
    let mut map: Option<HostTsdf> = None;
    for &i in fused {
        let depth = ds
            .load_gt_inverse_depth(i)?
            .with_context(|| format!("frame set {i} has no ground-truth depth"))?;
        let pose = gt
            .get(i)
            .with_context(|| format!("frame set {i} has no ground-truth pose"))?;
        let grid = EquirectGrid::new(depth.width, depth.height, std::f64::consts::FRAC_PI_4);
        let tsdf = match &mut map {
            Some(m) => m,
            None => map.insert(HostTsdf::new(
                grid,
                cfg,
                params.strategy,
                params.max_blocks,
            )?),
        };
        anyhow::ensure!(
            *tsdf.grid() == grid,
            "frame set {i}: a {}×{} ground-truth map among maps of another size",
            depth.width,
            depth.height
        );
        tsdf.integrate(
            &depth.data,
            DepthEncoding::InverseDepth,
            None,
            &pose.T_world_rig,
        )?;
    }
    let mesh = match &mut map {
        Some(m) => m.mesh(&mesh_config(&params))?,
        None => anyhow::bail!("no depth map was fused"),
    };
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    write_ply(&dir.join("mesh.ply"), &mesh)?;
    Ok(())
}
