//! TSDF integrators: turn an equirectangular inverse-depth map and the rig
//! pose into voxel updates.
//!
//! Shared by every strategy (this file): the per-pixel classification
//! (`RaySample`), the per-ray voxel update with the paper's distance
//! `d = |P−O| − ((P−O)/|P−O|)·(X−O)`, drop-off weight, running average,
//! weight cap, carving and the full-store policy (`RayCaster`).
//! Strategies, one per file, all behind [`Integrator`]:
//! [`SimpleIntegrator`] (one ray per pixel: the reference),
//! [`MergedIntegrator`] (one ray per end voxel, to the mean of its points,
//! weighted by their number: Voxblox's merged integrator, the paper's
//! baseline) and [`HybridIntegrator`] (free space carved lazily cube by
//! cube by projection, then one ray per pixel with fast carving for the
//! rest: the fastest) and [`ProjectiveIntegrator`] (every voxel of the
//! blocks a frame touches projected into its pixels: the CPU twin of the
//! Vulkan integration). [`Strategy`] names them and sizes their scratch.

mod cast;
mod hybrid;
mod merged;
mod projection;
mod projective;
mod ray_caster;
mod simple;
mod strategy;
#[cfg(test)]
mod tests;

pub use hybrid::{HybridIntegrator, FAST_STOP_AFTER};
pub use merged::{MergeSlot, MergedIntegrator};
pub use projection::ProjectivePixel;
pub use projective::{
    for_each_frame_block, update_block, ProjectiveFrame, ProjectiveIntegrator,
    MAX_SAMPLES_PER_SEGMENT,
};
pub use ray_caster::RayWalk;
pub use simple::SimpleIntegrator;
pub use strategy::{Strategy, StrategyScratch};

use super::block::BlockIndex;
#[cfg(test)]
use super::block::{split_global, GlobalVoxelIndex};
use super::block_store::BlockStore;
#[cfg(test)]
use super::config::FullPolicy;
use super::config::{IntegratorConfig, MIN_INCIDENCE_COS};
use super::error::TsdfError;
use super::frame::{DepthFrame, RayTable};
#[cfg(test)]
use super::voxel::Voxel;
use crate::math::Se3;

/// Counters of one integration call.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct IntegrationStats {
    /// Pixels looked at.
    pub pixels: u32,
    /// Pixels that became surface rays.
    pub surface_rays: u32,
    /// Pixels that became clearing rays (beyond the maximum range or at infinity).
    pub clearing_rays: u32,
    /// Pixels skipped: invalid value (NaN, negative inverse depth).
    pub skipped_invalid: u32,
    /// Pixels skipped: confidence below the threshold.
    pub skipped_confidence: u32,
    /// Pixels skipped: shorter than the minimum ray length.
    pub skipped_short: u32,
    /// Pixels skipped: beyond the maximum range with clearing off.
    pub skipped_far: u32,
    /// Rays actually cast (after merging, for the merged strategy).
    pub rays_cast: u32,
    /// Voxel updates performed.
    pub voxel_updates: u64,
    /// Voxel updates dropped because the block store was full.
    pub voxels_dropped: u64,
    /// Rays that met the full store at least once.
    pub rays_hit_full: u32,
    /// Points the merged integrator could not bundle (its table was full)
    /// and cast on their own instead.
    pub merge_overflow: u32,
    /// Blocks the projective strategy (which casts no rays and counts here
    /// instead of in `rays_hit_full`) had updates for but could not allocate.
    pub blocks_hit_full: u32,
    /// Cubes of voxels (whole blocks or parts of one) the projective
    /// strategy carved whole (every voxel `+δ`), one per block they cover.
    pub cells_carved: u32,
    /// Cubes of voxels the projective strategy updated voxel by voxel
    /// (those with at least one update).
    pub cells_projected: u32,
    /// Of [`IntegrationStats::cells_carved`], the whole blocks carved with
    /// one held update ([`Block::carve_all`](crate::tsdf::Block::carve_all),
    /// lazy free space) instead of voxel by voxel.
    pub blocks_carved_whole: u32,
    /// Voxels the rays' walks visited (updated or not).
    pub ray_steps: u64,
}

