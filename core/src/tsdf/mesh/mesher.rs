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
    table: &'w [WeldSlot],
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

/// One corner of a [`CellTriangle`]: the voxel-grid edge it lies on
/// (`key` the global index of the edge's lower voxel, `axis` 0/1/2) and
/// its position (metres, world frame). Vertices on the same edge are one.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct EdgeVertex {
    /// Global voxel index of the edge's lower end.
    pub key: [i32; 3],
    /// Axis of the edge (0 = x, 1 = y, 2 = z).
    pub axis: u8,
    /// Where the interpolated distance crosses zero (metres, world frame).
    pub position: [f32; 3],
}

/// A triangle of one cell before welding: its corners, counter-clockwise
/// seen from free space, and its area normal (twice the area, towards
/// free space; zero for a degenerate triangle, which adds its vertices but
/// no triangle).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct CellTriangle {
    /// The corners.
    pub corners: [EdgeVertex; 3],
    /// Cross product of the edges (zero: degenerate).
    pub normal: [f32; 3],
}

/// Runs marching cubes over the cells of the block at position `pos` of
/// `store` (the cells whose lower corner lies in it, reading its +x, +y,
/// +z neighbours for the cells on its border) whose eight corner voxels
/// pass `cfg`, in z, y, x order, and hands each triangle to `emit`. A block
/// is skipped when neither it nor those neighbours hold a negative voxel
/// ([`Block::surface`]): no cell of it can then hold a surface. The result
/// depends only on the values of these blocks' voxels.
pub fn mesh_block<const S: usize, E>(
    store: &BlockStore<'_, S>,
    pos: usize,
    voxel_size: f32,
    cfg: &MeshConfig,
    mut emit: E,
) -> Result<(), TsdfError>
where
    E: FnMut(&CellTriangle) -> Result<(), TsdfError>,
{
    let Some(block) = store.block(pos) else {
        return Ok(());
    };
    let s = S as i32;
    let passes = |v: &Voxel| {
        v.weight >= cfg.min_weight && v.weight > 0.0 && v.observations > cfg.observation_threshold
    };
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
        return Ok(());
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
                    let Some(v) = nb.value([l[0] % S, l[1] % S, l[2] % S]) else {
                        continue 'cell;
                    };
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
                    let mut tri = CellTriangle::default();
                    for (corner, &e) in tri.corners.iter_mut().zip(t) {
                        let (lo, _, axis) = EDGES[e as usize];
                        let key = [
                            g0[0] + (lo & 1) as i32,
                            g0[1] + ((lo >> 1) & 1) as i32,
                            g0[2] + ((lo >> 2) & 1) as i32,
                        ];
                        let mut p = key.map(|c| (c as f32 + 0.5) * voxel_size);
                        p[axis as usize] += edge_crossing(&d, e as usize) * voxel_size;
                        *corner = EdgeVertex {
                            key,
                            axis,
                            position: p,
                        };
                    }
                    let pos = tri.corners.map(|c| c.position);
                    let n = cross(sub(pos[1], pos[0]), sub(pos[2], pos[0]));
                    if n != [0.0; 3] && dot(n, grad) < 0.0 {
                        tri.corners.swap(1, 2);
                        tri.normal = n.map(|c| -c);
                    } else {
                        tri.normal = n;
                    }
                    emit(&tri)?;
                }
            }
        }
    }
    Ok(())
}

/// Welds [`CellTriangle`]s into a mesh in caller buffers: vertices on the
/// same voxel-grid edge are shared (numbered in order of first use),
/// triangles kept in the order added, vertex normals the sum of the
/// adjacent triangles' area normals, unit length after
/// [`MeshAssembler::finish`]. Adding the triangles of the same blocks in
/// the same order gives the same mesh, bit for bit.
pub struct MeshAssembler<'b, 'm> {
    buf: &'b mut MeshBuffers<'m>,
    welder_used: usize,
    weld_capacity: usize,
    nv: usize,
    nt: usize,
}

