//! Host-side owner of a TSDF map: the core's block store, integrators and
//! mesher over `Vec`s.

use super::ply::Mesh;
use omnislam_core::math::Se3;
use omnislam_core::sweep::EquirectGrid;
use omnislam_core::tsdf::{
    extract_mesh, Block, BlockStore, DepthEncoding, DepthFrame, FastIntegrator, HybridIntegrator,
    IntegrationStats, Integrator, IntegratorConfig, MergeSlot, MergedIntegrator, MeshBuffers,
    MeshConfig, MeshVertex, ProjectiveIntegrator, ProjectivePixel, RayTable, SimpleIntegrator,
    StoreState, TableSlot, TsdfError, Voxel, WeldSlot, DEFAULT_BLOCK_SIDE,
};

/// Block side of the host maps.
pub const BLOCK_SIDE: usize = DEFAULT_BLOCK_SIDE;

/// The host's block type.
pub type HostBlock = Block<BLOCK_SIDE>;

/// Which integrator to use (results agree to within a voxel; see the benchmark).
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum, serde::Serialize)]
pub enum Strategy {
    /// One ray per pixel.
    Simple,
    /// One ray per end voxel to the mean point (Voxblox's merged integrator).
    Merged,
    /// One ray per pixel with carving de-duplicated within a frame
    /// (Voxblox's fast integrator idea; see `FastIntegrator`).
    Fast,
    /// No rays: every voxel within reach looks up the pixels whose cones
    /// hold it, free space is carved cube by cube (see
    /// `ProjectiveIntegrator`; slower than fast on the street canyon).
    Projective,
    /// The projective strategy's bulk carving of whole cubes, then one
    /// ray per pixel with fast carving for the rest (see `HybridIntegrator`).
    Hybrid,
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
    ranges: Vec<f32>,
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
        let merge = match strategy {
            Strategy::Merged => vec![MergeSlot::EMPTY; (grid.len() * 2).next_power_of_two().max(8)],
            Strategy::Simple | Strategy::Fast | Strategy::Projective | Strategy::Hybrid => {
                Vec::new()
            }
        };
        let ranges = match strategy {
            Strategy::Fast => vec![0.0; FastIntegrator::scratch_len(grid.width, grid.height)],
            Strategy::Simple | Strategy::Merged | Strategy::Projective | Strategy::Hybrid => {
                Vec::new()
            }
        };
        let (pixels, pyramid) = match strategy {
            Strategy::Projective | Strategy::Hybrid => (
                vec![
                    ProjectivePixel::EMPTY;
                    ProjectiveIntegrator::pixels_len(grid.width, grid.height)
                ],
                vec![[0.0; 2]; ProjectiveIntegrator::pyramid_len(grid.width, grid.height)],
            ),
            Strategy::Simple | Strategy::Merged | Strategy::Fast => (Vec::new(), Vec::new()),
        };
        Ok(Self {
            grid,
            cfg,
            strategy,
            blocks,
            table,
            state,
            merge,
            ranges,
            pixels,
            pyramid,
            columns: vec![[0.0; 2]; grid.width],
            rows: vec![[0.0; 2]; grid.height],
        })
    }

    /// The integration parameters.
    pub fn config(&self) -> &IntegratorConfig {
        &self.cfg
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
        let result = match self.strategy {
            Strategy::Simple => {
                let mut integ = SimpleIntegrator::new(self.cfg)?;
                Integrator::<BLOCK_SIDE>::integrate(
                    &mut integ,
                    &mut store,
                    &frame,
                    &rays,
                    T_world_rig,
                )
            }
            Strategy::Merged => {
                let mut integ = MergedIntegrator::new(self.cfg, &mut self.merge)?;
                integ.integrate(&mut store, &frame, &rays, T_world_rig)
            }
            Strategy::Fast => {
                let mut integ = FastIntegrator::new(self.cfg, &mut self.ranges)?;
                integ.integrate(&mut store, &frame, &rays, T_world_rig)
            }
            Strategy::Projective => {
                let mut integ =
                    ProjectiveIntegrator::new(self.cfg, &mut self.pixels, &mut self.pyramid)?;
                integ.integrate(&mut store, &frame, &rays, T_world_rig)
            }
            Strategy::Hybrid => {
                let mut integ =
                    HybridIntegrator::new(self.cfg, &mut self.pixels, &mut self.pyramid)?;
                integ.integrate(&mut store, &frame, &rays, T_world_rig)
            }
        };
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
