//! The projective strategy: every voxel of the blocks a frame touches is
//! projected into the depth map and updated from its pixels. The CPU twin
//! of the Vulkan integration (`omnislam_vulkan::tsdf`), written as three
//! steps that the GPU kernels repeat operation for operation:
//!
//! 1. [`ProjectiveIntegrator::prepare`] (CPU on both paths): every pixel's
//!    range, silhouette guard, tangent plane and weight ρ
//!    ([`ProjectivePixel`], the hybrid strategy's phases 1 and 2, what the
//!    simple strategy's ray of that pixel uses), and the frame's constants
//!    ([`ProjectiveFrame`]);
//! 2. [`for_each_frame_block`] (kernel `tsdf_alloc`): the blocks of the
//!    frame, those that each pixel's ray passes through where it may
//!    update a voxel, sampled every voxel length along the ray;
//! 3. [`update_block`] (kernel `tsdf_update`): every voxel of those blocks
//!    from the four pixels around its direction, as the hybrid strategy's
//!    `Fuser::project_cell` updates the voxels it projects (without bulk
//!    carving and without the split): each pixel whose cone (half a pixel
//!    diagonal) holds the voxel centre gives the update its ray would (the
//!    same distance `d`, tangent plane, drop-off weight, `max(1, fan/t²)`
//!    fan-out, observation count, silhouette guard and carving rule as the
//!    simple strategy's [`RayCaster::cast`](super::RayCaster)); the
//!    pixels' updates are combined into one running-average update (the
//!    weighted mean of their distances, the sum of weights and of
//!    observations).
//!
//! What differs from the simple strategy: a voxel is updated once per
//! frame with the combined update of its pixels instead of once per ray
//! that crosses it and holds its centre in its cone (the same weight and
//! observations in sum, the mean distance instead of a sequence of
//! running averages), only from the four pixels around its direction, and
//! only in the blocks of step 2: a voxel whose centre lies in a pixel's
//! cone in a block that no sampled ray point falls in is not updated. No
//! lazy free space (every voxel is written). Deterministic: the result
//! does not depend on the order in which blocks are updated.

use super::hybrid::HybridIntegrator;
use super::projection::{pixel_sums, Projection, ProjectivePixel, VoxelUpdate};
use super::{
    check_sizes, dot3, fan_out, pixel_spread, FrameGeometry, IntegrationStats, Integrator,
};
use crate::math::{floor_f32, Se3};
use crate::tsdf::block::{Block, BlockIndex};
use crate::tsdf::block_store::BlockStore;
use crate::tsdf::config::{FullPolicy, IntegratorConfig};
use crate::tsdf::error::TsdfError;
use crate::tsdf::frame::{DepthFrame, RayTable};

/// Most samples [`for_each_frame_block`] takes along one segment of a ray
/// (a guard against absurd input: 30 m at 1 cm is 3 000).
pub const MAX_SAMPLES_PER_SEGMENT: u32 = 1 << 16;

/// The constants of one frame of the projective strategy (world frame,
/// metres), what the Vulkan kernels take as push constants.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ProjectiveFrame {
    /// `R_world_rig`, row-major.
    pub r_world_rig: [[f32; 3]; 3],
    /// Rig position in the world.
    pub origin: [f32; 3],
    /// Depth-map columns `W` and rows `H`.
    pub width: u32,
    /// Rows `H`.
    pub height: u32,
    /// Columns per radian of longitude, `W/2π`.
    pub kx: f32,
    /// Rows per radian of latitude.
    pub ky: f32,
    /// Row of latitude 0, `(H−1)/2`.
    pub y0: f32,
    /// Squared half-angle (radians²) of a pixel's cone.
    pub cone2: f32,
    /// `v²/(π·s²)` (m²): an update at distance `t` counts for `max(1, fan/t²)` rays.
    pub fan: f32,
    /// Smallest `t²` (m²) of the fan-out (`v²/4`).
    pub min_t2: f32,
    /// Smallest along-ray distance `range − t` that updates, `−(δ + v)`.
    pub min_along: f32,
    /// Largest along-ray distance that updates (∞ when carving, `δ + v` without).
    pub max_along: f32,
    /// Voxel size `v`.
    pub voxel_size: f32,
    /// Truncation `δ`.
    pub truncation: f32,
    /// Cap on a voxel's weight.
    pub max_weight: f32,
    /// `1/(S·v)`: world coordinates to block coordinates.
    pub inv_block: f32,
    /// Spacing of the samples along a ray in [`for_each_frame_block`]
    /// (`v`) and its inverse.
    pub step: f32,
    /// `1/step`.
    pub inv_step: f32,
    /// Free space is carved ([`IntegratorConfig::carve`]).
    pub carve: bool,
    /// The frame's stamp ([`BlockStore::next_stamp`]).
    pub stamp: u16,
    /// The store's epoch of this frame ([`BlockStore::epoch`]).
    pub epoch: u32,
}

