//! The odometry's settings.

use super::InterViewParams;
use crate::vo::klt::KltParams;
use crate::vo::local_ba::{ExtrinsicsRefinement, LocalBaOptions};
use crate::vo::orb::OrbParams;
use crate::vo::{PoseBaParams, RansacParams};

/// When a frame set becomes a keyframe: the first rule that holds.
///
/// A keyframe is where features are replenished, landmarks are made and
/// local BA runs, so the rule trades cost against how fresh the map is.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct KeyframePolicy {
    /// At most this many frame sets between keyframes.
    pub max_frames: u32,
    /// When the landmarks tracked fall below this fraction of those at the
    /// last keyframe.
    pub min_tracked_ratio: f32,
    /// When the rig has moved farther than this since the last keyframe, metres.
    pub max_translation: f64,
    /// When the rig has turned more than this since the last keyframe, radians.
    pub max_rotation: f64,
}

impl Default for KeyframePolicy {
    /// Every 5th frame set at most, 60 % of the landmarks left, 3 m, 15°.
    fn default() -> Self {
        Self {
            max_frames: 5,
            min_tracked_ratio: 0.6,
            max_translation: 3.0,
            max_rotation: 15f64.to_radians(),
        }
    }
}

/// Settings of [`super::Odometry`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OdometryParams {
    /// Features per camera (ORB budget): 600 outdoor, 400 indoor (the paper's).
    pub features_per_camera: usize,
    /// ORB extraction.
    pub orb: OrbParams,
    /// KLT tracking.
    pub klt: KltParams,
    /// Side of the occupancy cells (hybrid pixels): new features go only
    /// into cells without a tracked one.
    pub cell_size: u32,
    /// Multi-view P3P RANSAC.
    pub ransac: RansacParams,
    /// Pose-only bundle adjustment.
    pub pose_ba: PoseBaParams,
    /// Local bundle adjustment over the keyframe window.
    pub local_ba: LocalBaOptions,
    /// Inter-view matching.
    pub interview: InterViewParams,
    /// Keyframe rule.
    pub keyframe: KeyframePolicy,
    /// Fewest pose inliers (all cameras) for the frame set to count as tracked.
    pub min_inliers: usize,
    /// Smallest confidence of a depth-map sample that makes a landmark.
    pub min_depth_confidence: f32,
    /// Farthest landmark made from depth or triangulation, metres.
    pub max_landmark_depth: f64,
    /// Smallest parallax of a landmark triangulated along a KLT track, radians.
    pub temporal_min_parallax: f64,
    /// At a keyframe, a track moves onto the fresh ORB corner within this
    /// many pixels whose descriptor matches its own (0 = never).
    pub snap_radius: f32,
    /// KLT expects each landmark's patch to deform as the landmark's range
    /// and the predicted motion say ([`super::warp`]); `false` tracks every
    /// patch as a pure translation.
    pub predict_warp: bool,
    /// Tracks older than this many frame sets are dropped at a keyframe and
    /// found afresh (0 = never): KLT's position drifts along a long track.
    pub max_track_age: u32,
    /// Local BA leaves the landmarks made from depth where the map put them.
    pub fix_depth_landmarks: bool,
    /// Largest angular error of a new landmark in the views that made it, radians.
    pub max_new_landmark_error: f64,
    /// When KLT keeps fewer than this share of the tracks with a landmark
    /// (a turn the constant-velocity prediction did not foresee), the
    /// tracks are matched again by descriptor to fresh ORB features and the
    /// pose found from those matches (0 = never).
    pub recovery_share: f32,
    /// Refine the cameras' `T_rig_cam` after each local BA (ROVO's online
    /// extrinsics), under a prior about the calibration given to
    /// [`super::Odometry::new`]; `None` (the default) keeps the
    /// calibration.
    pub refine_extrinsics: Option<ExtrinsicsRefinement>,
}

impl Default for OdometryParams {
    fn default() -> Self {
        Self {
            features_per_camera: 600,
            orb: OrbParams::default(),
            klt: KltParams::default(),
            cell_size: 16,
            ransac: RansacParams::default(),
            pose_ba: PoseBaParams {
                start_from_flags: true,
                ..PoseBaParams::default()
            },
            local_ba: LocalBaOptions::default(),
            interview: InterViewParams::default(),
            keyframe: KeyframePolicy::default(),
            min_inliers: 30,
            min_depth_confidence: 0.0,
            max_landmark_depth: 40.0,
            temporal_min_parallax: 2f64.to_radians(),
            fix_depth_landmarks: true,
            predict_warp: true,
            max_track_age: 0,
            snap_radius: 3.0,
            max_new_landmark_error: 0.5f64.to_radians(),
            recovery_share: 0.5,
            refine_extrinsics: None,
        }
    }
}
