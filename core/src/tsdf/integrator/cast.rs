//! [`RayCaster::cast`]: the voxel updates of one ray, over a lean walk.
//!
//! The walk visits the voxels of [`RayWalk`] in its order, step for step
//! (the same `t_max` comparisons and additions), with its state in
//! scalars, and computes for every voxel exactly the values of the plain
//! formulation (kept as the reference in this file's tests): the voxel
//! centre relative to the rig `c = (g + ½)·v − O`, `t = dir·c`, `|c|²`,
//! the distance, cone, weight and update, in the same floating-point
//! operations in the same order, so the map is bit for bit the same.
//! What is saved is repeated work:
//!
//! * A DDA step changes one coordinate of `g`, so only that component of
//!   `c` and its products `dir_k·c_k` and `c_k²` are recomputed; the dot
//!   products are the sums of the three kept products, in `dot3`'s order
//!   (`(x + y) + z`), which are the same numbers.
//! * The choice between the tangent-plane distance, the clearing ray's
//!   `d = δ` and the along-ray distance is made once per ray: one
//!   monomorphised loop per case (`CLEARING`, `PLANE`).
//! * The block of the last voxel updated is held as a reference: a voxel
//!   of the same block costs a comparison of block indices, no cache
//!   look-up and no bounds checks through the store.
//! * The counter of updates is kept in a register and added to the stats
//!   once per ray.

use super::ray_caster::RayWalk;
use super::{dot3, fan_out, round_count, IntegrationStats, RayCaster};
use crate::tsdf::block::{split_global, Block, BlockIndex};
use crate::tsdf::config::{FullPolicy, MIN_INCIDENCE_COS};
use crate::tsdf::error::TsdfError;
use crate::tsdf::weight::dropoff_weight;

/// The constants of one ray's walk (world frame, metres).
#[derive(Clone, Copy, Debug)]
struct RayConsts {
    /// Rig position `O`.
    origin: [f32; 3],
    /// Unit direction.
    dir: [f32; 3],
    /// Range of the surface point `P` (or the clearing length).
    range: f32,
    /// Tangent plane (only with `PLANE`): unit normal `n` (`n·dir < 0`).
    normal: [f32; 3],
    /// `range · (n·dir)`, subtracted from `n·c` for the plane distance.
    range_nd: f32,
    /// The plane distance is used for `range − t < band`.
    band: f32,
    /// `guard − δ`: carving voxels with `t` beyond it are left alone.
    guard_lim: f32,
    /// Carving voxels with `range − t` beyond it are left alone (another
    /// pass carves them; ∞: none).
    carve_along_max: f32,
    /// Squared cone half-angles (radians²) of carving and band updates.
    carve2: f32,
    band2: f32,
    /// `v²/(π·spread²)` (m²) of the two cones: the fan-out factor is
    /// `max(1, fan/t²)`.
    fan_carve: f32,
    fan_band: f32,
    /// The ray's weight ρ (already times `count`).
    rho: f32,
    /// Pixels the ray stands for (observations per update before the fan-out).
    count: u32,
}

