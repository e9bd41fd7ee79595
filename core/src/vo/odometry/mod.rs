//! The odometry of the rig: tracks, landmarks, keyframes and the state
//! machine that turns frame sets into poses.

mod interview;
mod landmarks;

pub use interview::{match_along_epipolar, match_by_point, InterViewParams, ViewRays};
pub use landmarks::{Landmark, LandmarkId, LandmarkOrigin, Landmarks, LandmarksFull};
