//! What every host driver of the odometry sets up the same way: its
//! capacities, its parameters, the scratch it lends the core, its start
//! pose and the thread it runs on.

use crate::io::TumPose;
use anyhow::{bail, Context};
use omnislam_core::math::Se3;
use omnislam_core::vo::hybrid::HybridProjection;
use omnislam_core::vo::local_ba::{BaLandmark, BaObservation};
use omnislam_core::vo::odometry::{Odometry, OdometryParams, OdometryScratch};
use omnislam_core::vo::orb::{scratch_len as orb_scratch_len, OrbParams};
use std::time::Instant;

/// Cameras of the rig.
pub const CAMS: usize = 4;
/// Tracked features, all cameras together.
pub const MAX_TRACKS: usize = 4096;
/// Landmarks.
pub const MAX_LANDMARKS: usize = 16384;
/// Keyframes in the local BA window.
pub const WINDOW: usize = 6;
/// Observations per keyframe.
pub const MAX_KF_OBSERVATIONS: usize = 2400;
/// Levels of the KLT pyramids.
pub const LEVELS: usize = 4;

/// The odometry the host runs.
pub type RigOdometry = Odometry<CAMS, MAX_TRACKS, MAX_LANDMARKS, WINDOW, MAX_KF_OBSERVATIONS>;

/// The odometry's parameters with `features` ORB features per camera
/// (checked against the track capacity).
pub fn odometry_params(features: usize) -> anyhow::Result<OdometryParams> {
    if features == 0 || features > MAX_TRACKS / CAMS {
        bail!("--features must be 1 … {}", MAX_TRACKS / CAMS);
    }
    let params = OdometryParams::default();
    Ok(OdometryParams {
        features_per_camera: features,
        orb: omnislam_core::vo::orb::OrbParams {
            features,
            ..params.orb
        },
        ..params
    })
}

/// Where a run starts: the ground truth's first pose where the dataset has
/// one (so the two compare without alignment), else the identity.
pub fn start_pose(gt: Option<&[TumPose]>) -> Se3 {
    gt.and_then(|g| g.first())
        .map_or(Se3::identity(), |p| p.T_world_rig)
}

/// The trajectories a run writes: every frame set's pose and the
/// keyframes', stamped with the ground truth's timestamps where the dataset
/// has them, else with the frame number.
#[derive(Clone, Debug, Default)]
pub struct Trajectories {
    /// One pose per frame set.
    pub frames: Vec<TumPose>,
    /// The keyframes' poses.
    pub keyframes: Vec<TumPose>,
}

impl Trajectories {
    /// Records frame set `index` (number `number`) at `T_world_rig`.
    pub fn push(
        &mut self,
        gt: Option<&[TumPose]>,
        index: usize,
        number: u64,
        T_world_rig: Se3,
        keyframe: bool,
    ) {
        let t = gt.and_then(|g| g.get(index)).map_or(number as f64, |p| p.t);
        let pose = TumPose { t, T_world_rig };
        self.frames.push(pose);
        if keyframe {
            self.keyframes.push(pose);
        }
    }
}

/// Builds the odometry of a rig of `hybrid` images and `T_rig_cam`
/// extrinsics at `T_world_start`, RANSAC seeded by `seed`, timed by the
/// host clock.
pub fn build_odometry(
    hybrid: &[HybridProjection; CAMS],
    T_rig_cam: [Se3; CAMS],
    params: OdometryParams,
    T_world_start: Se3,
    seed: u64,
) -> anyhow::Result<RigOdometry> {
    Ok(
        Odometry::new(params, *hybrid, T_rig_cam, T_world_start, seed)
            .map_err(|e| anyhow::anyhow!("odometry: {e:?}"))?
            .with_clock(host_micros),
    )
}

/// Bytes of ORB scratch for the largest image of the `hybrid` projections
/// with `orb`'s settings (one buffer serves every camera).
pub fn orb_scratch_bytes(hybrid: &[HybridProjection], orb: &OrbParams) -> anyhow::Result<usize> {
    let mut bytes = 0;
    for h in hybrid {
        let size = h.image_size();
        let len = orb_scratch_len(size.width as usize, size.height as usize, orb)
            .map_err(|e| anyhow::anyhow!("ORB: {e:?}"))?;
        bytes = bytes.max(len);
    }
    Ok(bytes)
}

/// The memory the core odometry borrows on every frame set, owned here.
pub struct OdometryBuffers {
    orb: Vec<u8>,
    ba_landmarks: Vec<BaLandmark>,
    ba_observations: Vec<BaObservation>,
    ba_outliers: Vec<bool>,
    ba_reals: Vec<f64>,
    ba_indices: Vec<usize>,
}

impl OdometryBuffers {
    /// Room for an odometry of `params` on `hybrid` images (ORB's scratch
    /// sized for the largest of them).
    pub fn new(hybrid: &[HybridProjection; CAMS], params: &OdometryParams) -> anyhow::Result<Self> {
        let orb_len = orb_scratch_bytes(hybrid, &params.orb)?;
        let need = OdometryScratch::required(CAMS, MAX_LANDMARKS, WINDOW, MAX_KF_OBSERVATIONS);
        let no_landmark = BaLandmark {
            position_world: nalgebra::Vector3::zeros(),
            fixed: true,
        };
        let no_observation = BaObservation {
            keyframe: 0,
            camera: 0,
            landmark: 0,
            bearing: nalgebra::Vector3::z(),
        };
        Ok(Self {
            orb: vec![0u8; orb_len],
            ba_landmarks: vec![no_landmark; need.ba_landmarks],
            ba_observations: vec![no_observation; need.ba_observations],
            ba_outliers: vec![false; need.ba_observations],
            ba_reals: vec![0.0; need.ba_reals],
            ba_indices: vec![0usize; need.ba_indices],
        })
    }

    /// The buffers as the core borrows them.
    pub fn scratch(&mut self) -> OdometryScratch<'_> {
        OdometryScratch {
            orb: &mut self.orb,
            ba_landmarks: &mut self.ba_landmarks,
            ba_observations: &mut self.ba_observations,
            ba_outliers: &mut self.ba_outliers,
            ba_reals: &mut self.ba_reals,
            ba_indices: &mut self.ba_indices,
        }
    }
}

/// Microseconds since the first call: the clock the core times its stages
/// with.
pub fn host_micros() -> u64 {
    static START: std::sync::OnceLock<Instant> = std::sync::OnceLock::new();
    START.get_or_init(Instant::now).elapsed().as_micros() as u64
}

/// Stack of the thread the odometry runs on: its state is a few megabytes
/// of fixed-capacity arrays, built by value (as on the board, where it sits
/// in a `static`) before it is boxed.
const ODOMETRY_STACK: usize = 64 << 20;

/// Runs `f` on a thread named `name` with a stack large enough to build
/// the odometry by value, and returns its result.
pub fn on_odometry_thread<R: Send>(
    name: &str,
    f: impl FnOnce() -> anyhow::Result<R> + Send,
) -> anyhow::Result<R> {
    std::thread::scope(|scope| {
        std::thread::Builder::new()
            .name(name.into())
            .stack_size(ODOMETRY_STACK)
            .spawn_scoped(scope, f)
            .with_context(|| format!("starting the {name} thread"))?
            .join()
            .map_err(|_| anyhow::anyhow!("the {name} thread panicked"))?
    })
}
