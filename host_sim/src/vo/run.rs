//! `omnislam vo` as a library call: the odometry over a dataset.
//!
//! Each frame set's four fisheye images are warped into hybrid images
//! (tables built once per camera), their KLT pyramids built, and the core
//! [`omnislam_core::vo::odometry::Odometry`] run on them with the frame set's depth map if the
//! [`DepthSource`] has one. Writes `OUT/trajectory.tum` (one pose per frame
//! set, `T_world_rig`, with the ground truth's timestamps when the dataset
//! has `trajectory_gt.tum`, else the frame number as the timestamp),
//! `OUT/keyframes.tum`, `OUT/vo.json` and, with the extrinsics refined,
//! `OUT/rig_refined.yaml`. The trajectory starts at the
//! ground truth's first pose where the dataset has one (so the two can be
//! compared without alignment), else at the identity.

use super::cameras::{HybridFrames, RigTables};
use super::depth_source::{DepthReader, DepthSource};
use super::setup::{
    build_odometry, odometry_params, on_odometry_thread, start_pose, OdometryBuffers, RigOdometry,
    Trajectories, CAMS,
};
use super::track_truth::{TrackTruth, TrackTruthSummary};
use crate::calib::omnimvs::write_config;
use crate::calib::rig_diff::{extrinsics_difference, ExtrinsicsDifference};
use crate::calib::RigConfig;
use crate::dataset::Dataset;
use crate::io::write_tum;
use crate::progress::Progress;
use anyhow::{bail, Context};
use omnislam_core::math::Se3;
use omnislam_core::vo::local_ba::ExtrinsicsRefinement;
use omnislam_core::vo::odometry::{FrameReport, StageMicros, TrackingState};
use omnislam_core::vo::{EquirectDepth, RigDepth};
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Settings of one odometry run.
#[derive(Clone, Debug)]
pub struct VoJob {
    /// Dataset folder (OmniMVS layout).
    pub data: PathBuf,
    /// Output folder (created).
    pub out: PathBuf,
    /// Depth maps given to the odometry.
    pub depth: DepthSource,
    /// ORB features per camera.
    pub features: usize,
    /// RANSAC seed.
    pub seed: u64,
    /// Only the first `n` frame sets (all when `None`).
    pub max_frames: Option<usize>,
    /// Recover the tracks by descriptor matching when KLT loses most of
    /// them (`OdometryParams::recovery_share`); off only to measure what
    /// the recovery does.
    pub recovery: bool,
    /// Refine the cameras' extrinsics online (local BA's back end, under a
    /// prior about the dataset's calibration) and write the refined rig as
    /// `rig_refined.yaml`.
    pub refine_extrinsics: bool,
    /// KLT expects each landmark's patch to deform as its range and the
    /// predicted motion say (`OdometryParams::predict_warp`); off only to
    /// measure what the warp does.
    pub klt_warp: bool,
    /// Compare the tracks with the simulator's truth
    /// ([`super::track_truth`]; a dataset of `omnislam sim` only).
    pub track_truth: bool,
}

impl VoJob {
    /// A run of `data` into `out` with the defaults: no depth, 600 features
    /// per camera, seed 1, every frame set, recovery on, extrinsics as
    /// calibrated.
    pub fn new(data: PathBuf, out: PathBuf) -> Self {
        Self {
            data,
            out,
            depth: DepthSource::None,
            features: 600,
            seed: 1,
            max_frames: None,
            recovery: true,
            refine_extrinsics: false,
            klt_warp: true,
            track_truth: false,
        }
    }
}

/// Milliseconds spent per stage over a run (host clock).
#[derive(Clone, Copy, Debug, Default, Serialize)]
pub struct StageTimes {
    /// Loading the images from disk.
    pub load_ms: f64,
    /// Warping the fisheye images into hybrid images and building their
    /// KLT pyramids.
    pub warp_ms: f64,
    /// Loading the depth maps.
    pub depth_ms: f64,
    /// The odometry itself (tracking, pose, keyframes, local BA).
    pub odometry_ms: f64,
    /// Of which KLT.
    pub klt_ms: f64,
    /// Of which RANSAC.
    pub ransac_ms: f64,
    /// Of which pose-only BA.
    pub pose_ba_ms: f64,
    /// Of which ORB (keyframes).
    pub orb_ms: f64,
    /// Of which landmark making and inter-view matching (keyframes).
    pub matching_ms: f64,
    /// Of which local BA (keyframes).
    pub local_ba_ms: f64,
}