/// An integration strategy. Every strategy takes the same input and applies
/// the same per-voxel update; they differ in how rays are formed.
pub trait Integrator<const S: usize> {
    /// The parameters in use.
    fn config(&self) -> &IntegratorConfig;

    /// Fuses one depth map taken at `T_world_rig` (rig→world) into `store`.
    /// `rays` must have the depth map's size. On
    /// [`FullPolicy::Error`] a full store stops the frame with
    /// [`TsdfError::StoreFull`] (earlier rays stay integrated).
    fn integrate(
        &mut self,
        store: &mut BlockStore<'_, S>,
        frame: &DepthFrame<'_>,
        rays: &RayTable<'_>,
        T_world_rig: &Se3,
    ) -> Result<IntegrationStats, TsdfError>;
}

/// What one pixel of the depth map contributes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum RaySample {
    /// A surface point at `range` metres along `dir` (unit, world frame),
    /// with the surface normal there (unit, world frame, `normal·dir < 0`)
    /// when it could be estimated.
    Surface {
        dir: [f32; 3],
        range: f32,
        normal: Option<[f32; 3]>,
        guard: f32,
    },
    /// A free-space ray along `dir` up to the maximum range.
    Clearing { dir: [f32; 3], guard: f32 },
}

/// Per-frame constants: the pose in `f32` and the depth decoding.
#[derive(Clone, Copy, Debug)]
pub(crate) struct FrameGeometry {
    /// `R_world_rig`, row-major.
    r: [[f32; 3]; 3],
    /// Rig position in the world, metres.
    pub(crate) origin: [f32; 3],
    inv_a: f32,
    inv_b: f32,
}

impl FrameGeometry {
    pub(crate) fn new(T_world_rig: &Se3, frame: &DepthFrame<'_>) -> Self {
        let m = T_world_rig.rotation.matrix();
        let t = T_world_rig.translation;
        let (inv_a, inv_b) = frame.encoding.affine();
        Self {
            r: [0, 1, 2].map(|i| [0, 1, 2].map(|j| m[(i, j)] as f32)),
            origin: [t.x as f32, t.y as f32, t.z as f32],
            inv_a,
            inv_b,
        }
    }

    #[inline]
    fn rotate(&self, v: [f32; 3]) -> [f32; 3] {
        let r = &self.r;
        [
            r[0][0] * v[0] + r[0][1] * v[1] + r[0][2] * v[2],
            r[1][0] * v[0] + r[1][1] * v[1] + r[1][2] * v[2],
            r[2][0] * v[0] + r[2][1] * v[1] + r[2][2] * v[2],
        ]
    }
}

/// Half-angle (radians) of the cone of one pixel: half its diagonal.
#[inline]
pub(crate) fn pixel_spread(rays: &RayTable<'_>) -> f32 {
    rays.pixel_angle() * core::f32::consts::FRAC_1_SQRT_2
}

/// Checks the sizes of a frame against its ray table.
pub(crate) fn check_sizes(frame: &DepthFrame<'_>, rays: &RayTable<'_>) -> Result<(), TsdfError> {
    let n = rays.width() * rays.height();
    if frame.values.len() != n {
        return Err(TsdfError::SizeMismatch {
            expected: n,
            found: frame.values.len(),
        });
    }
    if let Some(c) = frame.confidence {
        if c.len() != n {
            return Err(TsdfError::SizeMismatch {
                expected: n,
                found: c.len(),
            });
        }
    }
    Ok(())
}

/// Largest relative range step `|Δr|/r` between neighbouring pixels that
/// still counts as the same surface for the normal estimate (a plane at the
/// [`MIN_INCIDENCE_COS`] limit steps about 0.1 per pixel on the default grid).
const MAX_RELATIVE_STEP: f32 = 0.15;

