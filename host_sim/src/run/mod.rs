//! The system on the host: `omnislam run` as a library call.
//!
//! [`run_system`] runs the core's [`omnislam_core::pipeline::Pipeline`]
//! over a dataset: the odometry on the calling side, the depth sweep
//! ([`DepthWorker`]) and the TSDF integration ([`MapWorker`]) each on a
//! thread of its own, so that a frame set costs the longest of the three,
//! not their sum; then the mesh, `run.json`, the metrics against the
//! ground truth where there is one, and the report.

mod depth_worker;
mod job;
mod map_worker;
mod metrics;
mod report;
mod system;

pub use depth_worker::{DepthWork, DepthWorker, SweepSetup};
pub use job::{BesideWork, FrameLine, RunJob, RunSummary, StageMs};
pub use map_worker::{MapWork, MapWorker};
pub use metrics::{evaluate_run, number, REFERENCE_DIR};
pub use report::write_run_report;
pub use system::{run_system, RigPipeline, RUN_DIR};
