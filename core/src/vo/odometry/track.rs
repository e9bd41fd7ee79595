//! A feature followed by KLT from frame set to frame set in one camera.

use super::LandmarkId;
use crate::vo::orb::Descriptor;
use nalgebra::Vector3;

/// One tracked feature.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Track {
    /// Camera of the rig that sees it.
    pub camera: u8,
    /// Position in the camera's hybrid image, `[col, row]` (level-0 pixels).
    pub pixel: [f32; 2],
    /// Its exact unit bearing in the camera frame.
    pub bearing: Vector3<f64>,
    /// The landmark it observes, once it has one.
    pub landmark: Option<LandmarkId>,
    /// ORB descriptor at detection (for inter-view matching).
    pub descriptor: Descriptor,
    /// World ray at the first sight without a landmark, `(origin, unit
    /// direction)`: the first view of a triangulation along the track.
    pub anchor: Option<(Vector3<f64>, Vector3<f64>)>,
    /// Frame sets it has been tracked over.
    pub age: u32,
}