/// Range (metres) of pixel `i` if it is a valid surface point for the
/// normal estimate (finite, within the ray-length limits, confident).
#[inline]
fn neighbour_range(
    cfg: &IntegratorConfig,
    geo: &FrameGeometry,
    frame: &DepthFrame<'_>,
    i: usize,
) -> Option<f32> {
    let value = *frame.values.get(i)?;
    let inv = geo.inv_a + geo.inv_b * value;
    if !(inv.is_finite() && inv > 0.0) {
        return None;
    }
    if let Some(c) = frame.confidence {
        if !(*c.get(i)? >= cfg.min_confidence) {
            return None;
        }
    }
    let r = 1.0 / inv;
    (r >= cfg.min_ray_length && r <= cfg.max_ray_length).then_some(r)
}

/// A tangent of the surface at `p` (range `r`) from the neighbours `a`
/// (before) and `b` (after) along one image axis: the central difference
/// when both belong to the same surface, else the one-sided difference to
/// the one that does.
#[inline]
fn tangent(
    p: [f32; 3],
    r: f32,
    a: Option<([f32; 3], f32)>,
    b: Option<([f32; 3], f32)>,
) -> Option<[f32; 3]> {
    let ok =
        |n: Option<([f32; 3], f32)>| n.filter(|&(_, rn)| (rn - r).abs() <= MAX_RELATIVE_STEP * r);
    match (ok(a), ok(b)) {
        (Some((pa, _)), Some((pb, _))) => Some(sub3(pb, pa)),
        (Some((pa, _)), None) => Some(sub3(p, pa)),
        (None, Some((pb, _))) => Some(sub3(pb, p)),
        (None, None) => None,
    }
}