impl ProjectiveFrame {
    /// The projection of the frame (the hybrid strategy's).
    fn projection(&self) -> Projection {
        Projection {
            r: self.r_world_rig,
            origin: self.origin,
            width: self.width as usize,
            height: self.height as usize,
            kx: self.kx,
            ky: self.ky,
            y0: self.y0,
            tan_edge: f32::INFINITY,
        }
    }

    /// The segments `[t0, t1]` (metres from the rig along the pixel's ray)
    /// where pixel `px` may update a voxel, and how many (0…2): for a
    /// surface pixel its truncation band, from `max(band, δ) + v` in front
    /// of the surface to `δ + v` behind it, and with carving the free space
    /// from the rig up to its carve limit (one segment when they meet); for
    /// a clearing pixel the free space up to its carve limit.
    pub fn segments(&self, px: &ProjectivePixel) -> ([[f32; 2]; 2], usize) {
        let mut out = [[0.0f32; 2]; 2];
        let (v, delta) = (self.voxel_size, self.truncation);
        if px.range == f32::NEG_INFINITY {
            return (out, 0);
        }
        if px.range == f32::INFINITY {
            if self.carve && px.carve_limit > 0.0 {
                out[0] = [0.0, px.carve_limit];
                return (out, 1);
            }
            return (out, 0);
        }
        let t1 = px.range + (delta + v);
        let from = if px.band > delta { px.band } else { delta };
        let b0 = px.range - (from + v);
        let b0 = if b0 > 0.0 { b0 } else { 0.0 };
        if self.carve && px.carve_limit > 0.0 {
            let c1 = if px.carve_limit < t1 {
                px.carve_limit
            } else {
                t1
            };
            if c1 >= b0 {
                out[0] = [0.0, t1];
                return (out, 1);
            }
            out[0] = [0.0, c1];
            out[1] = [b0, t1];
            return (out, 2);
        }
        out[0] = [b0, t1];
        (out, 1)
    }
}

impl ProjectivePixel {
    /// The pixel as the Vulkan kernels read it (8 floats): range, carve
    /// limit, band, `q`, normal (3, rig frame), ρ.
    pub fn words(&self) -> [f32; 8] {
        [
            self.range,
            self.carve_limit,
            self.band,
            self.q,
            self.n[0],
            self.n[1],
            self.n[2],
            self.rho,
        ]
    }
}

/// `R·v` for row-major `r`, in the order the kernels compute it.
#[inline(always)]
fn rotate(r: &[[f32; 3]; 3], v: [f32; 3]) -> [f32; 3] {
    [
        r[0][0] * v[0] + r[0][1] * v[1] + r[0][2] * v[2],
        r[1][0] * v[0] + r[1][1] * v[1] + r[1][2] * v[2],
        r[2][0] * v[0] + r[2][1] * v[1] + r[2][2] * v[2],
    ]
}

/// Visits the blocks of a frame (step 2 of the module documentation): for
/// every pixel (row-major), the block of each sample `O + t·dir` of its
/// [`ProjectiveFrame::segments`] at `t = t0 + k·step` (`k = 0…⌈(t1 −
/// t0)/step⌉`, the last clamped to `t1`, at most
/// [`MAX_SAMPLES_PER_SEGMENT`] + 1), each block once per run of equal
/// blocks along a ray (a block may be visited several times in all).
/// Only additions, multiplications and floors: the Vulkan kernel finds the
/// same blocks. `f` gets the block indices; its first error stops the walk.
/// `pixels` holds the `W·H` pixels of [`ProjectiveIntegrator::prepare`]
/// (row-major); a shorter slice ends the walk at its end.
pub fn for_each_frame_block<E>(
    pf: &ProjectiveFrame,
    pixels: &[ProjectivePixel],
    rays: &RayTable<'_>,
    mut f: impl FnMut(BlockIndex) -> Result<(), E>,
) -> Result<(), E> {
    let w = rays.width();
    let o = pf.origin;
    for (y, &[sp, cp]) in rays.rows().iter().enumerate() {
        for (x, &[sl, cl]) in rays.columns().iter().enumerate() {
            let Some(px) = pixels.get(y * w + x) else {
                return Ok(());
            };
            let (segs, count) = pf.segments(px);
            if count == 0 {
                continue;
            }
            let dir = rotate(&pf.r_world_rig, [cp * sl, sp, cp * cl]);
            let mut last: Option<BlockIndex> = None;
            for &[t0, t1] in &segs[..count] {
                let k_max = libm::ceilf((t1 - t0) * pf.inv_step);
                let k_max = if k_max < MAX_SAMPLES_PER_SEGMENT as f32 {
                    k_max as u32
                } else {
                    MAX_SAMPLES_PER_SEGMENT
                };
                for k in 0..=k_max {
                    let t = t0 + k as f32 * pf.step;
                    let t = if t < t1 { t } else { t1 };
                    let b = [0, 1, 2].map(|a| floor_f32((o[a] + dir[a] * t) * pf.inv_block) as i32);
                    if last != Some(b) {
                        last = Some(b);
                        f(b)?;
                    }
                }
            }
        }
    }
    Ok(())
}

