//! # omnislam-sim
//!
//! The host side of omnislam: calibration and dataset I/O in the public
//! OmniMVS layout (plus OCamCalib and Kalibr files), the built-in default
//! rig, and the `omnislam` command-line tool. Later: the synthetic world
//! renderer with ground truth, evaluation and reports.

pub mod calib;
pub mod cli;
pub mod dataset;
pub mod depth;
pub mod io;
pub mod map;
pub mod samples;
pub mod sim;