impl<'b, 'm> MeshAssembler<'b, 'm> {
    /// An empty mesh over `buf` (its welding table, length a power of
    /// two, is reset; `buf.order` is not used).
    pub fn new(buf: &'b mut MeshBuffers<'m>) -> Result<Self, TsdfError> {
        if !buf.weld.len().is_power_of_two() || buf.weld.len() < 2 {
            return Err(TsdfError::ScratchTooSmall {
                needed: 2,
                provided: buf.weld.len(),
            });
        }
        buf.weld.fill(WeldSlot::EMPTY);
        let weld_capacity = buf.weld.len() / 8 * 7;
        Ok(Self {
            buf,
            welder_used: 0,
            weld_capacity,
            nv: 0,
            nt: 0,
        })
    }

    /// Adds one triangle (its vertices first, then, unless degenerate, the
    /// triangle and its normal).
    pub fn add(&mut self, tri: &CellTriangle) -> Result<(), TsdfError> {
        let mut ids = [0u32; 3];
        for (id, c) in ids.iter_mut().zip(&tri.corners) {
            let welder = Welder {
                table: &*self.buf.weld,
            };
            *id = match welder.find(c.key, c.axis) {
                Ok(id) => id,
                Err(slot) => {
                    if self.nv >= self.buf.vertices.len() {
                        return Err(TsdfError::VerticesFull {
                            capacity: self.buf.vertices.len(),
                        });
                    }
                    if self.welder_used >= self.weld_capacity {
                        return Err(TsdfError::WeldTableFull {
                            capacity: self.weld_capacity,
                        });
                    }
                    self.buf.weld[slot] = WeldSlot {
                        key: c.key,
                        axis: c.axis,
                        vertex: self.nv as u32,
                    };
                    self.welder_used += 1;
                    self.buf.vertices[self.nv] = MeshVertex {
                        position: c.position,
                        normal: [0.0; 3],
                    };
                    self.nv += 1;
                    (self.nv - 1) as u32
                }
            };
        }
        if tri.normal == [0.0; 3] {
            return Ok(());
        }
        if self.nt >= self.buf.triangles.len() {
            return Err(TsdfError::TrianglesFull {
                capacity: self.buf.triangles.len(),
            });
        }
        self.buf.triangles[self.nt] = ids;
        self.nt += 1;
        for &id in &ids {
            let vn = &mut self.buf.vertices[id as usize].normal;
            for (acc, c) in vn.iter_mut().zip(tri.normal) {
                *acc += c;
            }
        }
        Ok(())
    }

    /// Normalises the vertex normals and returns the mesh's sizes.
    pub fn finish(self) -> MeshCounts {
        for v in self.buf.vertices[..self.nv].iter_mut() {
            let l = libm::sqrtf(dot(v.normal, v.normal));
            if l > 0.0 {
                v.normal = v.normal.map(|c| c / l);
            }
        }
        MeshCounts {
            vertices: self.nv,
            triangles: self.nt,
        }
    }
}

/// Runs marching cubes over every cell of `store` (voxel size `voxel_size`
/// metres) whose eight corner voxels pass `cfg` ([`mesh_block`] per block),
/// blocks sorted by block index, and welds the triangles
/// ([`MeshAssembler`]), so the output depends only on the voxel contents.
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
    let n = blocks.len();
    {
        let order = &mut buf.order[..n];
        for (i, o) in order.iter_mut().enumerate() {
            *o = i as u32;
        }
        order.sort_unstable_by_key(|&i| blocks[i as usize].index);
    }
    // The order leaves the buffers while the assembler holds them.
    let order = core::mem::take(&mut buf.order);
    let result = (|| {
        let mut asm = MeshAssembler::new(buf)?;
        for &bi in order[..n].iter() {
            mesh_block(store, bi as usize, voxel_size, cfg, |t| asm.add(t))?;
        }
        Ok(asm.finish())
    })();
    buf.order = order;
    result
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