/// Updates every voxel of `block` from its pixels (step 3 of the module
/// documentation) with the frame's stamp, and marks the block as changed
/// in the frame's epoch (and as holding a surface when a voxel gets a
/// negative distance). Writes out any carve the block holds first.
/// `pixels` holds the `W·H` pixels of [`ProjectiveIntegrator::prepare`]
/// (row-major; a pixel past its end adds nothing). Returns the number of
/// voxels updated.
pub fn update_block<const S: usize>(
    pf: &ProjectiveFrame,
    pixels: &[ProjectivePixel],
    rays: &RayTable<'_>,
    block: &mut Block<S>,
) -> u32 {
    let proj = pf.projection();
    let (v, delta) = (pf.voxel_size, pf.truncation);
    let update = VoxelUpdate {
        cone2: pf.cone2,
        min_along: pf.min_along,
        max_along: pf.max_along,
        fan: pf.fan,
        min_t2: pf.min_t2,
        voxel: v,
        truncation: delta,
    };
    let o = pf.origin;
    let s = S as i32;
    let b = block.index;
    block.materialise();
    block.changed = pf.epoch;
    let (columns, rows) = (rays.columns(), rays.rows());
    let mut updated = 0u32;
    let mut negative = false;
    for (k, plane) in block.voxels.iter_mut().enumerate() {
        for (j, row) in plane.iter_mut().enumerate() {
            for (i, voxel) in row.iter_mut().enumerate() {
                let g = [
                    b[0] * s + i as i32,
                    b[1] * s + j as i32,
                    b[2] * s + k as i32,
                ];
                let cw = [0, 1, 2].map(|a| (g[a] as f32 + 0.5) * v - o[a]);
                let c = proj.to_rig(cw);
                let t2 = dot3(c, c);
                let hz2 = c[0] * c[0] + c[2] * c[2];
                let (col, row) = proj.pixel_coords(c, libm::sqrtf(hz2));
                let (sw, swd, so) = pixel_sums(&update, c, t2, col, row, pixels, columns, rows);
                if sw > 0.0 {
                    let d = swd / sw;
                    negative |= d < 0.0;
                    let obs = if so < u16::MAX as u32 {
                        so as u16
                    } else {
                        u16::MAX
                    };
                    voxel.update(d, sw, pf.max_weight, obs, pf.stamp);
                    updated += 1;
                }
            }
        }
    }
    block.surface |= negative;
    updated
}

/// The projective strategy (module documentation) over caller storage:
/// `pixels` and `ranges`, at least `W·H` each
/// ([`ProjectiveIntegrator::scratch_len`]).
pub struct ProjectiveIntegrator<'m> {
    cfg: IntegratorConfig,
    pixels: &'m mut [ProjectivePixel],
    ranges: &'m mut [[f32; 2]],
}

impl<'m> ProjectiveIntegrator<'m> {
    /// Length of each scratch slice for frames of `width × height` pixels.
    pub const fn scratch_len(width: usize, height: usize) -> usize {
        width * height
    }

    /// A projective integrator with `cfg` (validated).
    pub fn new(
        cfg: IntegratorConfig,
        pixels: &'m mut [ProjectivePixel],
        ranges: &'m mut [[f32; 2]],
    ) -> Result<Self, TsdfError> {
        cfg.validate()?;
        Ok(Self {
            cfg,
            pixels,
            ranges,
        })
    }