#[inline]
fn sub3(a: [f32; 3], b: [f32; 3]) -> [f32; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

#[inline]
pub(crate) fn dot3(a: [f32; 3], b: [f32; 3]) -> f32 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// Unit normal (rig frame, facing the rig: `n·ray < 0`) of the surface at
/// pixel `(x, y)` with range `r` along the unit `ray`, from its four
/// neighbours (columns wrap around: the grid spans 360° of longitude);
/// `None` at depth discontinuities and beyond [`MIN_INCIDENCE_COS`].
fn pixel_normal(
    cfg: &IntegratorConfig,
    geo: &FrameGeometry,
    frame: &DepthFrame<'_>,
    rays: &RayTable<'_>,
    pixel: (usize, usize),
    ray: [f32; 3],
    r: f32,
) -> Option<[f32; 3]> {
    normal_from(rays, pixel, ray, r, |i| neighbour_range(cfg, geo, frame, i))
}

/// [`pixel_normal`] with the neighbours' ranges (metres) from `range` of
/// the pixel index `y·W + x` (`None`: not a valid neighbour), so strategies
/// that decode the ranges once share the same estimate.
pub(crate) fn normal_from(
    rays: &RayTable<'_>,
    (x, y): (usize, usize),
    ray: [f32; 3],
    r: f32,
    range: impl Fn(usize) -> Option<f32>,
) -> Option<[f32; 3]> {
    let w = rays.width();
    let h = rays.height();
    let point = |xx: usize, yy: usize| -> Option<([f32; 3], f32)> {
        let rn = range(yy * w + xx)?;
        let d = rays.ray(xx, yy)?;
        Some(([d[0] * rn, d[1] * rn, d[2] * rn], rn))
    };
    let p = [ray[0] * r, ray[1] * r, ray[2] * r];
    let left = wrap_column(x + w - 1, w);
    let right = wrap_column(x + 1, w);
    let tx = tangent(p, r, point(left, y), point(right, y))?;
    let ty = tangent(
        p,
        r,
        if y > 0 { point(x, y - 1) } else { None },
        if y + 1 < h { point(x, y + 1) } else { None },
    )?;
    let n = [
        tx[1] * ty[2] - tx[2] * ty[1],
        tx[2] * ty[0] - tx[0] * ty[2],
        tx[0] * ty[1] - tx[1] * ty[0],
    ];
    let len = libm::sqrtf(dot3(n, n));
    if !(len > 0.0 && len.is_finite()) {
        return None;
    }
    let mut n = n.map(|c| c / len);
    let c = dot3(n, ray);
    if c > 0.0 {
        n = n.map(|v| -v);
    }
    (c.abs() >= MIN_INCIDENCE_COS).then_some(n)
}

/// The fan-out constant `v²/(π·s²)` (m²) of a ray cone of half-angle
/// `spread` (radians) through voxels of edge `v` (metres): an update at
/// distance `t` counts for `max(1, fan/t²)` rays, the pixels in the voxel's
/// solid angle (see [`RayCaster::cast`]).
#[inline]
pub(crate) fn fan_out(v: f32, spread: f32) -> f32 {
    v * v / (core::f32::consts::PI * spread * spread).max(f32::MIN_POSITIVE)
}

/// `i mod w` by comparisons for the usual `i < 2w` (the columns next to a
/// pixel, the grid spanning 360° of longitude): hot loops paid an integer
/// division for each `%`.
#[inline(always)]
pub(crate) fn wrap_column(i: usize, w: usize) -> usize {
    if i < w {
        i
    } else if i - w < w {
        i - w
    } else {
        i % w
    }
}

/// Half-size of the pixel neighbourhood of the silhouette guard.
const GUARD_RADIUS: usize = 1;

/// The nearest range (metres) among the neighbours (within
/// [`GUARD_RADIUS`] pixels) of pixel `(x, y)`
/// (columns wrap), `∞` when none is valid: a ray next to a nearer surface
/// passes within about a pixel of it there (see [`RayCaster::cast`]'s `guard`).
fn nearest_neighbour_range(
    cfg: &IntegratorConfig,
    geo: &FrameGeometry,
    frame: &DepthFrame<'_>,
    rays: &RayTable<'_>,
    (x, y): (usize, usize),
) -> f32 {
    let w = rays.width();
    let h = rays.height();
    let mut best = f32::INFINITY;
    for yy in y.saturating_sub(GUARD_RADIUS)..(y + GUARD_RADIUS + 1).min(h) {
        for dx in (w - GUARD_RADIUS)..(w + GUARD_RADIUS + 1) {
            let xx = wrap_column(x + dx, w);
            if xx == x && yy == y {
                continue;
            }
            if let Some(r) = neighbour_range(cfg, geo, frame, yy * w + xx) {
                best = best.min(r);
            }
        }
    }
    best
}

/// Width (pixels) of the column strips [`for_each_sample`] visits one after
/// the other: neighbouring rays follow each other, so the voxels near the
/// rig that they share stay in the cache.
const STRIP_WIDTH: usize = 16;

/// Visits every pixel, classifying it, strip by strip of [`STRIP_WIDTH`]
/// columns (row-major inside a strip, strips left to right): a fixed order
/// that depends only on the grid. `f` gets the sample.
pub(crate) fn for_each_sample<F>(
    cfg: &IntegratorConfig,
    geo: &FrameGeometry,
    frame: &DepthFrame<'_>,
    rays: &RayTable<'_>,
    stats: &mut IntegrationStats,
    mut f: F,
) -> Result<(), TsdfError>
where
    F: FnMut(RaySample, &mut IntegrationStats) -> Result<(), TsdfError>,
{
    let w = rays.width();
    for x0 in (0..w).step_by(STRIP_WIDTH) {
        let x1 = (x0 + STRIP_WIDTH).min(w);
        for (y, &[sp, cp]) in rays.rows().iter().enumerate() {
            let row = &frame.values[y * w + x0..y * w + x1];
            let conf_row = frame.confidence.map(|c| &c[y * w + x0..y * w + x1]);
            for (i, (&value, &[sl, cl])) in row.iter().zip(&rays.columns()[x0..x1]).enumerate() {
                let x = x0 + i;
                stats.pixels += 1;
                let inv = geo.inv_a + geo.inv_b * value;
                if !inv.is_finite() || inv < 0.0 {
                    stats.skipped_invalid += 1;
                    continue;
                }
                if let Some(c) = conf_row {
                    if !(c[i] >= cfg.min_confidence) {
                        stats.skipped_confidence += 1;
                        continue;
                    }
                }
                let ray = [cp * sl, sp, cp * cl];
                let dir = geo.rotate(ray);
                let range = if inv > 0.0 { 1.0 / inv } else { f32::INFINITY };
                let guard = if cfg.carve {
                    nearest_neighbour_range(cfg, geo, frame, rays, (x, y))
                } else {
                    f32::INFINITY
                };
                let sample = if range > cfg.max_ray_length {
                    if cfg.carve && cfg.clear_beyond_max {
                        stats.clearing_rays += 1;
                        RaySample::Clearing { dir, guard }
                    } else {
                        stats.skipped_far += 1;
                        continue;
                    }
                } else if range < cfg.min_ray_length {
                    stats.skipped_short += 1;
                    continue;
                } else {
                    stats.surface_rays += 1;
                    let normal = if cfg.normal_correction {
                        pixel_normal(cfg, geo, frame, rays, (x, y), ray, range)
                            .map(|n| geo.rotate(n))
                    } else {
                        None
                    };
                    RaySample::Surface {
                        dir,
                        range,
                        normal,
                        guard,
                    }
                };
                f(sample, stats)?;
            }
        }
    }
    Ok(())
}

/// `roundf(x).min(u16::MAX)` as `u16` for finite `x ≥ 0` (half away from
/// zero, as `roundf`), without the libm call: `x − ⌊x⌋` is exact below 2²⁴.
#[inline]
fn round_count(x: f32) -> u16 {
    if x >= u16::MAX as f32 {
        u16::MAX
    } else {
        let r = x as u32;
        (r + (x - r as f32 >= 0.5) as u32) as u16
    }
}

/// Number of entries of [`RayCaster`]'s recent-block cache.
const RECENT_SLOTS: usize = 64;

/// Slot of block `b` in [`RayCaster`]'s recent-block cache.
#[inline]
fn recent_slot(b: BlockIndex) -> usize {
    ((b[0] & 3) | ((b[1] & 3) << 2) | ((b[2] & 3) << 4)) as usize
}

/// Casts rays into a block store with the shared per-voxel update.
pub(crate) struct RayCaster<'c, 's, 'a, const S: usize> {
    store: &'c mut BlockStore<'a, S>,
    cfg: &'s IntegratorConfig,
    stamp: u16,
    /// The one-block cache of the test reference's `voxel_mut`.
    #[cfg(test)]
    cache_block: BlockIndex,
    /// `None`: no cached block; `Some(None)`: the cached block could not be allocated.
    #[cfg(test)]
    cache_pos: Option<Option<usize>>,
    /// Recently used blocks, direct-mapped by the low 2 bits of each block
    /// index component (a 4×4×4 neighbourhood never collides): positions
    /// in the store, `u32::MAX` for an empty slot.
    recent: [(BlockIndex, u32); RECENT_SLOTS],
    inv_voxel: f32,
    max_voxels: u32,
    /// Cone half-angle of one pixel (radians), the cone of every carving update.
    pixel_spread: f32,
    /// Distance from the rig (metres) where [`RayCaster::cast`] stops
    /// carving (0: all the way; the fast strategy's super-rays carve nearer).
    near: f32,
    /// Squared distance from the rig (metres²) below which [`RayCaster::cast`]
    /// leaves voxels alone: another pass updates them (0: none).
    split2: f32,
    /// Along-ray distance in front of the surface (metres, `range − t`)
    /// beyond which [`RayCaster::cast`] leaves carving voxels alone:
    /// another pass carves them (∞: none).
    carve_along_max: f32,
}

