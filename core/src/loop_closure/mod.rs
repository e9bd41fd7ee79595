//! Loop closing: the correction of the odometry's drift when the rig
//! revisits a place.
//!
//! * [`pose_graph`] — the SE(3) pose graph over keyframes (odometry and loop
//!   edges, robust kernel, Levenberg–Marquardt) and the correction of every
//!   frame through its keyframe.

pub mod pose_graph;
