//! Keyframes of the sliding window that local BA refines.

use super::LandmarkId;
use crate::math::Se3;
use nalgebra::Vector3;

/// One camera's bearing of one landmark at a keyframe.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct KeyframeObservation {
    /// Camera of the rig.
    pub camera: u8,
    /// The landmark.
    pub landmark: LandmarkId,
    /// Unit bearing in the camera frame.
    pub bearing: Vector3<f64>,
}

/// A keyframe: its pose and the landmarks it saw, at most `O`.
#[derive(Clone, Debug)]
pub struct Keyframe<const O: usize> {
    /// Index of its frame set in the run.
    pub frame: u32,
    /// Rig → world.
    pub T_world_rig: Se3,
    /// What it saw (each observation holds a reference to its landmark).
    pub observations: heapless::Vec<KeyframeObservation, O>,
}
