//! Local bundle adjustment over a sliding window of keyframes of the rig
//! and the landmarks they observe.
//!
//! Variables: the poses `T_world_rig` of the free keyframes (6 dof each,
//! perturbed on the right, `T ← T·exp(δ)`, `δ = [υ; ω]`) and the positions
//! of the free landmarks in the world (3 dof, plain xyz). Fixed keyframes
//! (at least one: the oldest of the window fixes the gauge, since the
//! rig's known extrinsics make it metric) still constrain the landmarks
//! they observe. Observations are bearings of one camera of the rig; the
//! rig's extrinsics `T_rig_cam` are known and fixed. The residual is
//! [`crate::vo::bearing_residual`] (tangent plane, `|r| = sin` of the
//! angle) under a Huber kernel.
//!
//! The solver is Levenberg–Marquardt on the normal equations with the
//! landmarks' 3 × 3 blocks eliminated by the Schur complement: the reduced
//! camera system (`6·K_free` square, dense)
//! is solved by a slice-based LDLᵀ ([`ldlt_factor`], [`ldlt_solve`]), the
//! landmark steps follow by back-substitution. Everything lives in the
//! caller's slices ([`scratch_len`]): nothing large on the stack. Entry
//! point: [`local_bundle_adjustment`]; the design, its figures and how they
//! were measured are in `docs/vo-local-ba.md`.
//!
//! Why xyz landmarks rather than anchored inverse depth: every residual
//! then touches exactly one pose and one landmark, so the reduced system
//! has the plain block structure above (an anchored parameterisation ties
//! each landmark to its anchor keyframe too, which doubles the pose blocks
//! a landmark touches); the window spans metres of baseline with a 1.2 m
//! rig and landmarks within tens of metres, where xyz is well conditioned,
//! and the few that are not (no parallax) are left fixed by rule instead.
//!
//! Rule for landmarks that stay fixed: a landmark moves only if the caller
//! did not fix it, it has at least
//! [`LocalBaOptions::min_landmark_observations`] active observations, and
//! some ray to it (from an observing camera's centre, at the initial
//! estimate) is at least [`LocalBaOptions::min_parallax`] from the ray of
//! its first observation. Its observations still constrain the poses.

mod dense_ldlt;
mod extrinsics;
mod pose_reals;
mod problem;
mod residual;
mod schur;
mod solver;
mod workspace;

#[cfg(test)]
mod test_scene;
#[cfg(test)]
mod tests;

pub use dense_ldlt::{ldlt_factor, ldlt_solve, DenseLdltError};
pub use extrinsics::{
    extrinsics_scratch_len, refine_extrinsics, ExtrinsicsError, ExtrinsicsRefinement,
    ExtrinsicsReport, ExtrinsicsWindow, MAX_CAMERAS, MAX_FREE_KEYFRAMES,
};
pub use problem::{
    scratch_len, BaKeyframe, BaLandmark, BaObservation, LocalBaError, LocalBaOptions,
    LocalBaProblem, LocalBaReport, ScratchLen, Termination,
};
pub use solver::local_bundle_adjustment;
