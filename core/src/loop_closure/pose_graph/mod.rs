//! The SE(3) pose graph of loop closing: keyframe poses as nodes, relative
//! poses from the odometry and from the loop detector as edges, optimised
//! by robust Levenberg–Marquardt; then every frame corrected through its
//! keyframe.
//!
//! * Nodes: `T_world_kf` ([`PoseGraphNode`]); at least one is fixed (the
//!   gauge, usually the first keyframe).
//! * Edges ([`PoseGraphEdge`]): a measured `T_a_b ≈ T_world_a⁻¹·T_world_b`
//!   with a 6 × 6 information `Ω` on the residual
//!   `r = log(T_a_b⁻¹ · T_world_a⁻¹ · T_world_b)` (`[υ; ω]`, translation
//!   first, as [`crate::math::Se3::log`]). Odometry edges are plain least
//!   squares by default; loop edges get a robust kernel ([`RobustKernel`],
//!   Cauchy by default) so that a false loop does not wreck the graph. A
//!   redescending kernel also lets go of a *correct* loop whose drift is
//!   many of its standard deviations, so the kernel's scale is reached by
//!   graduated non-convexity ([`PoseGraphOptions::graduated_loop_kernel`]):
//!   it starts at the largest initial loop error and halves per stage.
//! * Solver ([`optimise_pose_graph`]): Levenberg–Marquardt with Marquardt's
//!   scaling and Nielsen's damping update, exact analytic Jacobians
//!   (right perturbation `T ← T·exp(δ)`, the exact inverse right Jacobian
//!   of SE(3); derivation in `residual.rs`), the normal equations
//!   factorised by an envelope (profile) Cholesky in the keyframes' natural
//!   order: the odometry chain is a band, and a loop edge between nodes
//!   `i < j` only widens the rows of node `j` (why this and not a dense or
//!   general sparse factorisation: `envelope_cholesky.rs`). The
//!   information of the edges should be honest about the odometry's drift:
//!   it decides whether a loop is believed.
//! * Memory: all in the caller's slices, [`scratch_len`]:
//!   `Σ_k (36·(k − f_k) + 21) + 25·N` reals (`f_k` the lowest free
//!   neighbour of free node `k`, `f_k = k` for a node with none below it)
//!   and `3·N` indices. A pure chain needs 82 reals (656 bytes) and 3
//!   indices per node; a loop edge `(i, j)`, `i < j`, widens the rows of
//!   node `j` by `36·(j − i − 1)` reals (only node `j`'s lowest neighbour
//!   counts).
//!   [`max_scratch_len`] bounds it for any edges. Edges are not copied.
//! * [`correct_frames`]: every frame moved rigidly with its keyframe,
//!   `T_world_kf_new · T_world_kf_old⁻¹ · T_world_frame`.
//!
//! Deterministic: no randomness, a fixed order of every sum. Figures (the
//! synthetic loop's ATE before and after, iterations, memory) and how they
//! were measured: `docs/loop-closure-pose-graph.md`.

mod correct_frames;
mod envelope_cholesky;
mod kernel;
mod problem;
mod residual;
mod solver;

#[cfg(test)]
mod tests;

pub use correct_frames::{correct_frames, FrameCorrectionError};
pub use kernel::RobustKernel;
pub use problem::{
    isotropic_information, max_scratch_len, scratch_len, EdgeKind, PoseGraphEdge, PoseGraphError,
    PoseGraphNode, PoseGraphOptions, PoseGraphReport, ScratchLen, Termination,
};
pub use residual::edge_residual;
pub use solver::{optimise_pose_graph, pose_graph_cost};
