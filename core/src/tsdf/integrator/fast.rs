//! The fast strategy: one ray per valid pixel, as the simple one, with
//! per-frame de-duplication of carving (Voxblox's "fast" integrator idea)
//! and a per-frame range buffer for the neighbourhood tests.

use super::{
    check_sizes, pixel_spread, wrap_column, FrameGeometry, IntegrationStats, Integrator, RayCaster,
    GUARD_RADIUS, STRIP_WIDTH,
};
use crate::math::Se3;
use crate::tsdf::block_store::BlockStore;
use crate::tsdf::config::IntegratorConfig;
use crate::tsdf::error::TsdfError;
use crate::tsdf::frame::{DepthFrame, RayTable};

/// Consecutive collisions after which a fast ray stops when
/// [`IntegratorConfig::carving_stop_after`] is 0. At 1, voxels next to a
/// grazing silhouette were never updated (rays stopped on their
/// neighbours' carving) and the sphere of the watertight test had 37 of
/// 8823 edges open (14 at 2, none at 3); 3 costs 1.3–1.6× of 1's time
/// (`omnislam bench tsdf --frames 6 --voxels 0.15 --strategies fast
/// --carving-stop-after N`: 313–325 ms at 1, 399–522 ms at 3, merged
/// 635 ms, same run).
pub const FAST_STOP_AFTER: u16 = 3;

/// Casts a ray from the rig position to every valid pixel's point, like
/// [`SimpleIntegrator`](super::SimpleIntegrator), with the same per-voxel
/// update (distance, drop-off weight, cones, silhouette guard), but:
///
/// * every pixel's range is decoded once per frame into the caller's
///   scratch buffer, from which the normal and the silhouette guard are read;
/// * carving is de-duplicated within a frame (fast carving, see
///   [`IntegratorConfig::carving_stop_after`]; [`FAST_STOP_AFTER`] when that
///   is 0): rays are cast from the surface back to the rig, a carving update
///   of a voxel (in the ray's cone) already updated in this frame is
///   skipped, and the ray stops after that many such voxels in a row. Every
///   voxel within the truncation band of a ray is updated as in the simple
///   strategy (the band is never skipped);
/// * near the rig, pixel rays stop at `T0 = v/(4·spread)` (v the voxel
///   size, spread the half-angle of a pixel's cone: 5.4 m at v = 0.15 m on
///   the 640×160 grid) and super-rays carve the rest: level `j` stands for
///   an aligned block of `2^j × 2^j` pixels (`j` = 1…6, as the grid size
///   allows), casts from the block's centre direction with the block's cone
///   (half-angle `2^j·spread`), weight (the sum of its pixels' ρ) and
///   observation count (`4^j` pixels), and carves `[T0/2^j, T0/2^(j−1))`,
///   where its cone is at most v/2 wide, so that its centre line crosses
///   every voxel whose centre lies in the cone. A block carves only when
///   every pixel of it and of its 8 neighbouring blocks carves that whole
///   segment itself (no surface within `4δ + 2v` of the segment, no nearer
///   neighbour within the silhouette guard, no invalid pixel); otherwise
///   the finer level (down to the pixels) carves it.
///
/// What is lost against the simple strategy: a voxel is carved about once
/// per frame instead of by every pixel cone holding it (free-space weight
/// and observation counts grow more slowly), and voxels between a stopped
/// ray and the rig that no other ray updates miss this frame's carving.
/// Deterministic (fixed pixel, then block order).
pub struct FastIntegrator<'m> {
    cfg: IntegratorConfig,
    ranges: &'m mut [f32],
}

/// Super-ray segments end where a block's cone is `2v/SUPER_CONE_FACTOR`
/// wide (v the voxel size): 4 keeps it within v/2 of the centre line.
const SUPER_CONE_FACTOR: f32 = 4.0;

/// Coarsest super-ray level: blocks of `2^MAX_LEVEL` pixels a side.
const MAX_LEVEL: usize = 6;

impl<'m> FastIntegrator<'m> {
    /// Length of the scratch buffer for frames of `width × height` pixels.
    pub const fn scratch_len(width: usize, height: usize) -> usize {
        4 * width * height
    }