impl<const S: usize> RayCaster<'_, '_, '_, S> {
    /// Casts one ray from `origin` along the unit `dir`: to the surface at
    /// `range` (then `clearing` is false) or, clearing, free space up to
    /// `range`. The ray's weight ρ is multiplied by `count` and the voxels'
    /// observation counts grow by `count` (the merged strategy's bundle size).
    /// `normal` (unit, `normal·dir < 0`), when given, switches the distance
    /// of voxels in the truncation band to the tangent-plane form (see
    /// [`IntegratorConfig::normal_correction`](crate::tsdf::IntegratorConfig::normal_correction)).
    /// `spread` (radians) is the
    /// half-angle of the cone the ray stands for (its pixel, or its bundle's
    /// end voxel): a voxel whose centre lies outside the cone is not
    /// updated — the ray only crossed a corner of the voxel and says nothing
    /// about its centre (it would carve voxels just inside a surface the ray
    /// grazes). Since fewer rays then reach a near voxel than cross it, an
    /// update at distance `t` counts for `F = max(1, v²/(π·spread²·t²))`
    /// rays (weight `F·ρ·count`, observations `round(F·count)`): the voxel
    /// receives about the weight of all the pixels in its solid angle, as
    /// when every crossing ray updates it, for surface and carving alike.
    /// Carving updates (`d ≥ δ`) always use the cone of one pixel (at most
    /// `spread`): a bundle's wide cone would carve voxels next to surfaces
    /// that none of its pixels saw free.
    /// `guard` (metres) is the nearest range among the ray's neighbouring
    /// pixels: where a neighbour sees a surface before this ray's end, this
    /// ray grazes that surface's silhouette, and its voxels beyond `guard − δ`
    /// are not carved (their centres may lie just inside the object the ray
    /// passes by, which extends behind the neighbour's point); the ray's own
    /// truncation band is updated as usual.
    ///
    /// The voxels are walked from the far end (`range + δ`, or `range` when
    /// clearing) back to the rig (or to [`RayCaster::set_near`]), so that
    /// fast carving can stop early; see the module documentation for how.
    #[allow(clippy::too_many_arguments)]
    #[inline]
    pub(crate) fn cast(
        &mut self,
        origin: [f32; 3],
        dir: [f32; 3],
        range: f32,
        normal: Option<[f32; 3]>,
        spread: f32,
        guard: f32,
        clearing: bool,
        count: u32,
        stats: &mut IntegrationStats,
    ) -> Result<(), TsdfError> {
        let cfg = self.cfg;
        let v = cfg.voxel_size;
        let delta = cfg.truncation;
        let rho = cfg.weighting.rho(range) * count as f32;
        let fan = |s: f32| fan_out(v, s);
        let carve_spread = spread.min(self.pixel_spread);
        let (far, near) = if clearing {
            (range, self.near.min(range))
        } else if cfg.carve {
            (range + delta, self.near.min(range + delta))
        } else {
            (range + delta, (range - delta).max(0.0))
        };
        let at = |t: f32| self.voxel_point(origin, dir, t);
        let walk = RayWalk::new(at(far), at(near), self.max_voxels);
        stats.rays_cast += 1;
        let mut ray = RayConsts {
            origin,
            dir,
            range,
            normal: [0.0; 3],
            range_nd: 0.0,
            band: f32::NEG_INFINITY,
            guard_lim: guard - delta,
            carve_along_max: self.carve_along_max,
            carve2: carve_spread * carve_spread,
            band2: spread * spread,
            fan_carve: fan(carve_spread),
            fan_band: fan(spread),
            rho,
            count,
        };
        // The tangent plane at P: normal, cosine with the ray (< 0) and how
        // far in front of P (along the ray) its distance is used.
        match normal {
            Some(n) if !clearing => {
                let nd = dot3(n, dir);
                if nd <= -MIN_INCIDENCE_COS {
                    ray.normal = n;
                    ray.range_nd = range * nd;
                    ray.band = (delta / -nd).min(4.0 * delta) + v;
                    return self.walk::<false, true>(&ray, &walk, stats);
                }
                self.walk::<false, false>(&ray, &walk, stats)
            }
            _ if clearing => self.walk::<true, false>(&ray, &walk, stats),
            _ => self.walk::<false, false>(&ray, &walk, stats),
        }
    }

    /// The updates of [`RayCaster::cast`] along `walk`: `CLEARING` for a
    /// clearing ray (every voxel carves, `d = δ`), `PLANE` for a surface
    /// ray with a usable tangent plane (`ray.normal`, `ray.band`), neither
    /// for a surface ray with the along-ray distance only.
    ///
    /// Per voxel the walk keeps `dir_k·c_k` and `c_k²` (`c` the voxel centre
    /// relative to the rig, metres), not `c` itself: the tangent-plane
    /// distance, needed only near the surface, recomputes `c` from `g`
    /// (the same numbers), which leaves fewer values live across the loop.
    #[inline(always)]
    fn walk<const CLEARING: bool, const PLANE: bool>(
        &mut self,
        ray: &RayConsts,
        walk: &RayWalk,
        stats: &mut IntegrationStats,
    ) -> Result<(), TsdfError> {
        let (g0, step, t_max, t_delta, mut remaining) = walk.parts();
        if remaining == 0 {
            return Ok(());
        }
        let steps = remaining;
        let cfg = self.cfg;
        let (v, delta, max_weight) = (cfg.voxel_size, cfg.truncation, cfg.max_weight);
        let stop_after = cfg.carving_stop_after;
        let full_is_error = cfg.full_policy == FullPolicy::Error;
        let stamp = self.stamp;
        let split2 = self.split2;
        let (o, dir, n) = (ray.origin, ray.dir, ray.normal);
        let [mut gx, mut gy, mut gz] = g0;
        let [mut mx, mut my, mut mz] = t_max;
        // Centre coordinate of voxel row `g` along axis `k`, relative to the rig.
        let centre = |g: i32, k: usize| (g as f32 + 0.5) * v - o[k];
        // `(dir_k·c_k, c_k²)` along axis `k`.
        let terms = |g: i32, k: usize| {
            let c = centre(g, k);
            (dir[k] * c, c * c)
        };
        let (mut px, mut qx) = terms(gx, 0);
        let (mut py, mut qy) = terms(gy, 1);
        let (mut pz, mut qz) = terms(gz, 2);
        let mut collisions: u16 = 0;
        let mut hit_full = false;
        let mut updates: u64 = 0;
        // The block of the last voxel looked up (when `have_block`; `None`
        // inside: it could not be allocated under the skip policy).
        let mut have_block = false;
        let mut block_index: BlockIndex = [0; 3];
        let mut block: Option<&mut Block<S>> = None;
        let mut carved_now = 0u8;
        let epoch = self.store.epoch();
        let result = 'walk: loop {
            'voxel: {
                if qx + qy + qz < split2 {
                    break 'voxel;
                }
                let t = px + py + pz;
                let along = ray.range - t;
                let d = if CLEARING {
                    delta
                } else if PLANE && along < ray.band {
                    // Only near P: far in front of it the tangent plane
                    // says nothing about the surface.
                    n[0] * centre(gx, 0) + n[1] * centre(gy, 1) + n[2] * centre(gz, 2)
                        - ray.range_nd
                } else {
                    along
                };
                let carving = d >= delta;
                // The cone, fan-out factor and weight of the update, in
                // two branches so that the carving one stays short.
                let (f, w) = if carving {
                    if t > ray.guard_lim || along > ray.carve_along_max {
                        break 'voxel;
                    }
                    let t2 = t * t;
                    if !(t > 0.0) || qx + qy + qz - t2 > ray.carve2 * t2 {
                        // Outside the cone: no update, and no say in fast
                        // carving's collision count.
                        break 'voxel;
                    }
                    let f = if ray.fan_carve > t2 {
                        ray.fan_carve / t2
                    } else {
                        1.0
                    };
                    (f, dropoff_weight(d, ray.rho * f, v, delta))
                } else {
                    let t2 = t * t;
                    if !(t > 0.0) || qx + qy + qz - t2 > ray.band2 * t2 {
                        break 'voxel;
                    }
                    let f = if ray.fan_band > t2 {
                        ray.fan_band / t2
                    } else {
                        1.0
                    };
                    (f, dropoff_weight(d, ray.rho * f, v, delta))
                };
                if w <= 0.0 {
                    break 'voxel;
                }
                let (b, l) = split_global::<S>([gx, gy, gz]);
                if !have_block || block_index != b {
                    have_block = true;
                    block_index = b;
                    block = match self.find_or_insert(b) {
                        Ok(p) => self.store.block_mut(p),
                        Err(e) if full_is_error => break 'walk Err(e),
                        Err(_) => None,
                    };
                    // A block carved whole in this frame (lazy free space)
                    // counts as updated for fast carving's collisions and
                    // is written out only when a voxel of it needs its own
                    // update.
                    carved_now = 0;
                    if let Some(blk) = block.as_deref_mut() {
                        blk.changed = epoch;
                        for (o, f) in blk.free.iter().enumerate() {
                            if stop_after > 0 && f.is_held() && f.stamp == stamp {
                                carved_now |= 1 << o;
                            }
                        }
                        if carved_now != 0xff {
                            for o in 0..8 {
                                if carved_now & (1 << o) == 0 {
                                    blk.materialise_octant(o);
                                }
                            }
                        }
                    }
                }
                let Some(blk) = block.as_deref_mut() else {
                    stats.voxels_dropped += 1;
                    if !hit_full {
                        hit_full = true;
                        stats.rays_hit_full += 1;
                    }
                    break 'voxel;
                };
                if carved_now != 0 {
                    let o = Block::<S>::octant(l);
                    if carved_now & (1 << o) != 0 {
                        if carving {
                            collisions += 1;
                            if collisions >= stop_after {
                                break 'walk Ok(());
                            }
                            break 'voxel;
                        }
                        blk.materialise_octant(o);
                        carved_now &= !(1 << o);
                    }
                }
                if d < 0.0 {
                    blk.surface = true;
                }
                let Some(voxel) = blk.voxel_mut(l) else {
                    break 'voxel;
                };
                if stop_after > 0 && carving {
                    if voxel.stamp == stamp {
                        collisions += 1;
                        if collisions >= stop_after {
                            break 'walk Ok(());
                        }
                        break 'voxel;
                    }
                    collisions = 0;
                }
                let dd = if d < delta { d } else { delta };
                let obs = round_count(f * ray.count as f32);
                voxel.update(dd, w, max_weight, obs, stamp);
                updates += 1;
            }
            remaining -= 1;
            if remaining == 0 {
                break Ok(());
            }
            // RayWalk's step: the axis of the smallest t_max (an axis with
            // no motion has t_max = ∞ and is never chosen while steps remain).
            if mx < my {
                if mx < mz {
                    gx = gx.wrapping_add(step[0]);
                    mx += t_delta[0];
                    (px, qx) = terms(gx, 0);
                } else {
                    gz = gz.wrapping_add(step[2]);
                    mz += t_delta[2];
                    (pz, qz) = terms(gz, 2);
                }
            } else if my < mz {
                gy = gy.wrapping_add(step[1]);
                my += t_delta[1];
                (py, qy) = terms(gy, 1);
            } else {
                gz = gz.wrapping_add(step[2]);
                mz += t_delta[2];
                (pz, qz) = terms(gz, 2);
            }
        };
        stats.voxel_updates += updates;
        // Every voxel visited, the one a walk stopped at included.
        stats.ray_steps += u64::from(steps - remaining + (remaining > 0) as u32);
        result
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tsdf::block_store::BlockStore;
    use crate::tsdf::config::{IntegratorConfig, Weighting};

    /// The plain formulation of [`RayCaster::cast`] before the lean walk
    /// (a [`RayWalk`] iterator, every value recomputed per voxel): the
    /// reference the lean walk must match bit for bit.
    #[allow(clippy::too_many_arguments)]
    fn reference_cast<const S: usize>(
        caster: &mut RayCaster<'_, '_, '_, S>,
        origin: [f32; 3],
        dir: [f32; 3],
        range: f32,
        normal: Option<[f32; 3]>,
        spread: f32,
        guard: f32,
        clearing: bool,
        count: u32,
        stats: &mut IntegrationStats,
    ) -> Result<(), TsdfError> {
        let cfg = caster.cfg;
        let v = cfg.voxel_size;
        let delta = cfg.truncation;
        let rho = match cfg.weighting {
            Weighting::Constant => 1.0,
            Weighting::InverseSquare => 1.0 / (range * range),
        } * count as f32;
        let fan = |s: f32| v * v / (core::f32::consts::PI * s * s).max(f32::MIN_POSITIVE);
        let carve_spread = spread.min(caster.pixel_spread);
        let (fan_band, fan_carve) = (fan(spread), fan(carve_spread));
        let carve_spread2 = carve_spread * carve_spread;
        let (far, near) = if clearing {
            (range, caster.near.min(range))
        } else if cfg.carve {
            (range + delta, caster.near.min(range + delta))
        } else {
            (range + delta, (range - delta).max(0.0))
        };
        let at = |t: f32| {
            [
                (origin[0] + dir[0] * t) * caster.inv_voxel,
                (origin[1] + dir[1] * t) * caster.inv_voxel,
                (origin[2] + dir[2] * t) * caster.inv_voxel,
            ]
        };
        // From the surface back to the rig, so that fast carving can stop early.
        let walk = RayWalk::new(at(far), at(near), caster.max_voxels);
        stats.rays_cast += 1;
        // The tangent plane at P: normal, cosine with the ray (< 0) and how
        // far in front of P (along the ray) its distance is used.
        let plane = match normal {
            Some(n) if !clearing => {
                let nd = dot3(n, dir);
                (nd <= -MIN_INCIDENCE_COS).then(|| (n, nd, (delta / -nd).min(4.0 * delta) + v))
            }
            _ => None,
        };
        let stop_after = cfg.carving_stop_after;
        let mut collisions: u16 = 0;
        let mut hit_full = false;
        let stamp = caster.stamp;
        let spread2 = spread * spread;
        for g in walk {
            stats.ray_steps += 1;
            let c = [
                (g[0] as f32 + 0.5) * v - origin[0],
                (g[1] as f32 + 0.5) * v - origin[1],
                (g[2] as f32 + 0.5) * v - origin[2],
            ];
            let t = dot3(dir, c);
            let along = range - t;
            let d = match plane {
                // Only near P: far in front of it the tangent plane says
                // nothing about the surface.
                Some((n, nd, band)) if along < band => dot3(n, c) - range * nd,
                _ if clearing => delta,
                _ => along,
            };
            if d >= delta && t > guard - delta {
                continue;
            }
            let t2 = t * t;
            let carving = d >= delta;
            let (cone2, fan) = if carving {
                (carve_spread2, fan_carve)
            } else {
                (spread2, fan_band)
            };
            if !(t > 0.0) || dot3(c, c) - t2 > cone2 * t2 {
                // Outside the cone: no update, and no say in fast carving's
                // collision count.
                continue;
            }
            let f = if fan > t2 { fan / t2 } else { 1.0 };
            let w = dropoff_weight(d, rho * f, v, delta);
            if w <= 0.0 {
                continue;
            }
            let Some(voxel) = caster.voxel_mut(g, stats, &mut hit_full)? else {
                continue;
            };
            if stop_after > 0 && carving {
                if voxel.stamp == stamp {
                    collisions += 1;
                    if collisions >= stop_after {
                        break;
                    }
                    continue;
                }
                collisions = 0;
            }
            let dd = if d < delta { d } else { delta };
            let obs = round_count(f * count as f32);
            voxel.update(dd, w, cfg.max_weight, obs, stamp);
            stats.voxel_updates += 1;
        }
        Ok(())
    }

    /// xorshift32: a fixed pseudo-random sequence.
    struct Rng(u32);

    impl Rng {
        fn next(&mut self) -> u32 {
            self.0 ^= self.0 << 13;
            self.0 ^= self.0 >> 17;
            self.0 ^= self.0 << 5;
            self.0
        }
        /// Uniform in `[lo, hi)`.
        fn range(&mut self, lo: f32, hi: f32) -> f32 {
            lo + (hi - lo) * (self.next() >> 8) as f32 / (1u32 << 24) as f32
        }
        fn unit(&mut self) -> [f32; 3] {
            loop {
                let p = [0; 3].map(|_| self.range(-1.0, 1.0));
                let l2 = dot3(p, p);
                if l2 > 0.01 && l2 <= 1.0 {
                    let l = libm::sqrtf(l2);
                    return p.map(|c| c / l);
                }
            }
        }
    }

    type B = Block<4>;

    fn same_blocks(a: &BlockStore<'_, 4>, b: &BlockStore<'_, 4>) -> bool {
        a.len() == b.len()
            && a.blocks().iter().zip(b.blocks()).all(|(x, y)| {
                x.index == y.index
                    && x.voxels
                        .iter()
                        .flatten()
                        .flatten()
                        .zip(y.voxels.iter().flatten().flatten())
                        .all(|(p, q)| {
                            p.distance.to_bits() == q.distance.to_bits()
                                && p.weight.to_bits() == q.weight.to_bits()
                                && p.observations == q.observations
                                && p.stamp == q.stamp
                        })
            })
    }

    /// Random rays (surface with and without a tangent plane, clearing,
    /// near limits, silhouette guards, bundles) from a few origins, so that
    /// they cross each other, into stores small enough to fill up: the lean
    /// walk leaves every voxel, counter and result as the reference does,
    /// under both full-store policies, with and without fast carving.
    #[test]
    fn lean_walk_matches_the_reference_bit_for_bit() {
        let mut rng = Rng(0x2545_f491);
        let (mut updates, mut dropped) = (0, 0);
        for round in 0..12 {
            let mut cfg = IntegratorConfig::new(0.2);
            cfg.carve = round % 4 != 3;
            cfg.carving_stop_after = if round % 2 == 0 { 3 } else { 0 };
            if round % 3 == 1 {
                cfg.weighting = Weighting::InverseSquare;
            }
            if round % 5 == 4 {
                cfg.full_policy = FullPolicy::Error;
            }
            cfg.max_ray_length = 6.0;
            let mut blocks_a = [B::EMPTY; 400];
            let mut table_a = [crate::tsdf::TableSlot::EMPTY; 1024];
            let mut blocks_b = [B::EMPTY; 400];
            let mut table_b = [crate::tsdf::TableSlot::EMPTY; 1024];
            let mut store_a = BlockStore::new(&mut blocks_a, &mut table_a).unwrap();
            let mut store_b = BlockStore::new(&mut blocks_b, &mut table_b).unwrap();
            // The last origin is a voxel corner: with the lattice directions
            // below, the DDA's t_max tie (its order of axes) matters.
            let origins = [
                [0.05, -0.13, 0.31],
                [1.3, 0.2, -0.7],
                [-0.9, 1.1, 0.4],
                [0.0; 3],
            ];
            let lattice = [
                [1.0, 1.0, 0.0],
                [1.0, 1.0, 1.0],
                [0.0, 1.0, 1.0],
                [1.0, 0.0, 0.0],
            ];
            for frame in 0..3 {
                let stamp = store_a.next_stamp();
                assert_eq!(store_b.next_stamp(), stamp);
                let pixel = 0.04 + 0.03 * frame as f32;
                let mut a = RayCaster::new(&mut store_a, &cfg, stamp, pixel);
                let mut b = RayCaster::new(&mut store_b, &cfg, stamp, pixel);
                let (mut sa, mut sb) = (IntegrationStats::default(), IntegrationStats::default());
                for _ in 0..150 {
                    let origin = origins[(rng.next() % 4) as usize];
                    let dir = if rng.next() % 4 == 0 {
                        let l: [f32; 3] = lattice[(rng.next() % 4) as usize];
                        let len = libm::sqrtf(dot3(l, l));
                        l.map(|c| {
                            if rng.next() % 2 == 0 {
                                c / len
                            } else {
                                -c / len
                            }
                        })
                    } else {
                        rng.unit()
                    };
                    let range = rng.range(0.05, 3.5);
                    let clearing = rng.next() % 8 == 0;
                    let normal = match rng.next() % 4 {
                        0 => None,
                        1 => Some(rng.unit()),
                        _ => {
                            let n = rng.unit();
                            let s = if dot3(n, dir) > 0.0 { -1.0 } else { 1.0 };
                            Some(n.map(|c| c * s))
                        }
                    };
                    let spread = pixel * [1.0, 0.5, 3.0][(rng.next() % 3) as usize];
                    let guard = match rng.next() % 3 {
                        0 => f32::INFINITY,
                        _ => rng.range(0.0, 6.0),
                    };
                    let count = 1 + rng.next() % 3;
                    let near = match rng.next() % 3 {
                        0 => rng.range(0.0, range),
                        _ => 0.0,
                    };
                    a.set_near(near);
                    b.set_near(near);
                    let ra = reference_cast(
                        &mut a, origin, dir, range, normal, spread, guard, clearing, count, &mut sa,
                    );
                    let rb = b.cast(
                        origin, dir, range, normal, spread, guard, clearing, count, &mut sb,
                    );
                    assert_eq!(ra, rb);
                    assert_eq!(sa, sb);
                }
                updates += sa.voxel_updates;
                dropped += sa.voxels_dropped;
                assert!(
                    same_blocks(&store_a, &store_b),
                    "round {round}, frame {frame}"
                );
            }
        }
        // Enough updates to mean something, and the full store was met too.
        assert!(updates > 20_000 && dropped > 0, "{updates} {dropped}");
    }
}