impl<'c, 's, 'a, const S: usize> RayCaster<'c, 's, 'a, S> {
    pub(crate) fn new(
        store: &'c mut BlockStore<'a, S>,
        cfg: &'s IntegratorConfig,
        stamp: u16,
        pixel_spread: f32,
    ) -> Self {
        let inv_voxel = 1.0 / cfg.voxel_size;
        let len = (cfg.max_ray_length + 2.0 * cfg.truncation) * inv_voxel;
        Self {
            store,
            cfg,
            stamp,
            #[cfg(test)]
            cache_block: [0; 3],
            #[cfg(test)]
            cache_pos: None,
            recent: [([0; 3], u32::MAX); RECENT_SLOTS],
            inv_voxel,
            max_voxels: (libm::ceilf(len * 1.7321) as u32).saturating_add(4),
            pixel_spread,
            near: 0.0,
            split2: 0.0,
            carve_along_max: f32::INFINITY,
        }
    }

    /// The store's [`BlockStore::find_or_insert`] through the recent-block cache.
    #[inline]
    fn find_or_insert(&mut self, b: BlockIndex) -> Result<usize, TsdfError> {
        let slot = &mut self.recent[recent_slot(b)];
        if slot.1 != u32::MAX && slot.0 == b {
            return Ok(slot.1 as usize);
        }
        let p = self.store.find_or_insert(b)?;
        *slot = (b, p as u32);
        Ok(p)
    }

