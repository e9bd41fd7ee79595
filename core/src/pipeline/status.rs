//! What the pipeline says about itself between frame sets.

use super::MapStats;
use crate::math::Se3;
use crate::vo::odometry::TrackingState;

/// Time of each stage of the pipeline, microseconds (by the clock given to
/// [`super::Pipeline::with_clock`]; all zero without one).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct PipelineMicros {
    /// Tracking and pose (KLT, RANSAC, pose-only BA).
    pub tracking: u64,
    /// The keyframe's ORB features (beside an asynchronous depth).
    pub keyframe_features: u64,
    /// Waiting for the depth map: the time spent in the estimator's calls
    /// (zero when an asynchronous estimator had it ready; the whole
    /// estimate for a synchronous one).
    pub depth_wait: u64,
    /// The keyframe's landmarks and local BA.
    pub keyframe: u64,
    /// Handing the map to the integrator (the fusion itself where the
    /// integrator is synchronous).
    pub integration: u64,
}

impl PipelineMicros {
    /// The sum of every stage.
    pub fn total(&self) -> u64 {
        self.tracking + self.keyframe_features + self.depth_wait + self.keyframe + self.integration
    }

    /// Adds `other` stage by stage.
    pub fn add(&mut self, other: &Self) {
        self.tracking += other.tracking;
        self.keyframe_features += other.keyframe_features;
        self.depth_wait += other.depth_wait;
        self.keyframe += other.keyframe;
        self.integration += other.integration;
    }
}

/// The state of a run after its last frame set.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PipelineStatus {
    /// Frame sets processed.
    pub frames: u32,
    /// Tracking state after the last one.
    pub state: TrackingState,
    /// The rig's pose after the last one (rig → world).
    pub T_world_rig: Se3,
    /// Keyframes made.
    pub keyframes: u32,
    /// Frame sets tracked.
    pub tracked: u32,
    /// Frame sets lost.
    pub lost: u32,
    /// Depth maps computed.
    pub depth_maps: u32,
    /// Depth maps given to the map (the others had no trusted pose).
    pub fused: u32,
    /// The map's figures, as its integrator knows them.
    pub map: MapStats,
    /// Time per stage of the last frame set.
    pub last: PipelineMicros,
    /// Time per stage over the run.
    pub total: PipelineMicros,
}
