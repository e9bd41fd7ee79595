//! TSDF integration on the GPU: the projective strategy of
//! `omnislam_core::tsdf` ([`ProjectiveIntegrator`], its CPU twin) with the
//! voxels in device buffers.
//!
//! Per frame ([`GpuTsdf::integrate`]):
//!
//! 1. CPU: the pixels' ranges, guards, tangent planes and weights
//!    ([`ProjectiveIntegrator::prepare`], the same code as the twin),
//!    uploaded with the ray table;
//! 2. GPU, `tsdf_alloc.comp`: each pixel's ray samples mark their blocks
//!    in a dense flag grid over the box of blocks the frame can reach
//!    (twin: [`for_each_frame_block`]);
//! 3. CPU: the flags read back, their blocks found or allocated in the
//!    caller's [`BlockStore`], which is the block table's CPU-side index:
//!    the device slot of a block is its position in the store;
//! 4. GPU, `tsdf_update.comp`: every voxel of the frame's blocks projected
//!    and updated in place in the device's voxel buffer (twin:
//!    [`update_block`]).
//!
//! [`GpuTsdf::read_back`] copies the blocks changed since the last read-back
//! into the store's blocks, for meshing.
//!
//! Why a block table with a CPU-side index and not a hash table on the
//! device: the allocation order (and with it the slots and which blocks a
//! full store refuses) stays the CPU's, deterministic, with no atomics
//! racing for slots; the flag grid the GPU writes is idempotent (`atomicOr`),
//! so its content does not depend on the order of the invocations; and the
//! mesher reads the same [`BlockStore`] as on the CPU. The price is one
//! read-back of the flag grid per frame (`(2R/(S·v) + 4)³` words for the
//! frame's reach `R`: 160 k at 0.15 m and 30 m) and a CPU pass over it.
//!
//! Device memory: the crate's buffers are host-visible and coherent (on
//! lavapipe all memory is host memory); the voxels, `capacity × 512 × 3`
//! words, are split into pages of consecutive slots, each one buffer that
//! fits `maxStorageBufferRange` (128 MiB on lavapipe: 21 845 blocks), and
//! the update kernel is dispatched once per page that holds blocks of the
//! frame. Blocks of 8³ voxels only.

use crate::buffer::Buffer;
use crate::commands::Commands;
use crate::context::Context;
use crate::error::VkError;
use crate::kernel::{scalar_texel_bit, Kernel};
use crate::shaders;
use omnislam_core::math::Se3;
#[cfg(doc)]
use omnislam_core::tsdf::{for_each_frame_block, update_block};
use omnislam_core::tsdf::{
    BlockStore, DepthFrame, FullPolicy, IntegrationStats, IntegratorConfig, ProjectiveFrame,
    ProjectiveIntegrator, ProjectivePixel, RayTable, StoreState, TsdfError, Voxel,
};
use std::time::Instant;

/// Block side the kernels handle.
pub const GPU_BLOCK_SIDE: usize = 8;

/// Voxels per block.
const BLOCK_VOXELS: usize = GPU_BLOCK_SIDE * GPU_BLOCK_SIDE * GPU_BLOCK_SIDE;

/// Words per voxel on the device: distance, weight, observations | stamp << 16.
const VOXEL_WORDS: usize = 3;

/// Bytes of one block on the device.
const BLOCK_BYTES: usize = BLOCK_VOXELS * VOXEL_WORDS * 4;

/// Push-constant words of `tsdf_alloc.comp` and `tsdf_update.comp`.
const ALLOC_PUSH: u32 = 26;
const UPDATE_PUSH: u32 = 29;

/// Why a GPU integration failed.
#[derive(Debug)]
pub enum GpuTsdfError {
    /// A Vulkan step failed.
    Vulkan(VkError),
    /// The TSDF refused the input or the store is full (under
    /// [`FullPolicy::Error`]).
    Tsdf(TsdfError),
}

impl core::fmt::Display for GpuTsdfError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::Vulkan(e) => write!(f, "{e}"),
            Self::Tsdf(e) => write!(f, "{e}"),
        }
    }
}

impl std::error::Error for GpuTsdfError {}

impl From<VkError> for GpuTsdfError {
    fn from(e: VkError) -> Self {
        Self::Vulkan(e)
    }
}

impl From<TsdfError> for GpuTsdfError {
    fn from(e: TsdfError) -> Self {
        Self::Tsdf(e)
    }
}

