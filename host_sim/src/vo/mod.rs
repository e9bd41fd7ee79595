//! The odometry on the host: datasets in, trajectories out.
//!
//! [`run_vo`] runs the core's [`omnislam_core::vo::odometry::Odometry`] over
//! a dataset with depth maps from a [`DepthSource`] and writes
//! `trajectory.tum`, `keyframes.tum` and `vo.json`; the CLI `omnislam vo`
//! parses, calls it and prints.

mod cameras;
mod depth_source;
mod run;
mod setup;
pub mod track_truth;

pub use cameras::{hybrid_for, HybridFrames, RigTables, RigViews};
pub use depth_source::{DepthReader, DepthSource, FrameDepth};
pub use run::{run_vo, write_refined_rig, FrameRecord, StageTimes, VoJob, VoSummary};
pub use setup::{
    build_odometry, host_micros, odometry_params, on_odometry_thread, orb_scratch_bytes,
    start_pose, OdometryBuffers, RigOdometry, Trajectories, CAMS, LEVELS, MAX_KF_OBSERVATIONS,
    MAX_LANDMARKS, MAX_TRACKS, WINDOW,
};
