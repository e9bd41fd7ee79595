//! Dense mapping on the host: the TSDF map over `Vec`s ([`fusion`]), the
//! same integrated on a Vulkan device ([`gpu`]), its incremental meshing
//! ([`incremental`]), PLY
//! meshes ([`ply`]), map evaluation ([`eval`]), the dataset glue of
//! `omnislam map` ([`dataset`]), and the jobs: fusion over a dataset
//! ([`job`]) and a mesh file against ground truth ([`mesh_eval`]). Its test
//! worlds are the simulator's ([`crate::sim::scenes::analytic`]).
#![allow(non_snake_case)] // frame-annotated names such as `T_world_rig`

pub mod backend;
pub mod dataset;
pub mod eval;
pub mod fusion;
pub mod gpu;
#[cfg(test)]
mod gpu_tests;
pub mod incremental;
pub mod job;
pub mod mesh_eval;
pub mod ply;
#[cfg(test)]
mod tests;

pub use backend::{Fusion, MapBackend};
pub use eval::{evaluate_map, MapEvaluation, ThresholdScore};
pub use fusion::{HostTsdf, Strategy, BLOCK_SIDE};
pub use gpu::{VulkanFrameTimes, VulkanTsdf};
pub use incremental::{IncrementalMesher, IncrementalStats};
pub use job::{fuse_dataset, MapParams, MapReport};
pub use mesh_eval::{evaluate_mesh_files, DEFAULT_THRESHOLDS};
pub use ply::{read_ply, write_ply, Mesh, PlyError};