impl StageTimes {
    /// Adds the core's stage times of one frame set.
    fn add(&mut self, m: &StageMicros) {
        self.klt_ms += f64::from(m.klt) / 1e3;
        self.ransac_ms += f64::from(m.ransac) / 1e3;
        self.pose_ba_ms += f64::from(m.pose_ba) / 1e3;
        self.orb_ms += f64::from(m.orb) / 1e3;
        self.matching_ms += f64::from(m.matching) / 1e3;
        self.local_ba_ms += f64::from(m.local_ba) / 1e3;
    }

    /// Every figure divided by `n` (the mean per frame set).
    pub fn per_frame(&self, n: usize) -> Self {
        let k = 1.0 / n.max(1) as f64;
        Self {
            load_ms: self.load_ms * k,
            warp_ms: self.warp_ms * k,
            depth_ms: self.depth_ms * k,
            odometry_ms: self.odometry_ms * k,
            klt_ms: self.klt_ms * k,
            ransac_ms: self.ransac_ms * k,
            pose_ba_ms: self.pose_ba_ms * k,
            orb_ms: self.orb_ms * k,
            matching_ms: self.matching_ms * k,
            local_ba_ms: self.local_ba_ms * k,
        }
    }
}

/// One frame set's line of `vo.json`.
#[derive(Clone, Debug, Serialize)]
pub struct FrameRecord {
    /// Frame number in the dataset.
    pub frame: u64,
    /// `initializing`, `tracking` or `lost`.
    pub state: &'static str,
    /// Became a keyframe.
    pub keyframe: bool,
    /// Had a depth map.
    pub depth: bool,
    /// Features tracked per camera.
    pub tracked: [u16; CAMS],
    /// Features followed after the frame set, per camera.
    pub features: [u16; CAMS],
    /// Pose correspondences per camera.
    pub correspondences: [u16; CAMS],
    /// Pose inliers per camera.
    pub inliers: [u16; CAMS],
    /// Landmarks in the map.
    pub landmarks: u32,
    /// Landmarks made.
    pub new_landmarks: u32,
    /// KLT lost most tracks and tracked again from a pose recovered by
    /// descriptor matching.
    pub recovered: bool,
    /// Odometry time, ms.
    pub odometry_ms: f64,
}

/// What a run did.
#[derive(Clone, Debug, Serialize)]
pub struct VoSummary {
    /// Frame sets processed.
    pub frames: usize,
    /// Frame sets tracked.
    pub tracked: usize,
    /// Frame sets lost.
    pub lost: usize,
    /// Keyframes made.
    pub keyframes: usize,
    /// Depth source.
    pub depth: String,
    /// Features per camera.
    pub features: usize,
    /// Frame sets whose tracks were recovered by descriptor matching.
    pub recovered: usize,
    /// With `refine_extrinsics`: how far each camera's refined extrinsics
    /// moved from the calibration.
    pub extrinsics: Option<Vec<ExtrinsicsDifference>>,
    /// With `track_truth`: the tracks against the simulator's truth.
    pub track_truth: Option<TrackTruthSummary>,
    /// Total time per stage.
    pub times: StageTimes,
    /// Per frame set.
    pub per_frame: Vec<FrameRecord>,
    /// Files written.
    #[serde(skip)]
    pub written: Vec<PathBuf>,
}

/// Runs the odometry over `job.data`, reporting each frame set to `progress`.
pub fn run_vo(job: &VoJob, progress: &dyn Progress) -> anyhow::Result<VoSummary> {
    on_odometry_thread("odometry", || run_on_this_thread(job, progress))
}

