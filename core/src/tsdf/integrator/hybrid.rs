//! The hybrid strategy: whole cubes of free space carved lazily by
//! projection ([`super::projection`]), one ray per pixel for the rest.

use super::projection::{
    Class, Fuser, Layout, Projection, ProjectivePixel, HYBRID_LEAF, HYBRID_SPLIT_PITCHES,
    MAX_DEPTH, MAX_LEVELS, TOP_LEVEL,
};
use super::{
    check_sizes, dot3, normal_from, pixel_spread, wrap_column, FrameGeometry, IntegrationStats,
    Integrator, RayCaster, GUARD_RADIUS, STRIP_WIDTH,
};
use crate::math::Se3;
use crate::tsdf::block_store::BlockStore;
use crate::tsdf::config::{IntegratorConfig, Weighting, MIN_INCIDENCE_COS};
use crate::tsdf::error::TsdfError;
use crate::tsdf::frame::{DepthFrame, RayTable};

/// Consecutive collisions after which a hybrid ray stops when
/// [`IntegratorConfig::carving_stop_after`] is 0. At 1, voxels next to a
/// grazing silhouette were never updated (rays stopped on their
/// neighbours' carving) and the sphere of the watertight test had 37 of
/// 8823 edges open (14 at 2, none at 3).
pub const FAST_STOP_AFTER: u16 = 3;

/// `cfg` with the rays' stop count: [`FAST_STOP_AFTER`] where
/// [`IntegratorConfig::carving_stop_after`] is 0.
fn with_fast_stop(mut cfg: IntegratorConfig) -> IntegratorConfig {
    if cfg.carving_stop_after == 0 {
        cfg.carving_stop_after = FAST_STOP_AFTER;
    }
    cfg
}

/// The hybrid strategy (world frame, metres; pixels on the frame's
/// equirectangular grid). Per frame, in five phases:
///
/// 1. [`HybridIntegrator::decode_ranges`]: every pixel's range, once;
/// 2. [`HybridIntegrator::classify_pixels`]: what each pixel's ray would do
///    (range, silhouette guard `guard` = nearest neighbouring range,
///    tangent plane, weight ρ: what the simple strategy's ray of that pixel
///    uses);
/// 3. [`HybridIntegrator::build_pyramid`]: a min/max pyramid of the
///    pixels' reach (per pixel: up to what distance from the rig it
///    certainly carves, up to what distance it may update anything);
/// 4. [`HybridIntegrator::descend`]: an octree descent over world-aligned
///    cubes (from 8 blocks a side down to 4³ voxels): each cube's bounding
///    sphere is projected to a conservative pixel rectangle, and the
///    pyramid says whether no voxel of it can be updated (skipped, its
///    blocks never allocated), whether every voxel of it is carved, or
///    that it is mixed. A cube carved whole gets **one** carve per block
///    octant it covers (lazy free space, [`Block::carve_octant`](crate::tsdf::Block::carve_octant):
///    `+δ` with the weight `max(π s²/α², v²/(α² t²))` of its centre, `s`
///    half a pixel diagonal, `α` the pixel pitch, `t` the distance from
///    the rig: π/2 far from the rig, the number of pixels in a voxel's
///    solid angle near it), not one per voxel. Mixed leaf cubes are split
///    at `T = v/(2α)` from the rig, where a voxel spans two pixel pitches:
///    their voxels nearer than `T` are projected into their pixels (each
///    of the four pixels around a voxel's direction whose cone holds its
///    centre updates it as its ray would); of their voxels beyond `T`,
///    those within the cube's carve limit (the smallest over its pixel
///    rectangle: every pixel that can see them carves them) are carved one
///    by one with the weight of a cube carved whole, the rest are left to
///    the rays;
/// 5. [`HybridIntegrator::cast_rays`]: every valid surface pixel whose
///    walk reaches `T` casts its ray as the simple strategy does (from
///    `r + δ` back towards the rig, the same distance, drop-off, cones,
///    silhouette guard, tangent plane; the truncation band is never
///    skipped), updating only voxels at `|X−O| ≥ T`, with fast carving
///    ([`IntegratorConfig::carving_stop_after`], [`FAST_STOP_AFTER`] when
///    0): a ray stops after that many carving updates in a row (voxels in
///    its cone) meeting voxels already updated in this frame, those of
///    octants carved whole in this frame included. With bulk carving
///    (constant ρ) a ray walks only its truncation band, up to `max(band,
///    δ)` in front of its surface (where the pyramid's carve limit begins),
///    and clearing pixels cast no ray: free space farther out is the
///    descent's.
///
/// What differs from the simple strategy: a voxel is carved about once per
/// frame instead of by every pixel cone holding it; voxels of cubes carved
/// whole get the expected carving weight of their cube's centre; voxels
/// between a stopped ray and the rig that no other ray updates miss this
/// frame's carving; beyond `T`, the free voxels of a mixed cube that lie
/// farther than their pixels' truncation bands in front of the surfaces
/// and beyond the cube's carve limit (next to a nearer surface seen in the
/// cube's rectangle, e.g. just above a floor seen at grazing incidence)
/// miss this frame's carving. With [`Weighting::InverseSquare`](crate::tsdf::Weighting::InverseSquare)
/// nothing is carved whole and the rays carve all the way (clearing pixels
/// included). Deterministic (fixed cube, then pixel order).
/// Blocks that cannot be allocated are counted in
/// [`IntegrationStats::blocks_hit_full`] (cubes) and
/// [`IntegrationStats::rays_hit_full`] (rays), their voxels in
/// [`IntegrationStats::voxels_dropped`]
/// ([`FullPolicy::SkipAndCount`](crate::tsdf::FullPolicy::SkipAndCount)), or stop the frame
/// ([`FullPolicy::Error`](crate::tsdf::FullPolicy::Error)). Figures: `docs/tsdf.md`.
pub struct HybridIntegrator<'m> {
    cfg: IntegratorConfig,
    pixels: &'m mut [ProjectivePixel],
    pyramid: &'m mut [[f32; 2]],
}