/// Seconds spent in each step of one frame (submission and wait included).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct GpuTsdfTimes {
    /// Step 1 on the CPU and the upload of the pixels.
    pub prepare: f64,
    /// The allocation kernel (with the clearing of the flag grid).
    pub alloc: f64,
    /// The CPU pass over the flags: blocks found or allocated in the store.
    pub index: f64,
    /// The update kernel.
    pub update: f64,
}

/// The projective TSDF integration on a Vulkan device, for depth maps of
/// one size, one configuration and a store of at most `capacity` blocks.
pub struct GpuTsdf {
    // Buffers and kernels before the recorder and the context (drop order).
    pixels: Buffer,
    rays: Buffer,
    flags: Buffer,
    list: Buffer,
    /// The voxels, `page_blocks` slots a buffer (the last one may be shorter).
    pages: Vec<Buffer>,
    surface: Buffer,
    counter: Buffer,
    alloc: Kernel,
    update: Kernel,
    cmds: Commands,
    ctx: Context,
    cfg: IntegratorConfig,
    width: usize,
    height: usize,
    capacity: usize,
    /// Block slots per voxel page.
    page_blocks: usize,
    /// Most flag words (the box of the largest reach).
    box_words: usize,
    host_pixels: Vec<ProjectivePixel>,
    host_ranges: Vec<[f32; 2]>,
    /// Per slot: changed on the device since the last read-back.
    dirty: Vec<bool>,
    dirty_slots: Vec<u32>,
    /// This frame's list entries (slot, block index), sorted by slot.
    entries: Vec<[u32; 4]>,
    /// The store as the last frame left it (`None` before the first): the
    /// device's voxels mirror that store slot for slot, so a store changed
    /// in between (cleared, integrated on the CPU, another store) is
    /// refused rather than silently out of step.
    store_state: Option<StoreState>,
}

/// The frame's box of blocks: lowest block index and size per axis.
#[derive(Clone, Copy, Debug)]
struct BlockBox {
    min: [i32; 3],
    dims: [u32; 3],
}

impl BlockBox {
    fn words(&self) -> usize {
        self.dims.iter().map(|&d| d as usize).product()
    }
}

/// Blocks per axis of the box around a rig reaching `reach` metres
/// (`inv_block` = 1/(S·v)): its floors at both ends and a block of margin
/// each side.
fn box_side(reach: f32, inv_block: f32) -> usize {
    (2.0 * reach * inv_block).ceil() as usize + 4
}

impl GpuTsdf {
    /// The kernels and buffers for `width × height` depth maps integrated
    /// with `cfg` into stores of at most `capacity` blocks of 8³ voxels,
    /// in voxel pages as large as the device allows.
    pub fn new(
        ctx: &Context,
        width: usize,
        height: usize,
        cfg: IntegratorConfig,
        capacity: usize,
    ) -> Result<Self, GpuTsdfError> {
        Self::with_page_limit(ctx, width, height, cfg, capacity, usize::MAX)
    }