    /// A fast integrator with `cfg` (validated) over the scratch buffer
    /// `ranges` (at least [`FastIntegrator::scratch_len`] elements for the
    /// frames' size; checked by [`Integrator::integrate`]).
    pub fn new(cfg: IntegratorConfig, ranges: &'m mut [f32]) -> Result<Self, TsdfError> {
        cfg.validate()?;
        Ok(Self {
            cfg: with_fast_stop(cfg),
            ranges,
        })
    }
}

/// `cfg` with the fast strategy's stop count: [`FAST_STOP_AFTER`] where
/// [`IntegratorConfig::carving_stop_after`] is 0 (also the rays of the
/// hybrid strategy).
pub(crate) fn with_fast_stop(mut cfg: IntegratorConfig) -> IntegratorConfig {
    if cfg.carving_stop_after == 0 {
        cfg.carving_stop_after = FAST_STOP_AFTER;
    }
    cfg
}

/// The simple strategy's normal estimate ([`super::normal_from`]) at pixel
/// `(x, y)` of range `r` along `ray`, from the decoded `ranges` (∞ = not a
/// valid neighbour).
fn normal_from_ranges(
    ranges: &[f32],
    rays: &RayTable<'_>,
    pixel: (usize, usize),
    ray: [f32; 3],
    r: f32,
) -> Option<[f32; 3]> {
    super::normal_from(rays, pixel, ray, r, |i| {
        ranges.get(i).copied().filter(|rn| rn.is_finite())
    })
}

