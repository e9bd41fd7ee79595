//! TSDF integrators: turn an equirectangular inverse-depth map and the rig
//! pose into voxel updates.
//!
//! Shared by every strategy (this file): the per-pixel classification
//! ([`RaySample`]), the per-ray voxel update with the paper's distance
//! `d = |P−O| − ((P−O)/|P−O|)·(X−O)`, drop-off weight, running average,
//! weight cap, carving and the full-store policy ([`RayCaster`]).
//! Strategies, one per file, all behind [`Integrator`]:
//! [`SimpleIntegrator`] (one ray per pixel) and [`MergedIntegrator`] (one
//! ray per end voxel, to the mean of its points, weighted by their number).

mod merged;
mod ray_caster;
mod simple;

pub use merged::{MergeSlot, MergedIntegrator};
pub use ray_caster::RayWalk;
pub use simple::SimpleIntegrator;

use super::block::BlockIndex;
use super::block_store::BlockStore;
use super::config::{FullPolicy, IntegratorConfig, Weighting};
use super::error::TsdfError;
use super::frame::{DepthFrame, RayTable};
use super::weight::dropoff_weight;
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
    /// A surface point at `range` metres along `dir` (unit, world frame).
    Surface { dir: [f32; 3], range: f32 },
    /// A free-space ray along `dir` up to the maximum range.
    Clearing { dir: [f32; 3] },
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

/// Visits every pixel in row-major order, classifying it; `f` gets the sample.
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
    for (y, &[sp, cp]) in rays.rows().iter().enumerate() {
        let row = &frame.values[y * w..(y + 1) * w];
        let conf_row = frame.confidence.map(|c| &c[y * w..(y + 1) * w]);
        for (x, (&value, &[sl, cl])) in row.iter().zip(rays.columns()).enumerate() {
            stats.pixels += 1;
            let inv = geo.inv_a + geo.inv_b * value;
            if !inv.is_finite() || inv < 0.0 {
                stats.skipped_invalid += 1;
                continue;
            }
            if let Some(c) = conf_row {
                if !(c[x] >= cfg.min_confidence) {
                    stats.skipped_confidence += 1;
                    continue;
                }
            }
            let dir = geo.rotate([cp * sl, sp, cp * cl]);
            let range = if inv > 0.0 { 1.0 / inv } else { f32::INFINITY };
            let sample = if range > cfg.max_ray_length {
                if cfg.carve && cfg.clear_beyond_max {
                    stats.clearing_rays += 1;
                    RaySample::Clearing { dir }
                } else {
                    stats.skipped_far += 1;
                    continue;
                }
            } else if range < cfg.min_ray_length {
                stats.skipped_short += 1;
                continue;
            } else {
                stats.surface_rays += 1;
                RaySample::Surface { dir, range }
            };
            f(sample, stats)?;
        }
    }
    Ok(())
}

/// Casts rays into a block store with the shared per-voxel update.
pub(crate) struct RayCaster<'c, 's, 'a, const S: usize> {
    store: &'c mut BlockStore<'a, S>,
    cfg: &'s IntegratorConfig,
    stamp: u16,
    cache_block: BlockIndex,
    /// `None`: no cached block; `Some(None)`: the cached block could not be allocated.
    cache_pos: Option<Option<usize>>,
    inv_voxel: f32,
    max_voxels: u32,
}

impl<'c, 's, 'a, const S: usize> RayCaster<'c, 's, 'a, S> {
    pub(crate) fn new(
        store: &'c mut BlockStore<'a, S>,
        cfg: &'s IntegratorConfig,
        stamp: u16,
    ) -> Self {
        let inv_voxel = 1.0 / cfg.voxel_size;
        let len = (cfg.max_ray_length + 2.0 * cfg.truncation) * inv_voxel;
        Self {
            store,
            cfg,
            stamp,
            cache_block: [0; 3],
            cache_pos: None,
            inv_voxel,
            max_voxels: (libm::ceilf(len * 1.7321) as u32).saturating_add(4),
        }
    }

    /// Casts one ray from `origin` along the unit `dir`: to the surface at
    /// `range` (then `clearing` is false) or, clearing, free space up to
    /// `range`. The ray's weight ρ is multiplied by `count` and the voxels'
    /// observation counts grow by `count` (the merged strategy's bundle size).
    #[inline]
    pub(crate) fn cast(
        &mut self,
        origin: [f32; 3],
        dir: [f32; 3],
        range: f32,
        clearing: bool,
        count: u32,
        stats: &mut IntegrationStats,
    ) -> Result<(), TsdfError> {
        let cfg = self.cfg;
        let v = cfg.voxel_size;
        let delta = cfg.truncation;
        let rho = match cfg.weighting {
            Weighting::Constant => 1.0,
            Weighting::InverseSquare => 1.0 / (range * range),
        } * count as f32;
        let obs = count.min(u16::MAX as u32) as u16;
        let (far, near) = if clearing {
            (range, 0.0)
        } else if cfg.carve {
            (range + delta, 0.0)
        } else {
            (range + delta, (range - delta).max(0.0))
        };
        let at = |t: f32| {
            [
                (origin[0] + dir[0] * t) * self.inv_voxel,
                (origin[1] + dir[1] * t) * self.inv_voxel,
                (origin[2] + dir[2] * t) * self.inv_voxel,
            ]
        };
        // From the surface back to the rig, so that fast carving can stop early.
        let walk = RayWalk::new(at(far), at(near), self.max_voxels);
        stats.rays_cast += 1;
        let stop_after = cfg.carving_stop_after;
        let mut collisions: u16 = 0;
        let mut hit_full = false;
        for g in walk {
            let d = if clearing {
                delta
            } else {
                let c = [
                    (g[0] as f32 + 0.5) * v - origin[0],
                    (g[1] as f32 + 0.5) * v - origin[1],
                    (g[2] as f32 + 0.5) * v - origin[2],
                ];
                range - (dir[0] * c[0] + dir[1] * c[1] + dir[2] * c[2])
            };
            let w = dropoff_weight(d, rho, v, delta);
            if w <= 0.0 {
                continue;
            }
            let carving = d >= delta;
            let s = S as i32;
            let b = [g[0].div_euclid(s), g[1].div_euclid(s), g[2].div_euclid(s)];
            if self.cache_pos.is_none() || self.cache_block != b {
                self.cache_block = b;
                self.cache_pos = Some(match self.store.find_or_insert(b) {
                    Ok(p) => Some(p),
                    Err(e) => {
                        if cfg.full_policy == FullPolicy::Error {
                            self.cache_pos = None;
                            return Err(e);
                        }
                        None
                    }
                });
            }
            let Some(Some(pos)) = self.cache_pos else {
                stats.voxels_dropped += 1;
                if !hit_full {
                    hit_full = true;
                    stats.rays_hit_full += 1;
                }
                continue;
            };
            let l = [
                g[0].rem_euclid(s) as usize,
                g[1].rem_euclid(s) as usize,
                g[2].rem_euclid(s) as usize,
            ];
            let Some(voxel) = self.store.block_mut(pos).and_then(|blk| blk.voxel_mut(l)) else {
                continue;
            };
            if stop_after > 0 && carving {
                if voxel.stamp == self.stamp {
                    collisions += 1;
                    if collisions >= stop_after {
                        break;
                    }
                    continue;
                }
                collisions = 0;
            }
            let dd = if d < delta { d } else { delta };
            voxel.update(dd, w, cfg.max_weight, obs, self.stamp);
            stats.voxel_updates += 1;
        }
        Ok(())
    }
}
