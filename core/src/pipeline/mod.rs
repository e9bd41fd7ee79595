//! The system of one run: odometry, depth and the TSDF map tied together
//! frame set by frame set (the paper's flowchart).
//!
//! [`Pipeline::process`] takes a frame set, runs the odometry on it, asks a
//! [`DepthEstimator`] for a 360° depth map on the frame sets the
//! [`DepthSchedule`] picks, gives that map to the odometry where the frame
//! set becomes a keyframe (ROVO+: landmarks from depth instead of
//! triangulation, depth-guided inter-view matching) and hands every map of
//! a tracked frame set to a [`MapIntegrator`] at the estimated pose. Its
//! [`PipelineStatus`] (pose, tracking state, keyframes, map statistics,
//! time per stage) can be read at any time.
//!
//! The estimator and the integrator are traits so that each may run where
//! it runs best: on the host the depth is computed on the GPU (or a CPU
//! pool) beside the odometry and the TSDF integrated on a thread of its own,
//! on the board a synchronous implementation computes in place. The depth
//! is requested before the tracking when the schedule knows in advance
//! (every K-th frame set, or a keyframe the odometry's motion foretells)
//! and right after it otherwise (an unforeseen keyframe), and
//! waited for only where the odometry needs it, after the keyframe's ORB
//! features: an asynchronous estimator works beside everything before that.

mod depth;
mod map;
#[allow(clippy::module_inception)]
mod pipeline;
mod schedule;
mod status;

pub use depth::{DepthEstimator, DepthMapRef};
pub use map::{MapIntegrator, MapStats};
pub use pipeline::{FrameOutcome, Pipeline, PipelineError};
pub use schedule::DepthSchedule;
pub use status::{PipelineMicros, PipelineStatus};

#[cfg(test)]
mod tests;
