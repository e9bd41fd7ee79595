//! # omnislam-sim
//!
//! The host side of omnislam and the `omnislam` command-line tool:
//!
//! * [`calib`] — rig calibration I/O (OmniMVS `config.yaml`, OCamCalib
//!   `calib_results.txt` + rig file, Kalibr `camchain.yaml`) and the built-in
//!   default rig;
//! * [`dataset`], [`io`] — datasets in the public OmniMVS layout, float32
//!   TIFF maps, TUM trajectories;
//! * [`sim`] — the synthetic world renderer with exact ground truth;
//! * [`depth`] — spherical-sweep depth on the CPU reference or Vulkan, and
//!   its evaluation;
//! * [`map`] — TSDF fusion on the host, PLY meshes, map evaluation;
//! * [`vo`] — the visual odometry over a dataset (trajectory, keyframes);
//! * [`vocab`] — the place-recognition vocabulary: training, the built-in
//!   default, recall on simulated revisits;
//! * [`trajectory`] — trajectory evaluation (ATE after SE(3) alignment, RPE,
//!   start-to-end drift), as the `evo` tool defines them;
//! * [`capture`] — a capture session from the rig's V4L2 cameras into a
//!   dataset;
//! * [`progress`] — how the jobs report how far they are;
//! * [`report`] — the self-contained HTML report of a run;
//! * [`cli`] — one file per subcommand, each parsing its options, calling
//!   the job and printing its result; [`samples`] finds the real samples
//!   for tests.

pub mod calib;
pub mod capture;
pub mod cli;
pub mod dataset;
pub mod depth;
pub mod io;
pub mod loop_closing;
pub mod map;
pub mod progress;
pub mod report;
pub mod run;
pub mod samples;
pub mod sim;
pub mod trajectory;
pub mod vo;
pub mod vocab;
