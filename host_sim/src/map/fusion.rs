//! Host-side owner of a TSDF map: the core's block store, integrators and
//! mesher over `Vec`s.

use super::ply::Mesh;
use omnislam_core::math::Se3;
use omnislam_core::sweep::EquirectGrid;
use omnislam_core::tsdf::{
    extract_mesh, Block, BlockStore, DepthEncoding, DepthFrame, IntegrationStats, IntegratorConfig,
    MergeSlot, MeshBuffers, MeshConfig, MeshVertex, ProjectivePixel, RayTable, StoreState,
    StrategyScratch, TableSlot, TsdfError, Voxel, WeldSlot, DEFAULT_BLOCK_SIDE,
};

/// Block side of the host maps.
pub const BLOCK_SIDE: usize = DEFAULT_BLOCK_SIDE;

/// The host's block type.
pub type HostBlock = Block<BLOCK_SIDE>;

/// Which integrator to use: the command-line and report face of the core's
/// [`omnislam_core::tsdf::Strategy`] (results agree to within a voxel; see
/// `docs/tsdf.md`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum, serde::Serialize)]
pub enum Strategy {
    /// One ray per pixel (the reference).
    Simple,
    /// One ray per end voxel to the mean point (Voxblox's merged integrator).
    Merged,
    /// Free space carved lazily cube by cube by projection, then one ray
    /// per pixel with fast carving for the rest (see `HybridIntegrator`).
    Hybrid,
    /// Every voxel of the blocks a frame touches projected into its
    /// pixels (see `ProjectiveIntegrator`): the CPU twin of the Vulkan
    /// integration ([`super::VulkanTsdf`]).
    Projective,
}

impl Strategy {
    /// The core's strategy.
    pub fn core(self) -> omnislam_core::tsdf::Strategy {
        use omnislam_core::tsdf::Strategy as S;
        match self {
            Strategy::Simple => S::Simple,
            Strategy::Merged => S::Merged,
            Strategy::Hybrid => S::Hybrid,
            Strategy::Projective => S::Projective,
        }
    }
}

/// A TSDF map with its storage: a fixed block capacity chosen at creation.
pub struct HostTsdf {
    grid: EquirectGrid,
    cfg: IntegratorConfig,
    strategy: Strategy,
    blocks: Vec<HostBlock>,
    table: Vec<TableSlot>,
    state: StoreState,
    merge: Vec<MergeSlot>,
    pixels: Vec<ProjectivePixel>,
    pyramid: Vec<[f32; 2]>,
    columns: Vec<[f32; 2]>,
    rows: Vec<[f32; 2]>,
}

impl HostTsdf {
    /// An empty map for depth maps on `grid`, integrating with `cfg` and
    /// `strategy`, holding at most `max_blocks` blocks
    /// (each `8³` voxels, 6 KiB).
    pub fn new(
        grid: EquirectGrid,
        cfg: IntegratorConfig,
        strategy: Strategy,
        max_blocks: usize,
    ) -> Result<Self, TsdfError> {
        cfg.validate()?;
        let mut blocks = vec![HostBlock::EMPTY; max_blocks];
        let mut table = vec![TableSlot::EMPTY; (max_blocks + 1).next_power_of_two() * 2];
        let state = BlockStore::new(&mut blocks, &mut table)?.state();
        let [merge, pixels, pyramid] = strategy.core().scratch_lens(grid.width, grid.height);
        Ok(Self {
            grid,
            cfg,
            strategy,
            blocks,
            table,
            state,
            merge: vec![MergeSlot::EMPTY; merge],
            pixels: vec![ProjectivePixel::EMPTY; pixels],
            pyramid: vec![[0.0; 2]; pyramid],
            columns: vec![[0.0; 2]; grid.width],
            rows: vec![[0.0; 2]; grid.height],
        })
    }

    /// The integration parameters.
    pub fn config(&self) -> &IntegratorConfig {
        &self.cfg
    }

    /// The integration strategy.
    pub fn strategy(&self) -> Strategy {
        self.strategy
    }

    /// The ray grid of the depth maps.
    pub fn grid(&self) -> &EquirectGrid {
        &self.grid
    }

