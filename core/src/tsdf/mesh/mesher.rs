//! Mesh extraction over all blocks of a store, into caller-provided
//! buffers, with vertices welded between cells and blocks.

use super::marching_cubes::{cell_gradient, cell_pattern, cell_triangles, edge_crossing};
use super::tables::EDGES;
use crate::tsdf::block::{Block, BlockIndex};
use crate::tsdf::block_store::BlockStore;
use crate::tsdf::error::TsdfError;
use crate::tsdf::hash::hash_index;
use crate::tsdf::voxel::Voxel;

/// A mesh vertex: position (metres, world frame) and unit normal pointing
/// towards free space (zero when undefined).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct MeshVertex {
    /// Position, metres, world frame.
    pub position: [f32; 3],
    /// Area-weighted vertex normal, unit length (towards the observer side).
    pub normal: [f32; 3],
}

/// One slot of the vertex-welding table (caller storage; fill with
/// [`WeldSlot::EMPTY`] — [`extract_mesh`] resets it).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct WeldSlot {
    key: [i32; 3],
    axis: u8,
    vertex: u32,
}

impl WeldSlot {
    /// An unused slot.
    pub const EMPTY: WeldSlot = WeldSlot {
        key: [0; 3],
        axis: 0,
        vertex: u32::MAX,
    };
}

/// Which voxels take part in meshing: a cell is meshed only when all eight
/// corner voxels pass.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MeshConfig {
    /// Minimum accumulated weight of a corner voxel (> 0).
    pub min_weight: f32,
    /// A corner voxel must have **more** than this many observations (the
    /// paper keeps voxels observed more than 3 times).
    pub observation_threshold: u16,
}

impl Default for MeshConfig {
    /// Weight ≥ 1e-4, observations > 3.
    fn default() -> Self {
        Self {
            min_weight: 1e-4,
            observation_threshold: 3,
        }
    }
}

/// Caller-provided output and scratch storage of [`extract_mesh`].
pub struct MeshBuffers<'m> {
    /// Vertex output.
    pub vertices: &'m mut [MeshVertex],
    /// Triangle output (vertex indices, counter-clockwise seen from free space).
    pub triangles: &'m mut [[u32; 3]],
    /// Welding table, length a power of two (about twice the vertex capacity).
    pub weld: &'m mut [WeldSlot],
    /// Scratch for the block order, at least the number of blocks.
    pub order: &'m mut [u32],
}

/// Sizes of an extracted mesh: `vertices[..vertices]`, `triangles[..triangles]`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct MeshCounts {
    /// Number of vertices written.
    pub vertices: usize,
    /// Number of triangles written.
    pub triangles: usize,
}

struct Welder<'w> {
    table: &'w mut [WeldSlot],
    used: usize,
}

impl Welder<'_> {
    /// The vertex of edge (`key`, `axis`), or `Err(slot)` where to put a new one.
    #[inline]
    fn find(&self, key: [i32; 3], axis: u8) -> Result<u32, usize> {
        let mask = self.table.len() - 1;
        let mut slot = (hash_index(key) ^ (axis as u32).wrapping_mul(0x165E_6A47)) as usize & mask;
        loop {
            let e = &self.table[slot];
            if e.vertex == u32::MAX {
                return Err(slot);
            }
            if e.key == key && e.axis == axis {
                return Ok(e.vertex);
            }
            slot = (slot + 1) & mask;
        }
    }
}

