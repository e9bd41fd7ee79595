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
mod depth_prior;
pub mod hybrid;
pub mod klt;
pub mod local_ba;
pub mod odometry;
pub mod orb;
mod p3p;
mod pose_ba;
mod ransac;
mod triangulate;

pub use bearing_residual::{bearing_residual, tangent_basis};
pub use correspondence::{angular_error, Correspondence};
pub use depth_prior::{
    point_from_rig_depth, DepthMapError, DepthSample, EquirectDepth, MapEncoding, RigDepth,
};
pub use p3p::{p3p, P3pSolutions};
pub use pose_ba::{refine_rig_pose, PoseBaError, PoseBaParams, PoseBaResult, RobustKernel};
pub use ransac::{classify_inliers, ransac_rig_pose, RansacError, RansacParams, RansacPose};
pub use triangulate::{triangulate_midpoint, Triangulated};
