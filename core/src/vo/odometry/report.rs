//! What the odometry says about each frame set.

use crate::math::Se3;

/// The state of the odometry after a frame set.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum TrackingState {
    /// No map yet (the first frame set, or the first after a loss): the pose
    /// is the last known one and landmarks are being made.
    Initializing,
    /// The pose was estimated from tracked landmarks.
    Tracking,
    /// Too few landmarks agreed on a pose (black or noise frames, missing
    /// cameras, a view with no texture): the pose is the last known one and
    /// the next frame set initialises again from there.
    Lost,
}

impl TrackingState {
    /// Lower-case name for logs and files (`initializing`, `tracking`, `lost`).
    pub fn name(&self) -> &'static str {
        match self {
            Self::Initializing => "initializing",
            Self::Tracking => "tracking",
            Self::Lost => "lost",
        }
    }
}

/// Time of each stage of one frame set, microseconds, by the clock given to
/// [`super::Odometry::with_clock`] (all zero without one).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct StageMicros {
    /// KLT tracking of every camera.
    pub klt: u32,
    /// Multi-view P3P RANSAC.
    pub ransac: u32,
    /// Pose-only bundle adjustment.
    pub pose_ba: u32,
    /// ORB extraction (keyframes only).
    pub orb: u32,
    /// Landmarks from depth, inter-view matching and tracks (keyframes only).
    pub matching: u32,
    /// Local bundle adjustment (keyframes only).
    pub local_ba: u32,
    /// Recovery of the tracks by descriptor matching (when KLT lost most).
    pub recovery: u32,
}

/// Per-frame-set figures of the odometry.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FrameReport<const CAMS: usize> {
    /// State after this frame set.
    pub state: TrackingState,
    /// The rig's pose (rig → world).
    pub T_world_rig: Se3,
    /// This frame set became a keyframe.
    pub keyframe: bool,
    /// Features tracked by KLT into this frame set, per camera.
    pub tracked: [u16; CAMS],
    /// Features followed after this frame set (tracked plus new), per camera.
    pub features: [u16; CAMS],
    /// Landmark correspondences the pose was estimated from, per camera.
    pub correspondences: [u16; CAMS],
    /// Inliers of the final pose, per camera.
    pub inliers: [u16; CAMS],
    /// Landmarks in the map after this frame set.
    pub landmarks: u32,
    /// Landmarks made in this frame set (from depth, inter-view matches and
    /// KLT tracks).
    pub new_landmarks: u32,
    /// The camera's image was missing or had no usable content.
    pub camera_missing: [bool; CAMS],
    /// KLT lost most tracks and they were found again by descriptor
    /// matching ([`super::OdometryParams::recovery_share`]).
    pub recovered: bool,
    /// Time per stage.
    pub micros: StageMicros,
}