    /// The pixels of the last [`ProjectiveIntegrator::prepare`] (`W·H`, row-major).
    pub fn pixels(&self) -> &[ProjectivePixel] {
        self.pixels
    }

    /// Step 1: classifies the pixels of `frame` (counted in `stats`) and
    /// returns the frame's constants, for a frame of `store` started with
    /// `stamp` ([`BlockStore::next_stamp`]) in `epoch`
    /// ([`BlockStore::epoch`]) and blocks of `S³` voxels.
    pub fn prepare<const S: usize>(
        &mut self,
        frame: &DepthFrame<'_>,
        rays: &RayTable<'_>,
        T_world_rig: &Se3,
        stamp: u16,
        epoch: u32,
        stats: &mut IntegrationStats,
    ) -> Result<ProjectiveFrame, TsdfError> {
        check_sizes(frame, rays)?;
        let (w, h) = (rays.width(), rays.height());
        let n = w * h;
        for len in [self.pixels.len(), self.ranges.len()] {
            if len < n {
                return Err(TsdfError::ScratchTooSmall {
                    needed: n,
                    provided: len,
                });
            }
        }
        let cfg = self.cfg;
        let geo = FrameGeometry::new(T_world_rig, frame);
        {
            let mut hybrid =
                HybridIntegrator::new(cfg, &mut self.pixels[..n], &mut self.ranges[..n])?;
            hybrid.decode_ranges(&geo, frame, n);
            hybrid.classify_pixels(&geo, frame, rays, stats);
        }
        let proj = Projection::new(T_world_rig, geo.origin, rays);
        let (v, delta) = (cfg.voxel_size, cfg.truncation);
        let spread = pixel_spread(rays);
        Ok(ProjectiveFrame {
            r_world_rig: proj.r,
            origin: proj.origin,
            width: w as u32,
            height: h as u32,
            kx: proj.kx,
            ky: proj.ky,
            y0: proj.y0,
            cone2: spread * spread,
            fan: fan_out(v, spread),
            min_t2: 0.25 * v * v,
            min_along: -(delta + v),
            max_along: if cfg.carve { f32::INFINITY } else { delta + v },
            voxel_size: v,
            truncation: delta,
            max_weight: cfg.max_weight,
            inv_block: 1.0 / (S as f32 * v),
            step: v,
            inv_step: 1.0 / v,
            carve: cfg.carve,
            stamp,
            epoch,
        })
    }
}

impl<const S: usize> Integrator<S> for ProjectiveIntegrator<'_> {
    fn config(&self) -> &IntegratorConfig {
        &self.cfg
    }

    /// Steps 1–3 of the module documentation. Blocks that cannot be
    /// allocated are counted in [`IntegrationStats::blocks_hit_full`] and
    /// their `S³` voxels in [`IntegrationStats::voxels_dropped`] (once per
    /// visit: an upper bound) under [`FullPolicy::SkipAndCount`]; under
    /// [`FullPolicy::Error`] the first one stops the frame before any voxel
    /// is updated (the blocks allocated so far stay).
    fn integrate(
        &mut self,
        store: &mut BlockStore<'_, S>,
        frame: &DepthFrame<'_>,
        rays: &RayTable<'_>,
        T_world_rig: &Se3,
    ) -> Result<IntegrationStats, TsdfError> {
        let mut stats = IntegrationStats::default();
        check_sizes(frame, rays)?;
        let stamp = store.next_stamp();
        let epoch = store.epoch();
        let pf = self.prepare::<S>(frame, rays, T_world_rig, stamp, epoch, &mut stats)?;
        let n = rays.width() * rays.height();
        let pixels = &self.pixels[..n];
        let policy = self.cfg.full_policy;
        for_each_frame_block(&pf, pixels, rays, |b| {
            match store.find_or_insert(b) {
                Ok(p) => {
                    if let Some(blk) = store.block_mut(p) {
                        blk.changed = epoch;
                    }
                }
                Err(e) if policy == FullPolicy::Error => return Err(e),
                Err(_) => {
                    stats.blocks_hit_full += 1;
                    stats.voxels_dropped += (S * S * S) as u64;
                }
            }
            Ok(())
        })?;
        for blk in store.blocks_mut() {
            if blk.changed == epoch {
                stats.voxel_updates += update_block(&pf, pixels, rays, blk) as u64;
                stats.cells_projected += 1;
            }
        }
        Ok(stats)
    }
}
