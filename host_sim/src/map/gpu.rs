//! The TSDF map integrated on a Vulkan device: [`VulkanTsdf`], a
//! [`HostTsdf`] (the block store, its index and the mesher) whose voxels
//! are updated by `omnislam_vulkan::GpuTsdf` and read back after every
//! frame. Its CPU twin is the projective strategy
//! ([`Strategy::Projective`]): the parity tests in this module hold the two
//! together on lavapipe.

use super::fusion::{HostTsdf, Strategy};
use omnislam_core::math::Se3;
use omnislam_core::sweep::EquirectGrid;
use omnislam_core::tsdf::{
    DepthEncoding, DepthFrame, IntegrationStats, IntegratorConfig, RayTable,
};
use omnislam_vulkan::{Context, GpuTsdf, GpuTsdfError, GpuTsdfTimes};
use std::time::Instant;

/// Seconds of one frame on the Vulkan path: the device's steps and the
/// read-back of the changed blocks into the host store.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct VulkanFrameTimes {
    /// The steps of `GpuTsdf::integrate`.
    pub gpu: GpuTsdfTimes,
    /// The read-back of the blocks the frame changed.
    pub read_back: f64,
}

impl VulkanFrameTimes {
    /// The frame's total, seconds.
    pub fn total(&self) -> f64 {
        let g = self.gpu;
        g.prepare + g.alloc + g.index + g.update + self.read_back
    }
}

/// A TSDF map integrated on a Vulkan device (see the module documentation).
pub struct VulkanTsdf {
    gpu: GpuTsdf,
    map: HostTsdf,
    columns: Vec<[f32; 2]>,
    rows: Vec<[f32; 2]>,
}

impl VulkanTsdf {
    /// An empty map for depth maps on `grid`, integrating with `cfg`,
    /// holding at most `max_blocks` blocks (host and device), on the device
    /// chosen by `device` (an index or a name substring, else the
    /// `OMNISLAM_VULKAN_DEVICE` variable, else the best available).
    pub fn new(
        grid: EquirectGrid,
        cfg: IntegratorConfig,
        max_blocks: usize,
        device: Option<&str>,
    ) -> Result<Self, GpuTsdfError> {
        let ctx = Context::new(device)?;
        Self::with_context(&ctx, grid, cfg, max_blocks)
    }

    /// [`VulkanTsdf::new`] on an open device.
    pub fn with_context(
        ctx: &Context,
        grid: EquirectGrid,
        cfg: IntegratorConfig,
        max_blocks: usize,
    ) -> Result<Self, GpuTsdfError> {
        Self::with_page_limit(ctx, grid, cfg, max_blocks, usize::MAX)
    }

    /// [`VulkanTsdf::with_context`] with at most `page_blocks` blocks in
    /// each of the device's voxel buffers (`GpuTsdf::with_page_limit`).
    pub fn with_page_limit(
        ctx: &Context,
        grid: EquirectGrid,
        cfg: IntegratorConfig,
        max_blocks: usize,
        page_blocks: usize,
    ) -> Result<Self, GpuTsdfError> {
        let map = HostTsdf::new(grid, cfg, Strategy::Projective, max_blocks)?;
        let gpu = GpuTsdf::with_page_limit(
            ctx,
            grid.width,
            grid.height,
            cfg,
            map.block_capacity(),
            page_blocks,
        )?;
        Ok(Self {
            gpu,
            map,
            columns: vec![[0.0; 2]; grid.width],
            rows: vec![[0.0; 2]; grid.height],
        })
    }

    /// The device's name.
    pub fn device_name(&self) -> &str {
        self.gpu.device_name()
    }

    /// Number of the device's voxel buffers (pages).
    pub fn pages(&self) -> usize {
        self.gpu.pages()
    }

    /// Fuses one depth map (row-major on the grid, encoded as `encoding`,
    /// optional confidence) taken at `T_world_rig`, and reads the changed
    /// blocks back into the host map.
    pub fn integrate(
        &mut self,
        values: &[f32],
        encoding: DepthEncoding,
        confidence: Option<&[f32]>,
        T_world_rig: &Se3,
    ) -> Result<(IntegrationStats, VulkanFrameTimes), GpuTsdfError> {
        let grid = *self.map.grid();
        let rays = RayTable::fill(&grid, &mut self.columns, &mut self.rows)?;
        let frame = DepthFrame {
            values,
            encoding,
            confidence,
        };
        let gpu = &mut self.gpu;
        let (stats, gpu_times, read_back) = self.map.with_store_mut(|store| {
            let (stats, times) = gpu.integrate(store, &frame, &rays, T_world_rig)?;
            let t = Instant::now();
            gpu.read_back(store)?;
            Ok::<_, GpuTsdfError>((stats, times, t.elapsed().as_secs_f64()))
        })??;
        Ok((
            stats,
            VulkanFrameTimes {
                gpu: gpu_times,
                read_back,
            },
        ))
    }

    /// The host map (block store, meshing, evaluation).
    pub fn map(&mut self) -> &mut HostTsdf {
        &mut self.map
    }

    /// The host map, by value.
    pub fn into_map(self) -> HostTsdf {
        self.map
    }
}

impl From<VulkanTsdf> for HostTsdf {
    fn from(v: VulkanTsdf) -> Self {
        v.into_map()
    }
}