    /// The voxel at global voxel index `g`, through the one-block cache and
    /// [`RayCaster::find_or_insert`]. `Ok(None)` when its block cannot be
    /// allocated under [`FullPolicy::Skip`] (counted in `stats`: the voxel
    /// as dropped, the ray once as having hit a full store via `hit_full`);
    /// `Err` under [`FullPolicy::Error`].
    #[cfg(test)]
    #[inline]
    fn voxel_mut(
        &mut self,
        g: GlobalVoxelIndex,
        stats: &mut IntegrationStats,
        hit_full: &mut bool,
    ) -> Result<Option<&mut Voxel>, TsdfError> {
        let (b, l) = split_global::<S>(g);
        if self.cache_pos.is_none() || self.cache_block != b {
            self.cache_block = b;
            self.cache_pos = Some(match self.find_or_insert(b) {
                Ok(p) => Some(p),
                Err(e) => {
                    if self.cfg.full_policy == FullPolicy::Error {
                        self.cache_pos = None;
                        return Err(e);
                    }
                    None
                }
            });
        }
        let Some(Some(pos)) = self.cache_pos else {
            stats.voxels_dropped += 1;
            if !*hit_full {
                *hit_full = true;
                stats.rays_hit_full += 1;
            }
            return Ok(None);
        };
        let epoch = self.store.epoch();
        Ok(self.store.block_mut(pos).and_then(|blk| {
            blk.changed = epoch;
            blk.materialise();
            blk.voxel_mut(l)
        }))
    }

    /// The point `origin + t·dir` (world frame, metres) in voxel units, as
    /// [`RayWalk`] takes its ends.
    #[inline]
    fn voxel_point(&self, origin: [f32; 3], dir: [f32; 3], t: f32) -> [f32; 3] {
        [
            (origin[0] + dir[0] * t) * self.inv_voxel,
            (origin[1] + dir[1] * t) * self.inv_voxel,
            (origin[2] + dir[2] * t) * self.inv_voxel,
        ]
    }

    /// Sets where the next [`RayCaster::cast`]s stop carving (metres from
    /// the rig, ≥ 0).
    #[inline]
    pub(crate) fn set_near(&mut self, near: f32) {
        self.near = near;
    }

    /// Leaves the carving voxels farther than `along` metres in front of
    /// the surface (`range − t > along`) of the next [`RayCaster::cast`]s
    /// to another pass (∞: none).
    #[inline]
    pub(crate) fn leave_far_carving(&mut self, along: f32) {
        self.carve_along_max = along;
    }

    /// Leaves the voxels whose centres lie nearer than `split` metres to
    /// the rig to another pass: the next [`RayCaster::cast`]s update only
    /// voxels at `|X−O| ≥ split`, and walk no nearer than the returned
    /// distance (metres, `split − 2v`): a ray ending before it updates
    /// nothing (its last voxel's centre lies within `√3·v/2` of its end).
    #[inline]
    pub(crate) fn leave_near(&mut self, split: f32) -> f32 {
        self.split2 = split * split;
        self.near = self.near.max(split - 2.0 * self.cfg.voxel_size);
        self.near
    }
}