    /// Fuses one depth map (row-major on the grid, encoded as `encoding`,
    /// optional confidence) taken at `T_world_rig`.
    pub fn integrate(
        &mut self,
        values: &[f32],
        encoding: DepthEncoding,
        confidence: Option<&[f32]>,
        T_world_rig: &Se3,
    ) -> Result<IntegrationStats, TsdfError> {
        let rays = RayTable::fill(&self.grid, &mut self.columns, &mut self.rows)?;
        let mut store = BlockStore::resume(&mut self.blocks, &mut self.table, self.state)?;
        let frame = DepthFrame {
            values,
            encoding,
            confidence,
        };
        let mut scratch = StrategyScratch {
            merge: &mut self.merge,
            pixels: &mut self.pixels,
            pyramid: &mut self.pyramid,
        };
        let result = self.strategy.core().integrate(
            self.cfg,
            &mut scratch,
            &mut store,
            &frame,
            &rays,
            T_world_rig,
        );
        self.state = store.state();
        result
    }

    /// Number of allocated blocks.
    pub fn block_count(&self) -> usize {
        self.state.len
    }

    /// Block capacity.
    pub fn block_capacity(&self) -> usize {
        self.blocks.len()
    }

    /// Number of voxels with a non-zero weight.
    pub fn observed_voxels(&self) -> usize {
        self.blocks[..self.state.len]
            .iter()
            .map(|b| {
                let mut n = 0;
                for z in 0..BLOCK_SIDE {
                    for y in 0..BLOCK_SIDE {
                        for x in 0..BLOCK_SIDE {
                            n += b.value([x, y, z]).is_some_and(|v| v.is_observed()) as usize;
                        }
                    }
                }
                n
            })
            .sum()
    }

    /// The voxel containing the world point `p` (metres), if allocated.
    pub fn voxel_at(&mut self, p: [f64; 3]) -> Option<Voxel> {
        let v = self.cfg.voxel_size as f64;
        let g = p.map(|c| (c / v).floor() as i32);
        let store = BlockStore::resume(&mut self.blocks, &mut self.table, self.state).ok()?;
        store.voxel(g)
    }

    /// Runs `f` on the block store, mutable (the Vulkan integration keeps
    /// its block index there); the store's length and stamps are kept.
    pub fn with_store_mut<R>(
        &mut self,
        f: impl FnOnce(&mut BlockStore<'_, BLOCK_SIDE>) -> R,
    ) -> Result<R, TsdfError> {
        let mut store = BlockStore::resume(&mut self.blocks, &mut self.table, self.state)?;
        let r = f(&mut store);
        self.state = store.state();
        Ok(r)
    }

    /// Runs `f` on the block store (read-only).
    pub fn with_store<R>(
        &mut self,
        f: impl FnOnce(&BlockStore<'_, BLOCK_SIDE>) -> R,
    ) -> Result<R, TsdfError> {
        let store = BlockStore::resume(&mut self.blocks, &mut self.table, self.state)?;
        Ok(f(&store))
    }

    /// Extracts the mesh (marching cubes over all blocks, filters `mc`).
    pub fn mesh(&mut self, mc: &MeshConfig) -> Result<Mesh, TsdfError> {
        let v = self.cfg.voxel_size;
        let store = BlockStore::resume(&mut self.blocks, &mut self.table, self.state)?;
        let mut order = vec![0u32; store.len()];
        let mut nv = (store.len() * 64).max(1024);
        loop {
            let mut vertices = vec![MeshVertex::default(); nv];
            let mut triangles = vec![[0u32; 3]; nv * 2];
            let mut weld = vec![WeldSlot::EMPTY; (nv * 2).next_power_of_two()];
            let mut buf = MeshBuffers {
                vertices: &mut vertices,
                triangles: &mut triangles,
                weld: &mut weld,
                order: &mut order,
            };
            match extract_mesh(&store, v, mc, &mut buf) {
                Ok(counts) => {
                    vertices.truncate(counts.vertices);
                    triangles.truncate(counts.triangles);
                    return Ok(Mesh {
                        vertices: vertices.iter().map(|x| x.position).collect(),
                        normals: vertices.iter().map(|x| x.normal).collect(),
                        triangles,
                    });
                }
                Err(
                    TsdfError::VerticesFull { .. }
                    | TsdfError::TrianglesFull { .. }
                    | TsdfError::WeldTableFull { .. },
                ) => nv *= 2,
                Err(e) => return Err(e),
            }
        }
    }
}