fn run_on_this_thread(job: &VoJob, progress: &dyn Progress) -> anyhow::Result<VoSummary> {
    let data = Dataset::open(&job.data)?;
    let depth = DepthReader::open(job.depth.clone(), &data)?;
    let rig = &data.config;
    let mut params = odometry_params(job.features)?;
    if !job.recovery {
        params.recovery_share = 0.0;
    }
    params.predict_warp = job.klt_warp;
    if job.refine_extrinsics {
        params.refine_extrinsics = Some(ExtrinsicsRefinement::default());
    }
    let total = job.max_frames.map_or(data.len(), |n| n.min(data.len()));
    if total == 0 {
        bail!("{}: no frame sets", job.data.display());
    }
    std::fs::create_dir_all(&job.out).with_context(|| format!("creating {}", job.out.display()))?;

    let mut tables = RigTables::new(rig)?;
    let hybrid = tables.hybrid;
    let views = tables.views()?;
    let mut frames = HybridFrames::new(&views);
    let T_rig_cam: [Se3; CAMS] = core::array::from_fn(|c| rig.cameras[c].T_rig_cam);

    let gt = data.load_gt_trajectory()?;
    let T_world_start = start_pose(gt.as_deref());
    let mut buffers = OdometryBuffers::new(&hybrid, &params)?;
    let mut odometry: Box<RigOdometry> = Box::new(build_odometry(
        &hybrid,
        T_rig_cam,
        params,
        T_world_start,
        job.seed,
    )?);

    let mut truth = match job.track_truth {
        true => Some(TrackTruth::for_dataset(&data)?),
        false => None,
    };
    progress.start(total);
    let mut times = StageTimes::default();
    let mut per_frame = Vec::with_capacity(total);
    let mut poses = Trajectories::default();
    for index in 0..total {
        let number = data.frames[index];
        let slot = index % 2;
        let t = Instant::now();
        let images = data.load_frame_set(index)?;
        times.load_ms += ms(t);
        let t = Instant::now();
        frames.load(&views, slot, &images);
        times.warp_ms += ms(t);
        let (prev, cur) = frames.frames(&views, slot);
        let t = Instant::now();
        let map = depth.frame(&data, index, number)?;
        let view = match &map {
            Some(m) => Some(
                EquirectDepth::new(
                    m.grid,
                    &m.values,
                    None,
                    m.encoding,
                    params.max_landmark_depth,
                )
                .map_err(|e| anyhow::anyhow!("depth map of frame {number}: {e:?}"))?,
            ),
            None => None,
        };
        times.depth_ms += ms(t);
        let t = Instant::now();
        let mut scratch = buffers.scratch();
        let report = odometry.process(
            &prev,
            &cur,
            view.as_ref().map(|v| v as &dyn RigDepth),
            &mut scratch,
        );
        let dt = ms(t);
        times.odometry_ms += dt;
        times.add(&report.micros);
        poses.push(
            gt.as_deref(),
            index,
            number,
            report.T_world_rig,
            report.keyframe,
        );
        per_frame.push(record(number, &report, map.is_some(), dt));
        if let (Some(truth), Some(pose)) = (&mut truth, gt.as_deref().and_then(|g| g.get(index))) {
            truth.observe(&pose.T_world_rig, &T_rig_cam, &hybrid, odometry.tracks());
        }
        progress.advance(index + 1, report.state.name());
    }

    progress.finish();
    let Trajectories {
        frames: trajectory,
        keyframes,
    } = poses;
    let traj_path = job.out.join("trajectory.tum");
    let kf_path = job.out.join("keyframes.tum");
    write_tum(&traj_path, &trajectory)?;
    write_tum(&kf_path, &keyframes)?;
    let mut written = vec![traj_path, kf_path];
    let extrinsics = match job.refine_extrinsics {
        true => {
            let (path, moved) = write_refined_rig(rig, odometry.extrinsics(), &job.out)?;
            written.push(path);
            Some(moved)
        }
        false => None,
    };
    let summary = VoSummary {
        frames: total,
        tracked: per_frame
            .iter()
            .filter(|f| f.state == TrackingState::Tracking.name())
            .count(),
        lost: per_frame
            .iter()
            .filter(|f| f.state == TrackingState::Lost.name())
            .count(),
        keyframes: keyframes.len(),
        depth: job.depth.describe(),
        features: job.features,
        recovered: per_frame.iter().filter(|f| f.recovered).count(),
        extrinsics,
        track_truth: truth.as_ref().map(TrackTruth::summary),
        times,
        per_frame,
        written: Vec::new(),
    };
    let json_path = job.out.join("vo.json");
    std::fs::write(&json_path, serde_json::to_string_pretty(&summary)?)
        .with_context(|| format!("writing {}", json_path.display()))?;
    written.push(json_path);
    Ok(VoSummary { written, ..summary })
}

/// Writes `rig` with the cameras' extrinsics `T_rig_cam` as
/// `out/rig_refined.yaml`; returns its path and how far each camera moved.
pub fn write_refined_rig(
    rig: &RigConfig,
    T_rig_cam: &[Se3; CAMS],
    out: &Path,
) -> anyhow::Result<(PathBuf, Vec<ExtrinsicsDifference>)> {
    let mut refined = rig.clone();
    for (cam, t) in refined.cameras.iter_mut().zip(T_rig_cam) {
        cam.T_rig_cam = *t;
    }
    let path = out.join("rig_refined.yaml");
    write_config(&refined, &path)?;
    Ok((path, extrinsics_difference(rig, &refined)?))
}

fn ms(t: Instant) -> f64 {
    t.elapsed().as_secs_f64() * 1e3
}

fn record(frame: u64, r: &FrameReport<CAMS>, depth: bool, odometry_ms: f64) -> FrameRecord {
    FrameRecord {
        frame,
        state: r.state.name(),
        keyframe: r.keyframe,
        depth,
        tracked: r.tracked,
        features: r.features,
        correspondences: r.correspondences,
        inliers: r.inliers,
        landmarks: r.landmarks,
        new_landmarks: r.new_landmarks,
        recovered: r.recovered,
        odometry_ms,
    }
}