impl<'m> HybridIntegrator<'m> {
    /// Length of the pixel slice for frames of `width × height` pixels.
    pub const fn pixels_len(width: usize, height: usize) -> usize {
        width * height
    }

    /// Length of the pyramid slice for frames of `width × height` pixels
    /// (levels halving each side, rounding up, down to one cell).
    pub const fn pyramid_len(width: usize, height: usize) -> usize {
        let (mut w, mut h, mut n) = (width, height, 0);
        loop {
            n += w * h;
            if w <= 1 && h <= 1 {
                return n;
            }
            w = w.div_ceil(2);
            h = h.div_ceil(2);
        }
    }

    /// A hybrid integrator with `cfg` (validated) over caller storage:
    /// `pixels` (at least [`HybridIntegrator::pixels_len`] elements)
    /// and `pyramid` (at least [`HybridIntegrator::pyramid_len`]); both
    /// are checked against the frame by [`Integrator::integrate`].
    pub fn new(
        cfg: IntegratorConfig,
        pixels: &'m mut [ProjectivePixel],
        pyramid: &'m mut [[f32; 2]],
    ) -> Result<Self, TsdfError> {
        cfg.validate()?;
        Ok(Self {
            cfg,
            pixels,
            pyramid,
        })
    }

    /// The scratch slices are long enough for `w × h` pixels.
    fn check_scratch(&self, w: usize, h: usize) -> Result<(), TsdfError> {
        let n = w * h;
        if self.pixels.len() < n {
            return Err(TsdfError::ScratchTooSmall {
                needed: n,
                provided: self.pixels.len(),
            });
        }
        let needed = Self::pyramid_len(w, h);
        if self.pyramid.len() < needed {
            return Err(TsdfError::ScratchTooSmall {
                needed,
                provided: self.pyramid.len(),
            });
        }
        Ok(())
    }