    /// [`GpuTsdf::new`] with at most `page_blocks` blocks in each voxel
    /// page (at least 1; small pages test the paging).
    pub fn with_page_limit(
        ctx: &Context,
        width: usize,
        height: usize,
        cfg: IntegratorConfig,
        capacity: usize,
        page_blocks: usize,
    ) -> Result<Self, GpuTsdfError> {
        cfg.validate()?;
        if width == 0 || height == 0 {
            return Err(VkError::BadInput("an empty depth map".into()).into());
        }
        let d = ctx.device();
        let n = width * height;
        let v = cfg.voxel_size;
        let inv_block = 1.0 / (GPU_BLOCK_SIDE as f32 * v);
        let reach = cfg.max_ray_length + cfg.truncation + v;
        let side = box_side(reach, inv_block);
        let range = d.limits().max_storage_buffer_range as usize;
        // The flag grid is one storage buffer, indexed by a `uint` in the
        // shader: it must fit both.
        let box_words = side
            .checked_mul(side)
            .and_then(|a| a.checked_mul(side))
            .filter(|&w| w < u32::MAX as usize && (w + 1) * 4 <= range)
            .ok_or_else(|| {
                VkError::Unsupported(format!(
                    "a flag grid of {side}³ blocks (voxel {v} m, reach {reach} m) exceeds \
                     the device's storage buffer range of {range} bytes"
                ))
            })?;
        let capacity = capacity.max(1);
        let page_blocks = page_blocks.min(range / BLOCK_BYTES).max(1);
        let mut pages = Vec::with_capacity(capacity.div_ceil(page_blocks));
        for first in (0..capacity).step_by(page_blocks) {
            let blocks = page_blocks.min(capacity - first);
            let mut page = Buffer::new(d, blocks * BLOCK_VOXELS * VOXEL_WORDS)?;
            page.words_mut().fill(0);
            pages.push(page);
        }
        let mut surface = Buffer::new(d, capacity)?;
        surface.words_mut().fill(0);
        // The update reads pixels and rays through texel views, which a
        // buffer goes without when the device's texel limit is too small:
        // refuse here rather than at the first frame.
        let pixels = Buffer::new(d, 8 * n)?;
        let rays = Buffer::new(d, 2 * (width + height))?;
        if pixels.view().is_none() || rays.scalar_view().is_none() {
            return Err(VkError::Unsupported(format!(
                "{width} × {height} pixels exceed the device's texel buffer elements"
            ))
            .into());
        }
        Ok(Self {
            pixels,
            rays,
            flags: Buffer::new(d, box_words + 1)?,
            list: Buffer::new(d, 4 * capacity)?,
            pages,
            surface,
            counter: Buffer::new(d, 1)?,
            alloc: Kernel::new(d, "tsdf_alloc", shaders::TSDF_ALLOC, 3, ALLOC_PUSH, 64)?,
            // Pixels (binding 0) as vec4 texels, rays (1) as scalar texels.
            update: Kernel::specialized(
                d,
                "tsdf_update",
                shaders::TSDF_UPDATE,
                6,
                UPDATE_PUSH,
                64,
                &[],
                1 | scalar_texel_bit(1),
            )?,
            cmds: Commands::new(d)?,
            ctx: ctx.clone(),
            cfg,
            width,
            height,
            capacity,
            page_blocks,
            box_words,
            host_pixels: vec![ProjectivePixel::EMPTY; n],
            host_ranges: vec![[0.0; 2]; n],
            dirty: vec![false; capacity],
            dirty_slots: Vec::new(),
            entries: Vec::new(),
            store_state: None,
        })
    }

    /// The device's name.
    pub fn device_name(&self) -> &str {
        self.ctx.name()
    }

    /// The integration parameters.
    pub fn config(&self) -> &IntegratorConfig {
        &self.cfg
    }

    /// Block capacity of the device's voxel pages.
    pub fn capacity(&self) -> usize {
        self.capacity
    }

    /// Block slots per voxel page (slot `s` is in page `s / page_blocks`).
    pub fn page_blocks(&self) -> usize {
        self.page_blocks
    }

    /// Number of voxel pages (device buffers).
    pub fn pages(&self) -> usize {
        self.pages.len()
    }

    /// Fuses one depth map taken at `T_world_rig` into the device's voxels,
    /// allocating its new blocks in `store` (the CPU-side index: pass the
    /// same store, of at most [`GpuTsdf::capacity`] blocks, every frame).
    /// The store's blocks get `changed` (this frame's epoch) at once and
    /// their voxels and `surface` flags at [`GpuTsdf::read_back`].
    ///
    /// Counters as [`ProjectiveIntegrator`]'s, except that a block the full
    /// store refuses counts once per frame (the twin counts it once per
    /// visit); under [`FullPolicy::Error`] the first such block stops the
    /// frame before any voxel is updated.
    pub fn integrate(
        &mut self,
        store: &mut BlockStore<'_, GPU_BLOCK_SIDE>,
        frame: &DepthFrame<'_>,
        rays: &RayTable<'_>,
        T_world_rig: &Se3,
    ) -> Result<(IntegrationStats, GpuTsdfTimes), GpuTsdfError> {
        self.check_store(store)?;
        let result = self.integrate_frame(store, frame, rays, T_world_rig);
        self.store_state = Some(store.state());
        result
    }

    /// Refuses a store that is not the one the device mirrors: before the
    /// first frame an empty one, after it the store as the last frame left
    /// it.
    fn check_store(&self, store: &BlockStore<'_, GPU_BLOCK_SIDE>) -> Result<(), GpuTsdfError> {
        let same = match self.store_state {
            None => store.state().len == 0,
            Some(state) => store.state() == state,
        };
        if same {
            Ok(())
        } else {
            Err(VkError::BadInput(format!(
                "the block store ({:?}) is not the one the device holds ({:?}): it changed \
                 outside the GPU integration",
                store.state(),
                self.store_state
            ))
            .into())
        }
    }

