//! Incremental meshing: marching cubes only over the blocks changed since
//! the last mesh, the other blocks' triangles kept from before, so that a
//! live map re-meshes in proportion to what changed.
//!
//! A cell's triangles depend on the voxels of its block and of the block's
//! +x, +y, +z neighbours ([`mesh_block`]); a block changed by the
//! integrators records the store's epoch ([`Block::changed`](omnislam_core::tsdf::Block::changed)).
//! An update re-meshes every block changed since the last update and the
//! seven blocks whose cells read it (its −x, −y, −z neighbours), then
//! welds all blocks' triangles in block-index order ([`MeshAssembler`]),
//! the order of [`extract_mesh`](omnislam_core::tsdf::extract_mesh): the
//! mesh equals a full re-mesh bit for bit (tested).

use super::fusion::HostTsdf;
use super::ply::Mesh;
use omnislam_core::tsdf::{
    mesh_block, BlockIndex, CellTriangle, MeshAssembler, MeshBuffers, MeshConfig, MeshVertex,
    TsdfError, WeldSlot,
};
use std::collections::{BTreeMap, BTreeSet};

/// What the last [`IncrementalMesher::update`] did.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct IncrementalStats {
    /// Blocks changed since the update before.
    pub blocks_changed: usize,
    /// Blocks whose cells were meshed again (the changed ones and those
    /// that read them).
    pub blocks_remeshed: usize,
    /// Blocks in the map.
    pub blocks_total: usize,
    /// Triangles of the mesh (before dropping degenerate ones).
    pub cell_triangles: usize,
}

/// The per-block triangles of a map's last mesh, and the epoch it was
/// taken at.
pub struct IncrementalMesher {
    cfg: MeshConfig,
    epoch: u32,
    blocks: BTreeMap<BlockIndex, Vec<CellTriangle>>,
    stats: IncrementalStats,
}

impl IncrementalMesher {
    /// A mesher that has meshed nothing yet (its first update meshes every
    /// block), keeping cells whose corners pass `cfg`.
    pub fn new(cfg: MeshConfig) -> Self {
        Self {
            cfg,
            epoch: 0,
            blocks: BTreeMap::new(),
            stats: IncrementalStats::default(),
        }
    }

    /// What the last update did.
    pub fn stats(&self) -> IncrementalStats {
        self.stats
    }

    /// Re-meshes the blocks of `map` changed since the last update (all on
    /// the first) and returns the whole mesh.
    pub fn update(&mut self, map: &mut HostTsdf) -> Result<Mesh, TsdfError> {
        let v = map.config().voxel_size;
        let (cfg, since) = (self.cfg, self.epoch);
        let blocks = &mut self.blocks;
        let (epoch, stats) = map.with_store(|store| {
            let mut stale = BTreeSet::new();
            let mut changed = 0;
            for b in store.blocks() {
                if b.changed > since || since == 0 {
                    changed += 1;
                    for k in 0..8 {
                        stale.insert([
                            b.index[0] - (k & 1),
                            b.index[1] - ((k >> 1) & 1),
                            b.index[2] - ((k >> 2) & 1),
                        ]);
                    }
                }
            }
            for index in &stale {
                let Some(pos) = store.find(*index) else {
                    blocks.remove(index);
                    continue;
                };
                let mut tris = blocks.remove(index).unwrap_or_default();
                tris.clear();
                mesh_block(store, pos, v, &cfg, |t| {
                    tris.push(*t);
                    Ok(())
                })?;
                if !tris.is_empty() {
                    blocks.insert(*index, tris);
                }
            }
            Ok::<_, TsdfError>((
                store.epoch(),
                IncrementalStats {
                    blocks_changed: changed,
                    blocks_remeshed: stale.len(),
                    blocks_total: store.len(),
                    cell_triangles: 0,
                },
            ))
        })??;
        self.epoch = epoch;
        let n: usize = self.blocks.values().map(Vec::len).sum();
        self.stats = IncrementalStats {
            cell_triangles: n,
            ..stats
        };
        self.assemble(n)
    }

    /// Welds the kept triangles (`n` of them) in block-index order.
    fn assemble(&self, n: usize) -> Result<Mesh, TsdfError> {
        let nv = 3 * n.max(1);
        let mut vertices = vec![MeshVertex::default(); nv];
        let mut triangles = vec![[0u32; 3]; n.max(1)];
        let mut weld = vec![WeldSlot::EMPTY; (nv * 2).next_power_of_two().max(8)];
        let mut buf = MeshBuffers {
            vertices: &mut vertices,
            triangles: &mut triangles,
            weld: &mut weld,
            order: &mut [],
        };
        let mut asm = MeshAssembler::new(&mut buf)?;
        for tris in self.blocks.values() {
            for t in tris {
                asm.add(t)?;
            }
        }
        let counts = asm.finish();
        vertices.truncate(counts.vertices);
        triangles.truncate(counts.triangles);
        Ok(Mesh {
            vertices: vertices.iter().map(|x| x.position).collect(),
            normals: vertices.iter().map(|x| x.normal).collect(),
            triangles,
        })
    }
}
