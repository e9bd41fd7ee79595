//! What a local bundle adjustment is given and what it reports: keyframes,
//! landmarks, observations, options, the report and the typed errors.

use crate::math::Se3;
use nalgebra::Vector3;

/// One keyframe of the window: the pose of the rig in the world.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BaKeyframe {
    /// Rig → world (`p_world = T_world_rig · p_rig`, metres).
    pub T_world_rig: Se3,
    /// Not optimised: the gauge keyframe (at least the oldest of the
    /// window), or a keyframe outside the window that observes its
    /// landmarks (ORB-SLAM's "fixed keyframes"). Its observations still
    /// constrain the landmarks.
    pub fixed: bool,
}

/// One landmark: a point in the world.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BaLandmark {
    /// Position in the world frame (metres).
    pub position_world: Vector3<f64>,
    /// Not optimised (e.g. a landmark whose depth came from a trusted depth
    /// map). The solver also leaves a landmark fixed on its own when it has
    /// too few observations or too little parallax (see
    /// [`LocalBaOptions::min_parallax`]).
    pub fixed: bool,
}

/// One camera's bearing of one landmark from one keyframe.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BaObservation {
    /// Index into the keyframes.
    pub keyframe: usize,
    /// Index of the observing camera of the rig (into `T_rig_cam`).
    pub camera: usize,
    /// Index into the landmarks.
    pub landmark: usize,
    /// Unit bearing of the landmark in that camera's frame.
    pub bearing: Vector3<f64>,
}

/// The data of one local bundle adjustment, all borrowed from the caller.
///
/// Poses and landmarks are updated in place; `outliers` is read on entry and
/// written on return (see [`LocalBaProblem::outliers`]).
#[derive(Debug)]
pub struct LocalBaProblem<'a> {
    /// Camera → rig extrinsics of every camera (known, not optimised).
    pub T_rig_cam: &'a [Se3],
    /// The keyframes: poses to refine and fixed ones.
    pub keyframes: &'a mut [BaKeyframe],
    /// The landmarks: positions to refine and fixed ones.
    pub landmarks: &'a mut [BaLandmark],
    /// The observations, in any order.
    pub observations: &'a [BaObservation],
    /// One flag per observation. On entry, `true` leaves that observation
    /// out of the adjustment (an outlier of an earlier round); on return,
    /// every flag (left-out observations included) says whether the
    /// observation's angular error at the final estimate exceeds
    /// [`LocalBaOptions::outlier_angle`], or its point lies more than 90°
    /// off its bearing. Calling again with the returned flags is
    /// ORB-SLAM's second round without the outliers.
    pub outliers: &'a mut [bool],
}

/// Settings of the Levenberg–Marquardt loop and its robust kernel.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LocalBaOptions {
    /// Most linear solves (accepted and rejected steps together).
    pub max_iterations: usize,
    /// Huber scale on the tangent-plane residual (≈ the angle, radians):
    /// errors below it count squared, above it linearly.
    pub huber_scale: f64,
    /// An observation whose angular error (radians) at the final estimate
    /// exceeds this is flagged an outlier.
    pub outlier_angle: f64,
    /// A landmark with fewer active observations than this is left fixed.
    pub min_landmark_observations: usize,
    /// A landmark is left fixed unless some ray to it (from an observing
    /// camera's centre, at the initial estimate) makes at least this angle
    /// (radians) with the ray of its first observation: without parallax
    /// its depth is unconstrained and would make the system singular.
    pub min_parallax: f64,
    /// A free keyframe with fewer active observations than this is an
    /// error ([`LocalBaError::TooFewObservations`]).
    pub min_keyframe_observations: usize,
    /// Initial damping `λ` (Marquardt's scaling: `H + λ·diag(H)`).
    pub initial_lambda: f64,
    /// Stop when an accepted step lowers the cost by less than this
    /// fraction of it.
    pub function_tolerance: f64,
    /// Stop when no component of a step exceeds this (metres or radians).
    pub step_tolerance: f64,
    /// Stop when no component of the gradient exceeds this.
    pub gradient_tolerance: f64,
}

impl Default for LocalBaOptions {
    /// 10 iterations; Huber and outlier thresholds of 0.01 rad (ORB-SLAM's
    /// `√5.991 σ` for σ ≈ 1 px at 240 px/rad); 2 observations and 1° of
    /// parallax for a landmark to move; 10 observations per free keyframe.
    fn default() -> Self {
        Self {
            max_iterations: 10,
            huber_scale: 0.01,
            outlier_angle: 0.01,
            min_landmark_observations: 2,
            min_parallax: 1.0_f64.to_radians(),
            min_keyframe_observations: 10,
            initial_lambda: 1e-4,
            function_tolerance: 1e-6,
            step_tolerance: 1e-9,
            gradient_tolerance: 1e-12,
        }
    }
}

/// Why the Levenberg–Marquardt loop stopped.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum Termination {
    /// Neither a keyframe nor a landmark is free: nothing was solved.
    NothingToOptimise,
    /// [`LocalBaOptions::max_iterations`] solves were made.
    MaxIterations,
    /// The relative cost decrease fell below the function tolerance.
    CostConverged,
    /// The step fell below the step tolerance.
    StepConverged,
    /// The gradient fell below the gradient tolerance.
    GradientConverged,
    /// The damping grew past its limit without a step that lowers the cost.
    DampingLimit,
}