    /// Phase 1: every pixel's range (metres) if it is a valid surface point
    /// (the neighbours of the normal estimate and of the silhouette guard),
    /// ∞ otherwise, into the pyramid's first level (its scratch until phase 3).
    pub(super) fn decode_ranges(&mut self, geo: &FrameGeometry, frame: &DepthFrame<'_>, n: usize) {
        let cfg = self.cfg;
        // Pass 1: every pixel's range if it is a valid surface point (the
        // neighbours of the normal estimate and of the silhouette guard), ∞
        // otherwise, in the pyramid's first level (its scratch until pass 3).
        let (level0, _) = self.pyramid.split_at_mut(n);
        for (i, (cell, &value)) in level0.iter_mut().zip(frame.values).enumerate() {
            let inv = geo.inv_a + geo.inv_b * value;
            let conf_ok = match frame.confidence {
                Some(c) => c.get(i).is_some_and(|&c| c >= cfg.min_confidence),
                None => true,
            };
            cell[0] = if inv.is_finite() && inv > 0.0 && conf_ok {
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
    }

    /// Phase 2: what each pixel's ray would do, as the simple strategy
    /// classifies it (counted in `stats`).
    pub(super) fn classify_pixels(
        &mut self,
        geo: &FrameGeometry,
        frame: &DepthFrame<'_>,
        rays: &RayTable<'_>,
        stats: &mut IntegrationStats,
    ) {
        let cfg = self.cfg;
        let (w, h) = (rays.width(), rays.height());
        let n = w * h;
        let (v, delta) = (cfg.voxel_size, cfg.truncation);
        let clearing = cfg.carve && cfg.clear_beyond_max;
        let level0 = &self.pyramid[..n];
        for y in 0..h {
            let [sp, cp] = rays.rows()[y];
            for x in 0..w {
                let i = y * w + x;
                let px = &mut self.pixels[i];
                *px = ProjectivePixel::EMPTY;
                stats.pixels += 1;
                let inv = geo.inv_a + geo.inv_b * frame.values[i];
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
                let range = if inv > 0.0 { 1.0 / inv } else { f32::INFINITY };
                let guard = if cfg.carve {
                    let mut best = f32::INFINITY;
                    // Columns `x − R ..= x + R` (wrapping), in that order,
                    // without a division per neighbour.
                    let first = wrap_column(x + w - GUARD_RADIUS, w);
                    for yy in y.saturating_sub(GUARD_RADIUS)..(y + GUARD_RADIUS + 1).min(h) {
                        let row = &level0[yy * w..yy * w + w];
                        let mut xx = first;
                        for _ in 0..2 * GUARD_RADIUS + 1 {
                            if xx != x || yy != y {
                                best = best.min(row[xx][0]);
                            }
                            xx += 1;
                            if xx == w {
                                xx = 0;
                            }
                        }
                    }
                    best
                } else {
                    f32::INFINITY
                };
                if range > cfg.max_ray_length {
                    if clearing {
                        stats.clearing_rays += 1;
                        px.range = f32::INFINITY;
                        px.carve_limit = (guard - delta).min(cfg.max_ray_length);
                        px.guard = guard;
                        px.rho = cfg.weighting.rho(cfg.max_ray_length);
                    } else {
                        stats.skipped_far += 1;
                    }
                    continue;
                }
                if range < cfg.min_ray_length {
                    stats.skipped_short += 1;
                    continue;
                }
                stats.surface_rays += 1;
                let [sl, cl] = rays.columns()[x];
                let ray = [cp * sl, sp, cp * cl];
                px.range = range;
                px.carve_limit = guard - delta;
                px.guard = guard;
                px.rho = cfg.weighting.rho(range);
                if cfg.normal_correction {
                    let normal = normal_from(rays, (x, y), ray, range, |k| {
                        level0.get(k).map(|c| c[0]).filter(|r| r.is_finite())
                    });
                    if let Some(nv) = normal {
                        let nd = dot3(nv, ray);
                        if nd <= -MIN_INCIDENCE_COS {
                            px.n = nv;
                            px.q = range * nd;
                            px.band = (delta / -nd).min(4.0 * delta) + v;
                        }
                    }
                }
            }
        }
    }

    /// Phase 3: the min/max pyramid over the `w × h` pixels. Per pixel: up
    /// to where it certainly carves every voxel projecting into it (the
    /// band where `d < δ` may begin at `range − max(band, δ)`), and up to
    /// where it may update anything.
    fn build_pyramid(&mut self, w: usize, h: usize) -> Layout {
        let cfg = self.cfg;
        let n = w * h;
        let (v, delta) = (cfg.voxel_size, cfg.truncation);
        let max_along = if cfg.carve { f32::INFINITY } else { delta + v };
        let min_along = -(delta + v);
        let mut offsets = [0usize; MAX_LEVELS];
        let mut widths = [0usize; MAX_LEVELS];
        let mut heights = [0usize; MAX_LEVELS];
        let mut levels = 0;
        {
            let (mut lw, mut lh, mut off) = (w, h, 0);
            while levels < MAX_LEVELS {
                offsets[levels] = off;
                widths[levels] = lw;
                heights[levels] = lh;
                levels += 1;
                off += lw * lh;
                if lw <= 1 && lh <= 1 {
                    break;
                }
                lw = lw.div_ceil(2);
                lh = lh.div_ceil(2);
            }
        }
        for (cell, px) in self.pyramid[..n].iter_mut().zip(&self.pixels[..n]) {
            let carve = if cfg.carve {
                px.carve_limit
                    .min(px.range - if px.band > delta { px.band } else { delta })
            } else {
                f32::NEG_INFINITY
            };
            let touch = if px.range.is_finite() {
                px.range - min_along
            } else {
                px.carve_limit
            };
            *cell = [carve, touch];
        }
        for l in 1..levels {
            let (pw, ph, po) = (widths[l - 1], heights[l - 1], offsets[l - 1]);
            let (lw, lh, lo) = (widths[l], heights[l], offsets[l]);
            let (done, cur) = self.pyramid.split_at_mut(lo);
            for cy in 0..lh {
                for cx in 0..lw {
                    let mut acc = [f32::INFINITY, f32::NEG_INFINITY];
                    for py in (2 * cy)..(2 * cy + 2).min(ph) {
                        for pxx in (2 * cx)..(2 * cx + 2).min(pw) {
                            let c = done[po + py * pw + pxx];
                            acc[0] = acc[0].min(c[0]);
                            acc[1] = acc[1].max(c[1]);
                        }
                    }
                    cur[cy * lw + cx] = acc;
                }
            }
        }
        Layout {
            offsets,
            widths,
            levels,
            min_along,
            max_along,
        }
    }
}

impl<const S: usize> Fuser<'_, '_, S> {
    /// Phase 4: the octree descent over the cubes of voxels within
    /// `frame_max` (the largest touch limit of the frame, metres) of the
    /// rig: cubes carved whole, mixed ones nearer than `split` (metres)
    /// projected, and of those beyond it the voxels within their carve
    /// limit carved ([`Fuser::carve_far_cell`]).
    fn descend(
        &mut self,
        frame_max: f32,
        split: f32,
        stats: &mut IntegrationStats,
    ) -> Result<(), TsdfError> {
        let v = self.cfg.voxel_size;
        let o = self.proj.origin;
        let top = (S as i32) << TOP_LEVEL;
        let reach = frame_max * (1.0 + self.cone2) + top as f32 * v;
        let lo = o.map(|c| libm::floorf((c - reach) / (top as f32 * v)) as i32 * top);
        let hi = o.map(|c| libm::floorf((c + reach) / v) as i32);
        let mut stack = [([0i32; 3], 0i32, [0.0f32; 2], true); 8 * MAX_DEPTH + 1];
        let all = self.pyramid.all();
        let mut z = lo[2];
        while z <= hi[2] {
            let mut yb = lo[1];
            while yb <= hi[1] {
                let mut xb = lo[0];
                while xb <= hi[0] {
                    stack[0] = ([xb, yb, z], top, all, true);
                    let mut len = 1;
                    while len > 0 {
                        len -= 1;
                        let (g, size, lim, partial) = stack[len];
                        let centre = [0, 1, 2].map(|k| (g[k] as f32 + 0.5 * size as f32) * v);
                        let radius = 0.5 * 1.732_051 * (size - 1) as f32 * v;
                        // The parent's limits hold for its children (their
                        // rectangles lie inside its own): decide without
                        // projecting when they suffice.
                        let class = match self.triage(centre, radius, lim, partial) {
                            Some(c) => c,
                            None => self.classify(centre, radius, frame_max),
                        };
                        match class {
                            Class::Skip => {}
                            Class::Carve => self.carve_cell(g, size, stats)?,
                            Class::Mixed(lim, _) if size as usize <= HYBRID_LEAF => {
                                // A voxel of it may lie nearer than the split
                                // (a voxel's margin for the roundings; the
                                // voxels themselves are split exactly), or
                                // beyond it.
                                let d = [0, 1, 2].map(|k| centre[k] - o[k]);
                                let dist = libm::sqrtf(dot3(d, d));
                                if dist - radius < split + v {
                                    self.project_cell(g, size as usize, lim, stats)?
                                }
                                // Beyond the split, the voxels within the
                                // carve limit (none when the cube's nearest
                                // voxel is beyond it).
                                if dist + radius >= split - v && dist - radius <= lim[0] {
                                    self.carve_far_cell(g, size as usize, lim, stats)?
                                }
                            }
                            Class::Mixed(lim, partial) => {
                                let hs = size / 2;
                                // Pushed in reverse so that they pop in z, y, x order.
                                for q in (0..8).rev() {
                                    stack[len] = (
                                        [
                                            g[0] + (q & 1) * hs,
                                            g[1] + ((q >> 1) & 1) * hs,
                                            g[2] + ((q >> 2) & 1) * hs,
                                        ],
                                        hs,
                                        lim,
                                        partial,
                                    );
                                    len += 1;
                                }
                            }
                        }
                    }
                    xb += top;
                }
                yb += top;
            }
            z += top;
        }
        Ok(())
    }
}

/// Phase 5: a ray per pixel for what the descent left (the voxels of the
/// truncation bands and of the mixed cubes from the split distance `split`
/// on), with fast carving.
#[allow(clippy::too_many_arguments)]
fn cast_rays<const S: usize>(
    store: &mut BlockStore<'_, S>,
    cfg: IntegratorConfig,
    pixels: &[ProjectivePixel],
    rays: &RayTable<'_>,
    geo: &FrameGeometry,
    stamp: u16,
    split: f32,
    stats: &mut IntegrationStats,
) -> Result<(), TsdfError> {
    let w = rays.width();
    let delta = cfg.truncation;
    let spread = pixel_spread(rays);
    // A ray stops after `carving_stop_after` carving updates in a row
    // meeting voxels already updated in this frame, in particular soon
    // after it enters a cube carved whole.
    let rcfg = with_fast_stop(cfg);
    let mut caster = RayCaster::new(store, &rcfg, stamp, spread);
    let ray_floor = caster.leave_near(split);
    let v = cfg.voxel_size;
    // With bulk carving, free space beyond the truncation bands is the
    // descent's (whole cubes, and the voxels within the carve limit of the
    // mixed ones): rays walk only their bands.
    let band_only = cfg.carve && cfg.weighting == Weighting::Constant;
    for x0 in (0..w).step_by(STRIP_WIDTH) {
        let x1 = (x0 + STRIP_WIDTH).min(w);
        for (y, &[sp, cp]) in rays.rows().iter().enumerate() {
            for x in x0..x1 {
                let px = &pixels[y * w + x];
                // No ray for a pixel that updates nothing, or whose
                // walk (to `range + δ`) would end before the rays'
                // floor: its voxels were all projected.
                if px.range == f32::NEG_INFINITY || px.range + delta < ray_floor {
                    continue;
                }
                // A clearing pixel has no truncation band: no ray. A
                // surface pixel's ray walks the voxels up to `carve_from`
                // in front of its surface (two voxels' margin for the
                // walk's ends).
                if px.range == f32::INFINITY && band_only {
                    continue;
                }
                let [sl, cl] = rays.columns()[x];
                let dir = geo.rotate([cp * sl, sp, cp * cl]);
                if px.range == f32::INFINITY {
                    caster.cast(
                        geo.origin,
                        dir,
                        cfg.max_ray_length,
                        None,
                        spread,
                        px.guard,
                        true,
                        1,
                        stats,
                    )?;
                } else {
                    let from = px.carve_from(delta);
                    if band_only {
                        caster.leave_far_carving(from);
                        caster.set_near(ray_floor.max(px.range - from - 2.0 * v).max(0.0));
                    }
                    let normal = (px.band > f32::NEG_INFINITY).then(|| geo.rotate(px.n));
                    caster.cast(
                        geo.origin, dir, px.range, normal, spread, px.guard, false, 1, stats,
                    )?;
                }
            }
        }
    }
    Ok(())
}

impl<const S: usize> Integrator<S> for HybridIntegrator<'_> {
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
        let (w, h) = (rays.width(), rays.height());
        self.check_scratch(w, h)?;
        let mut stats = IntegrationStats::default();
        let n = w * h;
        if n == 0 {
            return Ok(stats);
        }
        let cfg = self.cfg;
        let geo = FrameGeometry::new(T_world_rig, frame);
        self.decode_ranges(&geo, frame, n);
        self.classify_pixels(&geo, frame, rays, &mut stats);
        let layout = self.build_pyramid(w, h);
        let stamp = store.next_stamp();
        let split = cfg.voxel_size / (HYBRID_SPLIT_PITCHES * rays.pixel_angle());
        let proj = Projection::new(T_world_rig, geo.origin, rays);
        let mut fuser = Fuser::new(
            store,
            cfg,
            proj,
            &self.pixels[..n],
            rays,
            &self.pyramid[..],
            layout,
            stamp,
            split,
        );
        let frame_max = fuser.pyramid.all()[1];
        if !(frame_max >= 0.0) {
            return Ok(stats);
        }
        fuser.descend(frame_max, split, &mut stats)?;
        let store = fuser.store;
        cast_rays(
            store,
            cfg,
            &self.pixels[..n],
            rays,
            &geo,
            stamp,
            split,
            &mut stats,
        )?;
        Ok(stats)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pyramid_len_counts_every_level() {
        assert_eq!(HybridIntegrator::pyramid_len(1, 1), 1);
        assert_eq!(HybridIntegrator::pyramid_len(4, 2), 8 + 2 + 1);
        assert_eq!(HybridIntegrator::pyramid_len(5, 3), 15 + 6 + 2 + 1);
    }
}
