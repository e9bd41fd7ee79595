//! Surface extraction: marching cubes over the blocks of a TSDF.
//!
//! * [`tables`] — the case table, derived at compile time from the cube's
//!   topology.
//! * [`marching_cubes`] — one cell: pattern, edge crossings, gradient.
//! * [`mesher`] — one block's cells ([`mesh_block`]), welded vertices and
//!   normals ([`MeshAssembler`]), all blocks ([`extract_mesh`]),
//!   observation and weight filters, caller-provided buffers.

pub mod marching_cubes;
pub mod mesher;
pub mod tables;

pub use mesher::{
    extract_mesh, mesh_block, CellTriangle, EdgeVertex, MeshAssembler, MeshBuffers, MeshConfig,
    MeshCounts, MeshVertex, WeldSlot,
};
