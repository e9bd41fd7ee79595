//! Where the pipeline puts its depth: a TSDF map (or anything that fuses
//! depth maps at poses).

use super::DepthMapRef;
use crate::math::Se3;

/// Figures of a map, as far as its integrator knows them.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct MapStats {
    /// Depth maps fused.
    pub frames: u32,
    /// Blocks allocated.
    pub blocks: u32,
    /// Block capacity.
    pub block_capacity: u32,
    /// Voxel updates dropped because the block store was full.
    pub voxels_dropped: u64,
}

/// Fuses depth maps at poses.
///
/// An asynchronous implementation copies the map in
/// [`integrate`](Self::integrate) and fuses it elsewhere; its
/// [`stats`](Self::stats) then say what has been fused so far.
pub trait MapIntegrator {
    /// Why a map could not be fused.
    type Error;

    /// Fuses `depth`, the map of frame set `frame`, taken at `T_world_rig`
    /// (rig → world).
    fn integrate(
        &mut self,
        frame: u32,
        depth: &DepthMapRef<'_>,
        T_world_rig: &Se3,
    ) -> Result<(), Self::Error>;

    /// The map's figures so far.
    fn stats(&self) -> MapStats;
}
