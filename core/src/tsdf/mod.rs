//! TSDF fusion of omnidirectional depth (after Voxblox, as OmniSLAM uses it).
//!
//! * [`voxel`] — the voxel `{distance, weight, observations}`.
//! * [`block`] — blocks of `S³` voxels (`S` = 8 or 16) and index arithmetic.
//! * [`block_store`] — blocks in a caller slice, hashed by block index,
//!   typed [`TsdfError::StoreFull`] when full.
//! * [`config`], [`weight`] — integration parameters and the linear drop-off.
//! * [`frame`] — the input: an equirectangular inverse-depth (index) map and
//!   its precomputed rays.
//! * [`integrator`] — ray casting (and voxel projection) with carving;
//!   strategies [`SimpleIntegrator`] (the reference), [`MergedIntegrator`]
//!   (the paper's baseline) and [`HybridIntegrator`] (the fastest: free
//!   space carved lazily per block octant) and [`ProjectiveIntegrator`]
//!   (every voxel of the frame's blocks projected into its pixels: the CPU
//!   twin of the Vulkan integration) behind [`Integrator`], named by
//!   [`Strategy`].
//! * [`mesh`] — marching cubes with welded vertices into caller buffers.
//!
//! Frames: the map lives in the world frame; a depth map is in the rig frame
//! and comes with `T_world_rig`. Lengths in metres. Voxel `g` (integer
//! triple) is the cube `[g·v, (g+1)·v)`; its value sits at its centre.
//! Everything is `f32` inside for speed; the pose comes in as `f64`.

pub mod block;
pub mod block_store;
pub mod config;
pub mod error;
pub mod frame;
mod hash;
pub mod integrator;
pub mod mesh;
pub mod voxel;
pub mod weight;

pub use block::{Block, BlockIndex, FreeSpace, GlobalVoxelIndex};
pub use block_store::{BlockStore, StoreState, TableSlot};
pub use config::{FullPolicy, IntegratorConfig, Weighting, MIN_INCIDENCE_COS};
pub use error::TsdfError;
pub use frame::{DepthEncoding, DepthFrame, RayTable};
pub use integrator::{
    for_each_frame_block, update_block, HybridIntegrator, IntegrationStats, Integrator, MergeSlot,
    MergedIntegrator, ProjectiveFrame, ProjectiveIntegrator, ProjectivePixel, SimpleIntegrator,
    Strategy, StrategyScratch, FAST_STOP_AFTER,
};
pub use mesh::{
    extract_mesh, mesh_block, CellTriangle, EdgeVertex, MeshAssembler, MeshBuffers, MeshConfig,
    MeshCounts, MeshVertex, WeldSlot,
};
pub use voxel::Voxel;

/// Block side used by omnislam's host tools: 8 voxels (1.2 m at 0.15 m).
pub const DEFAULT_BLOCK_SIDE: usize = 8;