/// What one local bundle adjustment did.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LocalBaReport {
    /// Linear solves made (accepted and rejected steps).
    pub iterations: usize,
    /// Steps accepted.
    pub accepted_steps: usize,
    /// Robust cost `½ Σ ρ(|r|²)` at the start (radians²).
    pub initial_cost: f64,
    /// Robust cost at the end (radians²).
    pub final_cost: f64,
    /// Keyframes optimised.
    pub free_keyframes: usize,
    /// Landmarks optimised.
    pub free_landmarks: usize,
    /// Landmarks the solver left fixed for too few observations or too
    /// little parallax (not counting those the caller fixed).
    pub landmarks_left_fixed: usize,
    /// Observations in the cost (those not flagged on entry).
    pub active_observations: usize,
    /// Observations flagged outliers on return.
    pub outliers: usize,
    /// Why the loop stopped.
    pub termination: Termination,
}

/// Why a local bundle adjustment was refused. Nothing is modified when one
/// is returned.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum LocalBaError {
    /// An observation names a keyframe that does not exist.
    KeyframeIndex {
        /// Index of the observation.
        observation: usize,
    },
    /// An observation names a camera that does not exist.
    CameraIndex {
        /// Index of the observation.
        observation: usize,
    },
    /// An observation names a landmark that does not exist.
    LandmarkIndex {
        /// Index of the observation.
        observation: usize,
    },
    /// A bearing is not finite or not of unit length (±1e-6).
    BadBearing {
        /// Index of the observation.
        observation: usize,
    },
    /// A keyframe pose is not finite.
    NonFiniteKeyframe {
        /// Index of the keyframe.
        keyframe: usize,
    },
    /// A landmark position is not finite.
    NonFiniteLandmark {
        /// Index of the landmark.
        landmark: usize,
    },
    /// A camera's extrinsics are not finite.
    NonFiniteExtrinsics {
        /// Index of the camera.
        camera: usize,
    },
    /// The outlier flags are not one per observation.
    OutlierFlagsLength {
        /// Number of observations.
        expected: usize,
        /// Length of the flags slice.
        got: usize,
    },
    /// The real-valued scratch is shorter than [`scratch_len`] says.
    RealScratchTooShort {
        /// Needed length.
        needed: usize,
        /// Given length.
        got: usize,
    },
    /// The index scratch is shorter than [`scratch_len`] says.
    IndexScratchTooShort {
        /// Needed length.
        needed: usize,
        /// Given length.
        got: usize,
    },
    /// A free keyframe has fewer active observations than
    /// [`LocalBaOptions::min_keyframe_observations`].
    TooFewObservations {
        /// Index of the keyframe.
        keyframe: usize,
        /// Its active observations.
        observations: usize,
    },
    /// No keyframe and no landmark is fixed: the whole problem could slide
    /// and turn freely (a 6-dof gauge freedom).
    NoGaugeFix,
    /// An option is out of range (a non-positive or non-finite threshold or
    /// damping).
    BadOptions,
}

/// Scratch lengths one adjustment needs: `reals` values of `f64` and
/// `indices` values of `usize`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ScratchLen {
    /// Length of the `f64` scratch.
    pub reals: usize,
    /// Length of the `usize` scratch.
    pub indices: usize,
}

/// Scratch needed for `keyframes` keyframes, `cameras` cameras,
/// `landmarks` landmarks and `observations` observations: 24 reals per
/// observation, 27 per landmark, 55 per keyframe, 12 per camera and 12 per
/// keyframe and camera, and the dense reduced camera system `(6K)² + 6K` (K keyframes:
/// sized for all of them free); two indices per observation, two per
/// landmark and one per keyframe.
pub const fn scratch_len(
    keyframes: usize,
    cameras: usize,
    landmarks: usize,
    observations: usize,
) -> ScratchLen {
    // Saturating: a size past usize::MAX (possible on 32-bit targets) asks
    // for more scratch than any slice has, so it is a typed error, not a
    // wrapped length or an overflow panic.
    const fn mul(a: usize, b: usize) -> usize {
        a.saturating_mul(b)
    }
    let n = mul(6, keyframes);
    let reals = mul(OBS_REALS, observations)
        .saturating_add(mul(LANDMARK_REALS, landmarks))
        .saturating_add(mul(KEYFRAME_REALS, keyframes))
        .saturating_add(mul(PAIR_REALS, mul(keyframes, cameras)))
        .saturating_add(mul(CAMERA_REALS, cameras))
        .saturating_add(mul(n, n))
        .saturating_add(n);
    let indices = mul(2, observations)
        .saturating_add(mul(2, landmarks))
        .saturating_add(1)
        .saturating_add(keyframes);
    ScratchLen { reals, indices }
}

/// Reals per observation: the 6 × 3 block `w·J_poseᵀ·J_landmark` and the
/// bearing's 2 × 3 tangent basis.
pub(crate) const OBS_REALS: usize = 24;
/// Reals per landmark: `V` (9), gradient (3), `V⁻¹` (9), step (3), backup (3).
pub(crate) const LANDMARK_REALS: usize = 27;
/// Reals per keyframe: `U` (36), gradient (6), step (6), backup (7).
pub(crate) const KEYFRAME_REALS: usize = 55;
/// Reals per (keyframe, camera): `T_cam_world` as a 3 × 3 matrix and a
/// translation.
pub(crate) const PAIR_REALS: usize = 12;
/// Reals per camera: `T_rig_cam` as a 3 × 3 matrix and a translation.
pub(crate) const CAMERA_REALS: usize = 12;
