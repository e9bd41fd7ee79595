//! The merged strategy: one ray per end voxel, to the mean of the points
//! that fall in it, weighted by their number (Voxblox's "merged" integrator).

use super::{
    check_sizes, dot3, for_each_sample, pixel_spread, FrameGeometry, IntegrationStats, Integrator,
    RayCaster, RaySample,
};
use crate::math::{floor_f32, Se3};
use crate::tsdf::block_store::BlockStore;
use crate::tsdf::config::IntegratorConfig;
use crate::tsdf::error::TsdfError;
use crate::tsdf::frame::{DepthFrame, RayTable};
use crate::tsdf::hash::hash_index;

/// One bundle of the merged integrator's table (caller-provided storage;
/// fill a slice with [`MergeSlot::EMPTY`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MergeSlot {
    key: [i32; 3],
    clearing: bool,
    count: u32,
    /// Sum of the rays' vectors `P − O` (metres, world frame).
    sum: [f32; 3],
    /// Sum of the points' unit normals (world frame).
    normal_sum: [f32; 3],
    /// Number of points with a normal.
    normals: u32,
    /// Nearest neighbouring-pixel range of the points (metres).
    guard: f32,
    /// Sequence number (in pixel order) of the bundle's first point.
    first: u32,
}

impl MergeSlot {
    /// An unused slot.
    pub const EMPTY: MergeSlot = MergeSlot {
        key: [0; 3],
        clearing: false,
        count: 0,
        sum: [0.0; 3],
        normal_sum: [0.0; 3],
        normals: 0,
        guard: f32::INFINITY,
        first: 0,
    };
}

/// Bundles the points of a frame by the voxel they fall in and casts one
/// ray per bundle, from the rig position to the bundle's mean point, with
/// the weight and observation count of all its points, and the mean of
/// their normals (used when at least half the points have one and they
/// agree: the mean has at least half unit length). Clearing rays are
/// bundled the same way by the voxel of their far end. Bundles are cast in
/// the visiting order of their first point (pixels strip by strip of 16
/// columns, neighbouring rays one after the other, for memory locality),
/// which depends only on the input: deterministic.
///
/// The bundle table is a caller slice (length a power of two; about twice
/// the number of pixels is plenty). Points beyond 7/8 of its length are not
/// lost: they are cast on their own and counted in
/// [`IntegrationStats::merge_overflow`].
pub struct MergedIntegrator<'m> {
    cfg: IntegratorConfig,
    table: &'m mut [MergeSlot],
}

impl<'m> MergedIntegrator<'m> {
    /// A merged integrator with `cfg` (validated) over the bundle `table`
    /// (power-of-two length, reset here).
    pub fn new(cfg: IntegratorConfig, table: &'m mut [MergeSlot]) -> Result<Self, TsdfError> {
        cfg.validate()?;
        if !table.len().is_power_of_two() || table.len() < 8 {
            return Err(TsdfError::ScratchTooSmall {
                needed: 8,
                provided: table.len(),
            });
        }
        table.fill(MergeSlot::EMPTY);
        Ok(Self { cfg, table })
    }
}

impl<const S: usize> Integrator<S> for MergedIntegrator<'_> {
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
        let stamp = store.next_stamp();
        let geo = FrameGeometry::new(T_world_rig, frame);
        let cfg = self.cfg;
        let o = geo.origin;
        let inv_v = 1.0 / cfg.voxel_size;
        let spread = pixel_spread(rays);
        let mut caster = RayCaster::new(store, &cfg, stamp, spread);
        // A bundle stands for the cone from the rig through its end voxel.
        let voxel_spread = 0.5 * 1.7321 * cfg.voxel_size;
        let mut stats = IntegrationStats::default();
        let table = &mut *self.table;
        let mask = table.len() - 1;
        let max_load = table.len() / 8 * 7;
        let mut used = 0usize;
        let mut seq = 0u32;
        let result = for_each_sample(&cfg, &geo, frame, rays, &mut stats, |s, st| {
            let (dir, range, normal, guard, clearing) = match s {
                RaySample::Surface {
                    dir,
                    range,
                    normal,
                    guard,
                } => (dir, range, normal, guard, false),
                RaySample::Clearing { dir, guard } => (dir, cfg.max_ray_length, None, guard, true),
            };
            let first = seq;
            seq = seq.wrapping_add(1);
            let vec = [dir[0] * range, dir[1] * range, dir[2] * range];
            let key = [0, 1, 2].map(|k| floor_f32((o[k] + vec[k]) * inv_v) as i32);
            let mut slot =
                (hash_index(key) ^ (clearing as u32).wrapping_mul(0x27D4_EB2F)) as usize & mask;
            loop {
                let e = &mut table[slot];
                if e.count == 0 {
                    if used >= max_load {
                        st.merge_overflow += 1;
                        return caster.cast(o, dir, range, normal, spread, guard, clearing, 1, st);
                    }
                    *e = MergeSlot {
                        key,
                        clearing,
                        count: 1,
                        sum: vec,
                        normal_sum: normal.unwrap_or([0.0; 3]),
                        normals: normal.is_some() as u32,
                        guard,
                        first,
                    };
                    used += 1;
                    return Ok(());
                }
                if e.key == key && e.clearing == clearing {
                    e.count += 1;
                    for (acc, c) in e.sum.iter_mut().zip(vec) {
                        *acc += c;
                    }
                    e.guard = e.guard.min(guard);
                    if let Some(n) = normal {
                        e.normals += 1;
                        for (acc, c) in e.normal_sum.iter_mut().zip(n) {
                            *acc += c;
                        }
                    }
                    return Ok(());
                }
                slot = (slot + 1) & mask;
            }
        });
        // Compact the bundles to the front of the table and cast them in
        // the pixel order of their first point.
        let mut n_used = 0usize;
        for k in 0..table.len() {
            if table[k].count != 0 {
                table.swap(n_used, k);
                n_used += 1;
            }
        }
        let bundles = &mut table[..n_used];
        bundles.sort_unstable_by_key(|e| e.first);
        let mut out = result;
        for e in bundles.iter_mut() {
            if out.is_ok() {
                let n =
                    libm::sqrtf(e.sum[0] * e.sum[0] + e.sum[1] * e.sum[1] + e.sum[2] * e.sum[2]);
                if n > 0.0 {
                    let dir = [e.sum[0] / n, e.sum[1] / n, e.sum[2] / n];
                    let range = if e.clearing {
                        cfg.max_ray_length
                    } else {
                        n / e.count as f32
                    };
                    let ns = e.normal_sum;
                    let nl = libm::sqrtf(dot3(ns, ns));
                    let normal =
                        (e.normals * 2 >= e.count && nl > 0.0 && nl * 2.0 >= e.normals as f32)
                            .then(|| ns.map(|c| c / nl));
                    let cone = if e.count > 1 {
                        spread.max(voxel_spread / range)
                    } else {
                        spread
                    };
                    out = caster.cast(
                        o, dir, range, normal, cone, e.guard, e.clearing, e.count, &mut stats,
                    );
                }
            }
            *e = MergeSlot::EMPTY;
        }
        out.map(|()| stats)
    }
}