/// Runs marching cubes over every cell of `store` (voxel size `voxel_size`
/// metres) whose eight corner voxels pass `cfg`, reading neighbour blocks for
/// cells on block borders. Blocks are visited sorted by block index and cells
/// in z, y, x order, so the output depends only on the voxel contents.
/// Vertices on the same voxel-grid edge are shared; normals are
/// area-weighted and oriented towards free space (positive distance).
pub fn extract_mesh<const S: usize>(
    store: &BlockStore<'_, S>,
    voxel_size: f32,
    cfg: &MeshConfig,
    buf: &mut MeshBuffers<'_>,
) -> Result<MeshCounts, TsdfError> {
    let blocks = store.blocks();
    if buf.order.len() < blocks.len() {
        return Err(TsdfError::ScratchTooSmall {
            needed: blocks.len(),
            provided: buf.order.len(),
        });
    }
    if !buf.weld.len().is_power_of_two() || buf.weld.len() < 2 {
        return Err(TsdfError::ScratchTooSmall {
            needed: 2,
            provided: buf.weld.len(),
        });
    }
    buf.weld.fill(WeldSlot::EMPTY);
    let order = &mut buf.order[..blocks.len()];
    for (i, o) in order.iter_mut().enumerate() {
        *o = i as u32;
    }
    order.sort_unstable_by_key(|&i| blocks[i as usize].index);
    let weld_capacity = buf.weld.len() / 8 * 7;
    let mut welder = Welder {
        table: &mut *buf.weld,
        used: 0,
    };
    let mut nv = 0usize;
    let mut nt = 0usize;
    let s = S as i32;
    let passes = |v: &Voxel| {
        v.weight >= cfg.min_weight && v.weight > 0.0 && v.observations > cfg.observation_threshold
    };
    for &bi in order.iter() {
        let block = &blocks[bi as usize];
        let b: BlockIndex = block.index;
        // Neighbours at +x, +y, +z offsets (index = dx | dy<<1 | dz<<2).
        let mut nbr: [Option<&Block<S>>; 8] = [None; 8];
        nbr[0] = Some(block);
        for (k, n) in nbr.iter_mut().enumerate().skip(1) {
            *n = store.get([
                b[0] + (k & 1) as i32,
                b[1] + ((k >> 1) & 1) as i32,
                b[2] + ((k >> 2) & 1) as i32,
            ]);
        }
        // Only a cell with a negative corner holds a surface, and only
        // blocks marked `surface` hold negative voxels.
        if !nbr.iter().flatten().any(|n| n.surface) {
            continue;
        }
        for z in 0..S {
            for y in 0..S {
                'cell: for x in 0..S {
                    let mut d = [0.0f32; 8];
                    for (c, dc) in d.iter_mut().enumerate() {
                        let l = [x + (c & 1), y + ((c >> 1) & 1), z + ((c >> 2) & 1)];
                        let which = (l[0] >= S) as usize
                            | ((l[1] >= S) as usize) << 1
                            | ((l[2] >= S) as usize) << 2;
                        let Some(nb) = nbr[which] else {
                            continue 'cell;
                        };
                        let mut v = nb.voxels[l[2] % S][l[1] % S][l[0] % S];
                        nb.free[Block::<S>::octant([l[0] % S, l[1] % S, l[2] % S])].apply(&mut v);
                        if !passes(&v) {
                            continue 'cell;
                        }
                        *dc = v.distance;
                    }
                    let pattern = cell_pattern(&d);
                    let tris = cell_triangles(pattern);
                    if tris.is_empty() {
                        continue;
                    }
                    let g0 = [
                        b[0] * s + x as i32,
                        b[1] * s + y as i32,
                        b[2] * s + z as i32,
                    ];
                    let grad = cell_gradient(&d);
                    for t in tris {
                        let mut ids = [0u32; 3];
                        let mut pos = [[0.0f32; 3]; 3];
                        for (k, &e) in t.iter().enumerate() {
                            let (lo, _, axis) = EDGES[e as usize];
                            let key = [
                                g0[0] + (lo & 1) as i32,
                                g0[1] + ((lo >> 1) & 1) as i32,
                                g0[2] + ((lo >> 2) & 1) as i32,
                            ];
                            let mut p = key.map(|c| (c as f32 + 0.5) * voxel_size);
                            p[axis as usize] += edge_crossing(&d, e as usize) * voxel_size;
                            pos[k] = p;
                            ids[k] = match welder.find(key, axis) {
                                Ok(id) => id,
                                Err(slot) => {
                                    if nv >= buf.vertices.len() {
                                        return Err(TsdfError::VerticesFull {
                                            capacity: buf.vertices.len(),
                                        });
                                    }
                                    if welder.used >= weld_capacity {
                                        return Err(TsdfError::WeldTableFull {
                                            capacity: weld_capacity,
                                        });
                                    }
                                    welder.table[slot] = WeldSlot {
                                        key,
                                        axis,
                                        vertex: nv as u32,
                                    };
                                    welder.used += 1;
                                    buf.vertices[nv] = MeshVertex {
                                        position: p,
                                        normal: [0.0; 3],
                                    };
                                    nv += 1;
                                    (nv - 1) as u32
                                }
                            };
                        }
                        let u = sub(pos[1], pos[0]);
                        let w = sub(pos[2], pos[0]);
                        let mut n = cross(u, w);
                        if n == [0.0; 3] {
                            continue;
                        }
                        if dot(n, grad) < 0.0 {
                            ids.swap(1, 2);
                            n = n.map(|c| -c);
                        }
                        if nt >= buf.triangles.len() {
                            return Err(TsdfError::TrianglesFull {
                                capacity: buf.triangles.len(),
                            });
                        }
                        buf.triangles[nt] = ids;
                        nt += 1;
                        for &id in &ids {
                            let vn = &mut buf.vertices[id as usize].normal;
                            for (acc, c) in vn.iter_mut().zip(n) {
                                *acc += c;
                            }
                        }
                    }
                }
            }
        }
    }
    for v in buf.vertices[..nv].iter_mut() {
        let l = libm::sqrtf(dot(v.normal, v.normal));
        if l > 0.0 {
            v.normal = v.normal.map(|c| c / l);
        }
    }
    Ok(MeshCounts {
        vertices: nv,
        triangles: nt,
    })
}

#[inline]
fn sub(a: [f32; 3], b: [f32; 3]) -> [f32; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

#[inline]
fn cross(a: [f32; 3], b: [f32; 3]) -> [f32; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

#[inline]
fn dot(a: [f32; 3], b: [f32; 3]) -> f32 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