    /// [`GpuTsdf::integrate`] once the store is known to be the device's.
    fn integrate_frame(
        &mut self,
        store: &mut BlockStore<'_, GPU_BLOCK_SIDE>,
        frame: &DepthFrame<'_>,
        rays: &RayTable<'_>,
        T_world_rig: &Se3,
    ) -> Result<(IntegrationStats, GpuTsdfTimes), GpuTsdfError> {
        if rays.width() != self.width || rays.height() != self.height {
            return Err(TsdfError::SizeMismatch {
                expected: self.width * self.height,
                found: rays.width() * rays.height(),
            }
            .into());
        }
        if store.capacity() > self.capacity {
            return Err(VkError::BadInput(format!(
                "a store of {} blocks for a device buffer of {}",
                store.capacity(),
                self.capacity
            ))
            .into());
        }
        let mut times = GpuTsdfTimes::default();
        let mut stats = IntegrationStats::default();
        let t0 = Instant::now();
        let stamp = store.next_stamp();
        let epoch = store.epoch();
        let pf = {
            let mut twin =
                ProjectiveIntegrator::new(self.cfg, &mut self.host_pixels, &mut self.host_ranges)?;
            twin.prepare::<GPU_BLOCK_SIDE>(frame, rays, T_world_rig, stamp, epoch, &mut stats)?
        };
        let mut reach = 0.0f32;
        for (px, words) in self
            .host_pixels
            .iter()
            .zip(self.pixels.words_mut().chunks_exact_mut(8))
        {
            for (w, x) in words.iter_mut().zip(px.words()) {
                *w = x.to_bits();
            }
            let (segs, count) = pf.segments(px);
            for s in &segs[..count] {
                reach = reach.max(s[1]);
            }
        }
        {
            let words = self.rays.words_mut();
            let cells = rays.columns().iter().chain(rays.rows());
            for (pair, c) in words.chunks_exact_mut(2).zip(cells) {
                pair[0] = c[0].to_bits();
                pair[1] = c[1].to_bits();
            }
        }
        let bbox = self.block_box(&pf, reach)?;
        times.prepare = t0.elapsed().as_secs_f64();

        let t1 = Instant::now();
        self.cmds.fill_zero(&self.flags)?;
        let push = alloc_push(&pf, &bbox);
        self.cmds.dispatch(
            &self.alloc,
            &[&self.pixels, &self.rays, &self.flags],
            &push,
            (self.width * self.height) as u64,
        )?;
        self.cmds.submit()?;
        times.alloc = t1.elapsed().as_secs_f64();

        let t2 = Instant::now();
        let nb = bbox.words();
        let flags = self.flags.words_mut();
        if flags[nb] != 0 {
            return Err(VkError::Unsupported(format!(
                "{} ray samples fell outside the frame's box of blocks",
                flags[nb]
            ))
            .into());
        }
        let [nx, ny, _] = bbox.dims.map(|d| d as usize);
        self.entries.clear();
        for (cell, &flag) in flags[..nb].iter().enumerate() {
            if flag == 0 {
                continue;
            }
            let rel = [cell % nx, (cell / nx) % ny, cell / (nx * ny)];
            let b = [0, 1, 2].map(|a| bbox.min[a] + rel[a] as i32);
            let pos = match store.find_or_insert(b) {
                Ok(p) => p,
                Err(e) if self.cfg.full_policy == FullPolicy::Error => return Err(e.into()),
                Err(_) => {
                    stats.blocks_hit_full += 1;
                    stats.voxels_dropped += BLOCK_VOXELS as u64;
                    continue;
                }
            };
            if let Some(blk) = store.block_mut(pos) {
                blk.changed = epoch;
            }
            self.entries
                .push([pos as u32, b[0] as u32, b[1] as u32, b[2] as u32]);
            if !self.dirty[pos] {
                self.dirty[pos] = true;
                self.dirty_slots.push(pos as u32);
            }
        }
        // Slot order: each page's blocks one run of the list.
        self.entries.sort_unstable_by_key(|e| e[0]);
        for (dst, e) in self.list.words_mut().chunks_exact_mut(4).zip(&self.entries) {
            dst.copy_from_slice(e);
        }
        times.index = t2.elapsed().as_secs_f64();

        let t3 = Instant::now();
        self.counter.words_mut()[0] = 0;
        let mut first = 0usize;
        while first < self.entries.len() {
            let page = self.entries[first][0] as usize / self.page_blocks;
            let count = self.entries[first..]
                .iter()
                .take_while(|e| e[0] as usize / self.page_blocks == page)
                .count();
            let push = update_push(
                &pf,
                count as u32,
                first as u32,
                (page * self.page_blocks) as u32,
            );
            self.cmds.dispatch(
                &self.update,
                &[
                    &self.pixels,
                    &self.rays,
                    &self.list,
                    &self.pages[page],
                    &self.surface,
                    &self.counter,
                ],
                &push,
                (count * 64) as u64,
            )?;
            first += count;
        }
        self.cmds.submit()?;
        stats.voxel_updates = u64::from(self.counter.words_mut()[0]);
        stats.cells_projected = self.entries.len() as u32;
        times.update = t3.elapsed().as_secs_f64();
        Ok((stats, times))
    }

