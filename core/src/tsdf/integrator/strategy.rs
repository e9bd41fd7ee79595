//! The integration strategies by name, the scratch storage each needs, and
//! one call that runs any of them.

use super::{
    HybridIntegrator, IntegrationStats, Integrator, MergeSlot, MergedIntegrator,
    ProjectiveIntegrator, ProjectivePixel, SimpleIntegrator,
};
use crate::math::Se3;
use crate::tsdf::block_store::BlockStore;
use crate::tsdf::config::IntegratorConfig;
use crate::tsdf::error::TsdfError;
use crate::tsdf::frame::{DepthFrame, RayTable};

/// Which integrator fuses a frame. All take the same input and apply the
/// same per-voxel update; they differ in how rays are formed and how free
/// space is carved.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum Strategy {
    /// [`SimpleIntegrator`]: one ray per pixel, the reference the others
    /// are tested against.
    Simple,
    /// [`MergedIntegrator`]: one ray per end voxel to the mean point
    /// (Voxblox's merged integrator, the paper's baseline).
    Merged,
    /// [`HybridIntegrator`]: free space carved lazily cube by cube, one
    /// ray per pixel for the rest (the fastest).
    Hybrid,
    /// [`ProjectiveIntegrator`]: every voxel of the blocks a frame touches
    /// projected into its pixels, the CPU twin of the Vulkan integration.
    Projective,
}

impl Strategy {
    /// Every strategy, reference first.
    pub const ALL: [Strategy; 4] = [
        Strategy::Simple,
        Strategy::Merged,
        Strategy::Hybrid,
        Strategy::Projective,
    ];

    /// Lower-case name (`simple`, `merged`, `hybrid`, `projective`).
    pub const fn name(self) -> &'static str {
        match self {
            Strategy::Simple => "simple",
            Strategy::Merged => "merged",
            Strategy::Hybrid => "hybrid",
            Strategy::Projective => "projective",
        }
    }

    /// The strategy called `name` (as [`Strategy::name`] writes it).
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|s| s.name() == name)
    }

    /// Lengths of the scratch slices for frames of `width × height` pixels:
    /// `[merge table, pixels, pyramid]` (0 where the strategy needs none).
    pub const fn scratch_lens(self, width: usize, height: usize) -> [usize; 3] {
        match self {
            Strategy::Simple => [0; 3],
            Strategy::Merged => {
                let n = (2 * width * height).next_power_of_two();
                [if n < 8 { 8 } else { n }, 0, 0]
            }
            Strategy::Hybrid => [
                0,
                HybridIntegrator::pixels_len(width, height),
                HybridIntegrator::pyramid_len(width, height),
            ],
            Strategy::Projective => [
                0,
                ProjectiveIntegrator::scratch_len(width, height),
                ProjectiveIntegrator::scratch_len(width, height),
            ],
        }
    }

    /// Fuses one depth map taken at `T_world_rig` into `store` with this
    /// strategy and `cfg`, over `scratch` (slices of at least
    /// [`Strategy::scratch_lens`]; [`TsdfError::ScratchTooSmall`] otherwise).
    pub fn integrate<const S: usize>(
        self,
        cfg: IntegratorConfig,
        scratch: &mut StrategyScratch<'_>,
        store: &mut BlockStore<'_, S>,
        frame: &DepthFrame<'_>,
        rays: &RayTable<'_>,
        T_world_rig: &Se3,
    ) -> Result<IntegrationStats, TsdfError> {
        match self {
            Strategy::Simple => Integrator::<S>::integrate(
                &mut SimpleIntegrator::new(cfg)?,
                store,
                frame,
                rays,
                T_world_rig,
            ),
            Strategy::Merged => MergedIntegrator::new(cfg, scratch.merge)?.integrate(
                store,
                frame,
                rays,
                T_world_rig,
            ),
            Strategy::Hybrid => HybridIntegrator::new(cfg, scratch.pixels, scratch.pyramid)?
                .integrate(store, frame, rays, T_world_rig),
            Strategy::Projective => ProjectiveIntegrator::new(
                cfg,
                scratch.pixels,
                scratch.pyramid,
            )?
            .integrate(store, frame, rays, T_world_rig),
        }
    }
}

impl core::fmt::Display for Strategy {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(self.name())
    }
}

/// Caller storage of the strategies (see [`Strategy::scratch_lens`]): the
/// merged strategy's bundle table and the hybrid strategy's pixels and
/// pyramid (the projective strategy's pixels and ranges). Slices a strategy does not use may be empty.
pub struct StrategyScratch<'m> {
    /// [`MergedIntegrator`]'s bundle table (length a power of two).
    pub merge: &'m mut [MergeSlot],
    /// [`HybridIntegrator`]'s decoded pixels.
    pub pixels: &'m mut [ProjectivePixel],
    /// [`HybridIntegrator`]'s min/max pyramid.
    pub pyramid: &'m mut [[f32; 2]],
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip() {
        for s in Strategy::ALL {
            assert_eq!(Strategy::from_name(s.name()), Some(s));
        }
        assert_eq!(Strategy::from_name("fast"), None);
    }
}
