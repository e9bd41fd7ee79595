//! Visual odometry of the rig (ROVO+): features on hybrid-projection images,
//! tracking, inter-view matching guided by depth, multi-view P3P RANSAC,
//! pose-only and local bundle adjustment.
//!
//! Everything here is `no_std` and allocation-free: capacities are const
//! generics, image buffers and scratch memory belong to the caller, and the
//! random generator of RANSAC is the caller's (seeded), so a run is
//! deterministic.
//!
//! Geometry never sees pixels: every feature carries its unit **bearing** in
//! its camera's frame (x right, y down, z forward), and poses are `Se3`
//! transforms named by their frames (`T_world_rig`, `T_rig_cam`).

mod bearing_residual;
mod correspondence;
pub mod local_ba;

pub use bearing_residual::{bearing_residual, tangent_basis};
pub use correspondence::{angular_error, Correspondence};
