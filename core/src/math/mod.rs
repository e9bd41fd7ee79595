//! Rigid-body math and small fixed-size solvers.
//!
//! The primary pose representation is [`Se3`]: a unit quaternion and a
//! translation, in `f64`. Names carry their frames: `T_world_rig: Se3` maps
//! rig coordinates to world coordinates (`p_world = T_world_rig * p_rig`).
//! Tangent vectors of SE(3) are ordered `[υ; ω]`: translation part first,
//! rotation (axis-angle, radians) second, as in Sophus; see [`Se3::exp`].

mod floor;
mod ldlt;
mod least_squares;
mod rng;
mod se3;
mod so3;
mod splitmix64;

pub use floor::floor_f32;
pub use ldlt::{solve_ldlt, Ldlt};
pub use least_squares::{NormalEquations, SolverError};
pub use rng::Rng;
pub use se3::Se3;
pub use so3::{hat, So3};
pub use splitmix64::SplitMix64;

pub use nalgebra::{Matrix2x3, Matrix3, Matrix6, SMatrix, SVector, Vector2, Vector3, Vector6};
