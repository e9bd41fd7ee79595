//! The pose graph over the keyframes and the trajectory corrected through
//! it.

use super::LoopEdge;
use anyhow::Context;
use omnislam_core::loop_closure::pose_graph::{
    correct_frames, isotropic_information, optimise_pose_graph, scratch_len, EdgeKind,
    PoseGraphEdge, PoseGraphNode, PoseGraphOptions,
};
use omnislam_core::math::Se3;
use serde::Serialize;

/// Information of the graph's edges.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct GraphParams {
    /// Odometry edge translation σ: this much (m) …
    pub odometry_sigma_m: f64,
    /// … plus this fraction of the distance between the two keyframes.
    pub odometry_sigma_per_m: f64,
    /// Odometry edge rotation σ: this much (rad) …
    pub odometry_sigma_rad: f64,
    /// … plus this much per metre between the two keyframes (rad/m).
    pub odometry_sigma_rad_per_m: f64,
    /// Loop edge translation σ: this much (m) …
    pub loop_sigma_m: f64,
    /// … plus this fraction of the loop's length (the distance between the
    /// two rigs: the check's landmarks, triangulated from the candidate,
    /// are seen from farther away and at a wider angle).
    pub loop_sigma_per_m: f64,
    /// Loop edge rotation σ (rad).
    pub loop_sigma_rad: f64,
}

impl Default for GraphParams {
    /// Odometry 2 cm + 5 % of the step, 0.002 rad + 0.002 rad/m; loops
    /// 5 cm + 2 % of their length and 0.005 rad. The odometry's rotation
    /// drifts less than its translation (on the simulator's routes
    /// 0.008°/m against 0.4 % of the path, much of it a scale error of
    /// 0.1–0.3 %), so a loop's correction should go more into the path's
    /// length than into its turns (3 % and 0.003 rad/m before; stiffer
    /// rotations still, 0.001 rad/m, measured a little better on the
    /// simulator's routes but no longer close a toy circle drifting 23°:
    /// `docs/loop-closure.md`).
    fn default() -> Self {
        Self {
            odometry_sigma_m: 0.02,
            odometry_sigma_per_m: 0.05,
            odometry_sigma_rad: 0.002,
            odometry_sigma_rad_per_m: 0.002,
            loop_sigma_m: 0.05,
            loop_sigma_per_m: 0.02,
            loop_sigma_rad: 0.005,
        }
    }
}

/// The corrected trajectory and how the graph went.
#[derive(Clone, Debug, Serialize)]
pub struct ClosedTrajectory {
    /// Corrected keyframe poses (rig → world), in keyframe order.
    #[serde(skip)]
    pub keyframes: Vec<Se3>,
    /// Corrected frame-set poses, in frame order.
    #[serde(skip)]
    pub frames: Vec<Se3>,
    /// Loop edges in the graph.
    pub loop_edges: usize,
    /// Robust cost at the start and the end.
    pub initial_cost: f64,
    /// Robust cost at the end.
    pub final_cost: f64,
    /// Linear solves.
    pub iterations: usize,
    /// Whether it converged.
    pub converged: bool,
    /// Largest keyframe translation correction (m).
    pub max_correction_m: f64,
}

/// Optimises the pose graph of the keyframe poses `T_world_kf` (odometry
/// edges between consecutive ones, `loops` as loop edges, the first fixed)
/// and moves every frame `frames[i]` with its keyframe
/// `frame_keyframe[i]`.
pub fn close_trajectory(
    T_world_kf: &[Se3],
    loops: &[LoopEdge],
    frames: &[Se3],
    frame_keyframe: &[usize],
    params: &GraphParams,
) -> anyhow::Result<ClosedTrajectory> {
    anyhow::ensure!(!T_world_kf.is_empty(), "no keyframes");
    let mut nodes: Vec<PoseGraphNode> = T_world_kf
        .iter()
        .enumerate()
        .map(|(k, &T_world_kf)| PoseGraphNode {
            T_world_kf,
            fixed: k == 0,
        })
        .collect();
    let mut edges = Vec::with_capacity(T_world_kf.len() + loops.len());
    for k in 1..T_world_kf.len() {
        let T_a_b = T_world_kf[k - 1].inverse().compose(&T_world_kf[k]);
        let d = T_a_b.translation.norm();
        edges.push(PoseGraphEdge {
            kind: EdgeKind::Odometry,
            a: k - 1,
            b: k,
            T_a_b,
            information: isotropic_information(
                params.odometry_sigma_m + params.odometry_sigma_per_m * d,
                params.odometry_sigma_rad + params.odometry_sigma_rad_per_m * d,
            ),
        });
    }
    for l in loops {
        edges.push(PoseGraphEdge {
            kind: EdgeKind::Loop,
            a: l.candidate,
            b: l.query,
            T_a_b: l.T_cand_query,
            information: isotropic_information(
                params.loop_sigma_m + params.loop_sigma_per_m * l.T_cand_query.translation.norm(),
                params.loop_sigma_rad,
            ),
        });
    }
    let need = scratch_len(&nodes, &edges).map_err(|e| anyhow::anyhow!("pose graph: {e:?}"))?;
    let (mut reals, mut indices) = (vec![0.0; need.reals], vec![0usize; need.indices]);
    let report = optimise_pose_graph(
        &mut nodes,
        &edges,
        &PoseGraphOptions::default(),
        &mut reals,
        &mut indices,
    )
    .map_err(|e| anyhow::anyhow!("pose graph: {e:?}"))?;
    let corrected: Vec<Se3> = nodes.iter().map(|n| n.T_world_kf).collect();
    let mut out_frames = frames.to_vec();
    correct_frames(T_world_kf, &corrected, frame_keyframe, &mut out_frames)
        .map_err(|e| anyhow::anyhow!("{e:?}"))
        .context("correcting the frame sets")?;
    let max_correction_m = T_world_kf
        .iter()
        .zip(&corrected)
        .map(|(a, b)| (a.translation - b.translation).norm())
        .fold(0.0, f64::max);
    Ok(ClosedTrajectory {
        keyframes: corrected,
        frames: out_frames,
        loop_edges: loops.len(),
        initial_cost: report.initial_cost,
        final_cost: report.final_cost,
        iterations: report.iterations,
        converged: report.converged(),
        max_correction_m,
    })
}

/// Each frame's keyframe: the last keyframe at or before it (the first
/// keyframe for frames before it). `keyframe_frames` are the keyframes'
/// frame indices, increasing.
pub fn frame_keyframes(frames: usize, keyframe_frames: &[usize]) -> Vec<usize> {
    (0..frames)
        .map(|f| {
            keyframe_frames
                .partition_point(|&k| k <= f)
                .saturating_sub(1)
        })
        .collect()
}