impl<const S: usize> Integrator<S> for FastIntegrator<'_> {
    fn config(&self) -> &IntegratorConfig {
        &self.cfg
    }

    fn integrate(
        &mut self,
        store: &mut BlockStore<'_, S>,
        frame: &DepthFrame<'_>,
        rays: &RayTable<'_>,
        T_world_rig: &Se3,
    ) -> Result<IntegrationStats, TsdfError> {
        check_sizes(frame, rays)?;
        let w = rays.width();
        let h = rays.height();
        let n = w * h;
        let needed = Self::scratch_len(w, h);
        if self.ranges.len() < needed {
            return Err(TsdfError::ScratchTooSmall {
                needed,
                provided: self.ranges.len(),
            });
        }
        let cfg = self.cfg;
        let geo = FrameGeometry::new(T_world_rig, frame);
        let delta = cfg.truncation;
        let v = cfg.voxel_size;
        let spread = pixel_spread(rays);
        let (ranges, rest) = self.ranges.split_at_mut(n);
        let (limits, pyramid) = rest.split_at_mut(n);
        // Pass 1: the range of every pixel that is a valid surface point
        // (finite, confident, within the ray-length limits), ∞ otherwise.
        for (i, (r, &value)) in ranges.iter_mut().zip(frame.values).enumerate() {
            let inv = geo.inv_a + geo.inv_b * value;
            let conf_ok = match frame.confidence {
                Some(c) => c.get(i).is_some_and(|&c| c >= cfg.min_confidence),
                None => true,
            };
            *r = if inv.is_finite() && inv > 0.0 && conf_ok {
                let range = 1.0 / inv;
                if range >= cfg.min_ray_length && range <= cfg.max_ray_length {
                    range
                } else {
                    f32::INFINITY
                }
            } else {
                f32::INFINITY
            };
        }
        let ranges = &*ranges;
        let guard_at = |x: usize, y: usize| -> f32 {
            let mut best = f32::INFINITY;
            let y0 = y.saturating_sub(GUARD_RADIUS);
            let y1 = (y + GUARD_RADIUS + 1).min(h);
            for yy in y0..y1 {
                let row = &ranges[yy * w..yy * w + w];
                for dx in (w - GUARD_RADIUS)..(w + GUARD_RADIUS + 1) {
                    let xx = wrap_column(x + dx, w);
                    if xx == x && yy == y {
                        continue;
                    }
                    best = best.min(row[xx]);
                }
            }
            best
        };
        // What a pixel casts: its range (`None`: nothing) and whether it clears.
        let classify = |i: usize| -> Option<(f32, bool)> {
            let inv = geo.inv_a + geo.inv_b * frame.values[i];
            if !inv.is_finite() || inv < 0.0 {
                return None;
            }
            if let Some(c) = frame.confidence {
                if !(c[i] >= cfg.min_confidence) {
                    return None;
                }
            }
            let range = if inv > 0.0 { 1.0 / inv } else { f32::INFINITY };
            if range > cfg.max_ray_length {
                (cfg.carve && cfg.clear_beyond_max).then_some((cfg.max_ray_length, true))
            } else if range < cfg.min_ray_length {
                None
            } else {
                Some((range, false))
            }
        };
        // Super-ray levels: level j ≥ 1 stands for blocks of 2^j × 2^j
        // pixels and carves [T0/2^j, T0/2^(j−1)) (the coarsest level down to
        // the rig), where a block's cone is at most v/2 wide: its centre
        // line crosses every voxel whose centre lies in the cone.
        let mut levels = 0usize;
        if cfg.carve {
            while levels < MAX_LEVEL
                && w % (2 << levels) == 0
                && h % (2 << levels) == 0
                && w >> (levels + 1) >= 3
            {
                levels += 1;
            }
        }
        let t0 = v / (SUPER_CONE_FACTOR * spread);
        let top = |j: usize| t0 / (1u32 << (j - 1)) as f32;
        // Per pixel: how far from the rig it carves with `+δ` for certain
        // (`limits`, metres; 0 when it casts nothing) and its weight ρ.
        if levels > 0 {
            for y in 0..h {
                for x in 0..w {
                    let i = y * w + x;
                    limits[i] = match classify(i) {
                        None => 0.0,
                        Some((r, clearing)) => {
                            let g = guard_at(x, y) - delta;
                            let end = if clearing {
                                r
                            } else {
                                r - 4.0 * delta - 2.0 * v
                            };
                            end.min(g).max(0.0)
                        }
                    };
                }
            }
            // Level j: min limit and ρ sum of each block, then the min over
            // its 3×3 neighbourhood of blocks (a super cone reaches past its
            // block's edges).
            let mut off = 0usize;
            for j in 1..=levels {
                let (bw, bh) = (w >> j, h >> j);
                let m = bw * bh;
                let (done, cur) = pyramid.split_at_mut(off);
                let prev_off = off.wrapping_sub(3 * (4 * m));
                for by in 0..bh {
                    for bx in 0..bw {
                        let (mut lim, mut rho) = (f32::INFINITY, 0.0f32);
                        for (cy, cx) in [(0, 0), (0, 1), (1, 0), (1, 1)] {
                            let (px, py) = (2 * bx + cx, 2 * by + cy);
                            let (l, r) = if j == 1 {
                                let i = py * w + px;
                                let r = classify(i).map_or(0.0, |(r, _)| cfg.weighting.rho(r));
                                (limits[i], r)
                            } else {
                                let pw = w >> (j - 1);
                                let k = py * pw + px;
                                (done[prev_off + k], done[prev_off + 4 * m + k])
                            };
                            lim = lim.min(l);
                            rho += r;
                        }
                        cur[by * bw + bx] = lim;
                        cur[m + by * bw + bx] = rho;
                    }
                }
                for by in 0..bh {
                    for bx in 0..bw {
                        let mut lim = f32::INFINITY;
                        for yy in by.saturating_sub(1)..(by + 2).min(bh) {
                            for dx in [bw - 1, 0, 1] {
                                lim = lim.min(cur[yy * bw + (bx + dx) % bw]);
                            }
                        }
                        cur[2 * m + by * bw + bx] = lim;
                    }
                }
                off += 3 * m;
            }
        }
        let pyramid = &*pyramid;
        // Level j's arrays: (offset of its dilated limits, of its ρ sums, width).
        let level = |j: usize| -> (usize, usize, usize) {
            let mut off = 0usize;
            for k in 1..j {
                off += 3 * ((w >> k) * (h >> k));
            }
            let m = (w >> j) * (h >> j);
            (off + 2 * m, off + m, w >> j)
        };
        let mut dilated = [(0usize, 0usize, 0usize); MAX_LEVEL + 1];
        for (j, d) in dilated.iter_mut().enumerate().skip(1).take(levels) {
            *d = level(j);
        }
        // Where a ray of level `j` (0: a pixel) at pixel (x, y) stops: the top
        // of the first coarser level whose block there is valid, else 0.
        let bottom = |j: usize, x: usize, y: usize| -> f32 {
            for (k, &(d, _, bw)) in dilated.iter().enumerate().take(levels + 1).skip(j + 1) {
                let t = top(k);
                if pyramid[d + (y >> k) * bw + (x >> k)] >= t {
                    return t;
                }
            }
            0.0
        };
        let stamp = store.next_stamp();
        let mut caster = RayCaster::new(store, &cfg, stamp, spread);
        let mut stats = IntegrationStats::default();
        // Pass 2: pixels strip by strip, as the other strategies visit them.
        for x0 in (0..w).step_by(STRIP_WIDTH) {
            let x1 = (x0 + STRIP_WIDTH).min(w);
            for (y, &[sp, cp]) in rays.rows().iter().enumerate() {
                for x in x0..x1 {
                    let i = y * w + x;
                    stats.pixels += 1;
                    let value = frame.values[i];
                    let inv = geo.inv_a + geo.inv_b * value;
                    if !inv.is_finite() || inv < 0.0 {
                        stats.skipped_invalid += 1;
                        continue;
                    }
                    if let Some(c) = frame.confidence {
                        if !(c[i] >= cfg.min_confidence) {
                            stats.skipped_confidence += 1;
                            continue;
                        }
                    }
                    let [sl, cl] = rays.columns()[x];
                    let ray = [cp * sl, sp, cp * cl];
                    let dir = geo.rotate(ray);
                    let range = if inv > 0.0 { 1.0 / inv } else { f32::INFINITY };
                    let guard = if cfg.carve {
                        guard_at(x, y)
                    } else {
                        f32::INFINITY
                    };
                    if range > cfg.max_ray_length {
                        if cfg.carve && cfg.clear_beyond_max {
                            stats.clearing_rays += 1;
                            caster.set_near(bottom(0, x, y));
                            caster.cast(
                                geo.origin,
                                dir,
                                cfg.max_ray_length,
                                None,
                                spread,
                                guard,
                                true,
                                1,
                                &mut stats,
                            )?;
                        } else {
                            stats.skipped_far += 1;
                        }
                    } else if range < cfg.min_ray_length {
                        stats.skipped_short += 1;
                    } else {
                        stats.surface_rays += 1;
                        let normal = if cfg.normal_correction {
                            normal_from_ranges(ranges, rays, (x, y), ray, range)
                                .map(|n| geo.rotate(n))
                        } else {
                            None
                        };
                        caster.set_near(if cfg.carve { bottom(0, x, y) } else { 0.0 });
                        caster.cast(
                            geo.origin, dir, range, normal, spread, guard, false, 1, &mut stats,
                        )?;
                    }
                }
            }
        }
        // Pass 3: the super-rays of the valid blocks, level by level.
        let unit2 = |a: [f32; 2], b: [f32; 2]| {
            let s = [a[0] + b[0], a[1] + b[1]];
            let l = libm::sqrtf(s[0] * s[0] + s[1] * s[1]);
            [s[0] / l, s[1] / l]
        };
        for (j, &(d, r, bw)) in dilated.iter().enumerate().take(levels + 1).skip(1) {
            let side = 1usize << j;
            let t_hi = top(j);
            for by in 0..h >> j {
                let (y0, y1) = (by << j, (by << j) + side - 1);
                let [sp, cp] = unit2(rays.rows()[y0], rays.rows()[y1]);
                for bx in 0..bw {
                    let k = by * bw + bx;
                    if !(pyramid[d + k] >= t_hi) {
                        continue;
                    }
                    let (x0, x1) = (bx << j, (bx << j) + side - 1);
                    let [sl, cl] = unit2(rays.columns()[x0], rays.columns()[x1]);
                    let dir = geo.rotate([cp * sl, sp, cp * cl]);
                    let t_lo = bottom(j, x0, y0);
                    caster.carve_segment(
                        geo.origin,
                        dir,
                        t_lo,
                        t_hi,
                        spread * side as f32,
                        pyramid[r + k],
                        (side * side) as u32,
                        &mut stats,
                    )?;
                }
            }
        }
        Ok(stats)
    }
}
