//! The geometric check of a loop candidate: multi-view P3P RANSAC between
//! the query keyframe's bearings and the candidate keyframe's 3D points,
//! tried for each circular shift of the camera order.
//!
//! A rig of `N` cameras around a vertical axis that revisits a place facing
//! another way sees in its camera `c` what the candidate saw in camera
//! `(c + s) mod N` for some shift `s` (the rig turns, it does not flip: the
//! order stays circular). Descriptors of query camera `c` are therefore
//! matched only against candidate camera `(c + s) mod N`, for each `s`;
//! each shift's matches give correspondences (query camera, bearing,
//! candidate point in the candidate's rig frame) from which
//! [`ransac_rig_pose`](crate::vo::ransac_rig_pose) and
//! [`refine_rig_pose`](crate::vo::refine_rig_pose) find the query rig's pose
//! in the candidate's rig frame, `T_cand_query`. The best shift is accepted
//! when it has enough inliers spread over enough cameras.

mod check;
#[cfg(test)]
mod tests;

pub use check::{
    check_loop, CandidateFeature, GeometricCheckError, GeometricCheckParams, LoopMatch,
    QueryFeature, ShiftOutcome,
};
