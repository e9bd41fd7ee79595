//! Loop closing of `omnislam run`: keyframes captured from the odometry,
//! loops detected among them (rig-level bag-of-words query, temporal
//! consistency, the circular-shift geometric check), the pose graph over
//! the keyframes, every frame set corrected through its keyframe, and the
//! global map rebuilt from the corrected poses (the paper's
//! post-processing).
//!
//! * [`keyframe`] — what a keyframe keeps for loop closing;
//! * [`detect`] — the loop detector over the captured keyframes;
//! * [`close`] — the pose graph and the corrected trajectory;
//! * [`output`] — the run's loop closer ([`LoopCloser`]) and its files
//!   `trajectory_closed.tum`, `loops.json`, `mesh_closed.ply`.
//!
//! The detector runs over the keyframes in order, each query seeing only
//! the keyframes before it (as an online detector would); it runs after the
//! odometry so the run's timing is the odometry's. Figures and commands in
//! `docs/loop-closure.md`.

pub mod close;
pub mod detect;
pub mod keyframe;
pub mod output;

#[cfg(test)]
mod tests;

pub use close::{close_trajectory, ClosedTrajectory, GraphParams};
pub use detect::{detect_loops, DetectParams, Detection, LoopEdge};
pub use keyframe::LoopKeyframe;
pub use output::{
    add_closed_metrics, LoopCloser, LoopClosingSummary, LoopLine, RunEnd, LOOP_CLOSING_FILES,
};
