//! The odometry of the rig: tracks, landmarks, keyframes and the state
//! machine that turns frame sets into poses ([`Odometry`]).

mod interview;
mod keyframe;
mod landmarks;
#[allow(clippy::module_inception)]
mod odometry;
mod params;
mod recovery;
mod report;
mod step;
mod track;
mod warp;

pub use interview::{match_along_epipolar, match_by_point, InterViewParams, ViewRays};
pub use keyframe::{Keyframe, KeyframeObservation};
pub use landmarks::{Landmark, LandmarkId, LandmarkOrigin, Landmarks, LandmarksFull};
pub use odometry::{CameraFrame, Odometry, OdometryError, OdometryScratch, ScratchLengths};
pub use params::{KeyframePolicy, OdometryParams};
pub use report::{FrameReport, StageMicros, TrackingState};
pub use step::FrameStep;
pub use track::Track;
