//! Spherical-sweep geometry shared by depth estimation, the simulator's
//! ground truth and TSDF fusion: the equirectangular ray grid and the
//! inverse-depth hypotheses (exactly as `DESIGN.md` defines them).

mod equirect;
mod hypotheses;

pub use equirect::EquirectGrid;
pub use hypotheses::InverseDepthHypotheses;
