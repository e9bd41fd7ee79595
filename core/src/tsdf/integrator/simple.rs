//! The simple strategy: one ray per valid pixel.

use super::{
    check_sizes, for_each_sample, pixel_spread, FrameGeometry, IntegrationStats, Integrator,
    RayCaster, RaySample,
};
use crate::math::Se3;
use crate::tsdf::block_store::BlockStore;
use crate::tsdf::config::IntegratorConfig;
use crate::tsdf::error::TsdfError;
use crate::tsdf::frame::{DepthFrame, RayTable};

/// Casts a ray from the rig position to every valid pixel's point (Voxblox's
/// "simple" integrator). Exact, slowest.
#[derive(Clone, Debug)]
pub struct SimpleIntegrator {
    cfg: IntegratorConfig,
}

impl SimpleIntegrator {
    /// A simple integrator with `cfg` (validated).
    pub fn new(cfg: IntegratorConfig) -> Result<Self, TsdfError> {
        cfg.validate()?;
        Ok(Self { cfg })
    }
}

impl<const S: usize> Integrator<S> for SimpleIntegrator {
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
        let spread = pixel_spread(rays);
        let mut caster = RayCaster::new(store, &cfg, stamp, spread);
        let mut stats = IntegrationStats::default();
        for_each_sample(&cfg, &geo, frame, rays, &mut stats, |s, st| match s {
            RaySample::Surface {
                dir,
                range,
                normal,
                guard,
            } => caster.cast(geo.origin, dir, range, normal, spread, guard, false, 1, st),
            RaySample::Clearing { dir, guard } => caster.cast(
                geo.origin,
                dir,
                cfg.max_ray_length,
                None,
                spread,
                guard,
                true,
                1,
                st,
            ),
        })?;
        Ok(stats)
    }
}
