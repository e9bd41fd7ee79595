//! Dense mapping on the host: the TSDF map over `Vec`s ([`fusion`]), PLY
//! meshes ([`ply`]), map evaluation ([`eval`]), analytic test worlds
//! ([`scene`]) and the dataset glue of `omnislam map` ([`dataset`]).
#![allow(non_snake_case)] // frame-annotated names such as `T_world_rig`

pub mod dataset;
pub mod eval;
pub mod fusion;
pub mod ply;
pub mod scene;
#[cfg(test)]
mod tests;

pub use eval::{evaluate_map, MapEvaluation, ThresholdScore};
pub use fusion::{HostTsdf, Strategy, BLOCK_SIDE};
pub use ply::{read_ply, write_ply, Mesh, PlyError};
pub use scene::{Scene, Shape};
