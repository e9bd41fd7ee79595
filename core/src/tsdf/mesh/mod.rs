//! Surface extraction: marching cubes over the blocks of a TSDF.
//!
//! * [`tables`] — the case table, derived at compile time from the cube's
//!   topology.
//! * [`marching_cubes`] — one cell: pattern, edge crossings, gradient.
//! * [`mesher`] — all blocks, welded vertices, normals, observation and
//!   weight filters, caller-provided buffers.

pub mod marching_cubes;
pub mod mesher;
pub mod tables;

pub use mesher::{extract_mesh, MeshBuffers, MeshConfig, MeshCounts, MeshVertex, WeldSlot};
