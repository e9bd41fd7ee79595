//! The odometry on the host: datasets in, trajectories out.
//!
//! [`run_vo`] runs the core's [`omnislam_core::vo::odometry::Odometry`] over
//! a dataset with depth maps from a [`DepthSource`] and writes
//! `trajectory.tum`, `keyframes.tum` and `vo.json`; the CLI `omnislam vo`
//! parses, calls it and prints.

mod cameras;
mod depth_source;
mod run;

pub use cameras::{hybrid_for, HybridFrames, RigTables, RigViews};
pub use depth_source::{DepthReader, DepthSource, FrameDepth};
pub use run::{run_vo, FrameRecord, RigOdometry, StageTimes, VoJob, VoSummary};