    /// The box of blocks that samples up to `reach` metres from the rig fall in.
    fn block_box(&self, pf: &ProjectiveFrame, reach: f32) -> Result<BlockBox, VkError> {
        let side = box_side(reach, pf.inv_block);
        let min = pf
            .origin
            .map(|o| ((o - reach) * pf.inv_block).floor() as i32 - 1);
        let dims = [side as u32; 3];
        let b = BlockBox { min, dims };
        if b.words() > self.box_words {
            return Err(VkError::BadInput(format!(
                "a reach of {reach} m beyond the configured maximum ray length"
            )));
        }
        Ok(b)
    }

    /// Copies the voxels and surface flags of the blocks changed on the
    /// device since the last read-back into `store` (the store of
    /// [`GpuTsdf::integrate`]); returns how many blocks were copied.
    pub fn read_back(
        &mut self,
        store: &mut BlockStore<'_, GPU_BLOCK_SIDE>,
    ) -> Result<usize, GpuTsdfError> {
        self.check_store(store)?;
        let surface = self.surface.words_mut();
        let mut copied = 0;
        for &slot in &self.dirty_slots {
            let slot = slot as usize;
            self.dirty[slot] = false;
            let Some(blk) = store.block_mut(slot) else {
                continue;
            };
            let Some(page) = self.pages.get_mut(slot / self.page_blocks) else {
                continue;
            };
            let local = slot % self.page_blocks;
            let words = BLOCK_VOXELS * VOXEL_WORDS;
            let src = &page.words_mut()[local * words..(local + 1) * words];
            for (dst, w) in blk
                .voxels
                .iter_mut()
                .flatten()
                .flatten()
                .zip(src.chunks_exact(VOXEL_WORDS))
            {
                *dst = Voxel {
                    distance: f32::from_bits(w[0]),
                    weight: f32::from_bits(w[1]),
                    observations: (w[2] & 0xffff) as u16,
                    stamp: (w[2] >> 16) as u16,
                };
            }
            blk.surface |= surface[slot] != 0;
            copied += 1;
        }
        self.dirty_slots.clear();
        Ok(copied)
    }
}

fn f(v: f32) -> u32 {
    v.to_bits()
}

/// The rotation, row-major, then the origin (12 words).
fn pose_words(pf: &ProjectiveFrame) -> [u32; 12] {
    let r = pf.r_world_rig;
    [
        f(r[0][0]),
        f(r[0][1]),
        f(r[0][2]),
        f(r[1][0]),
        f(r[1][1]),
        f(r[1][2]),
        f(r[2][0]),
        f(r[2][1]),
        f(r[2][2]),
        f(pf.origin[0]),
        f(pf.origin[1]),
        f(pf.origin[2]),
    ]
}

/// Push constants of `tsdf_alloc.comp`.
fn alloc_push(pf: &ProjectiveFrame, b: &BlockBox) -> Vec<u32> {
    let mut p = pose_words(pf).to_vec();
    p.extend(b.min.map(|m| m as u32));
    p.extend(b.dims);
    p.extend([
        f(pf.inv_block),
        f(pf.step),
        f(pf.inv_step),
        f(pf.truncation),
        f(pf.voxel_size),
        pf.carve as u32,
        pf.width,
        pf.height,
    ]);
    p
}

/// Push constants of `tsdf_update.comp` for the `blocks` list entries from
/// `first`, all in the page whose first slot is `page_base`.
fn update_push(pf: &ProjectiveFrame, blocks: u32, first: u32, page_base: u32) -> Vec<u32> {
    let mut p = pose_words(pf).to_vec();
    p.extend([
        pf.width,
        pf.height,
        f(pf.kx),
        f(pf.ky),
        f(pf.y0),
        f(pf.cone2),
        f(pf.fan),
        f(pf.min_t2),
        f(pf.min_along),
        f(pf.max_along),
        f(pf.voxel_size),
        f(pf.truncation),
        f(pf.max_weight),
        u32::from(pf.stamp),
        blocks,
        first,
        page_base,
    ]);
    p
}
