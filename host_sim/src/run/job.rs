//! What `omnislam run` is asked to do, and what it reports.

use crate::depth::{Backend, SweepSettings};
use crate::map::{MapParams, Strategy};
use omnislam_core::pipeline::DepthSchedule;
use serde::Serialize;
use std::path::PathBuf;

/// Settings of one run of the system.
#[derive(Clone, Debug)]
pub struct RunJob {
    /// Dataset folder (OmniMVS layout).
    pub data: PathBuf,
    /// Output folder (created; a former run's entries in it are replaced).
    pub out: PathBuf,
    /// Depth backend; default Vulkan (the CPU when no driver exists).
    pub backend: Backend,
    /// Which frame sets get a depth map; default every keyframe.
    pub schedule: DepthSchedule,
    /// The sweep's shape and parameters; default the design's.
    pub sweep: SweepSettings,
    /// TSDF voxel edge, metres; default 0.15.
    pub voxel: f32,
    /// TSDF block capacity; default 100 000.
    pub max_blocks: usize,
    /// ORB features per camera; default 600.
    pub features: usize,
    /// RANSAC seed; default 1.
    pub seed: u64,
    /// Only the first `n` frame sets (all when `None`).
    pub max_frames: Option<usize>,
    /// Compute each depth map before the odometry goes on (the baseline of
    /// the throughput benchmark); default off: beside it.
    pub serial: bool,
    /// Distance thresholds of the map evaluation, metres; default 0.1,
    /// 0.2, 0.3.
    pub thresholds: Vec<f64>,
    /// Depth maps shown in the report; default 4.
    pub previews: usize,
    /// Close loops after the run (`trajectory_closed.tum`, `loops.json`,
    /// `mesh_closed.ply`, see [`crate::loop_closing`]); default on (it
    /// measured better on every revisit route and found no false loop on
    /// the routes without one, `docs/loop-closure.md`).
    pub loop_closing: bool,
    /// Refine the cameras' extrinsics online in the odometry (under a prior
    /// about the calibration) and write the refined rig as
    /// `rig_refined.yaml`; default off.
    pub refine_extrinsics: bool,
    /// KLT expects each landmark's patch to deform as its range and the
    /// predicted motion say (`OdometryParams::predict_warp`); default on,
    /// off only to measure what it does.
    pub klt_warp: bool,
}

impl RunJob {
    /// A run of `data` into `out` with the defaults.
    pub fn new(data: PathBuf, out: PathBuf) -> Self {
        Self {
            data,
            out,
            backend: Backend::Vulkan,
            schedule: DepthSchedule::Keyframes,
            sweep: SweepSettings::default(),
            voxel: 0.15,
            max_blocks: 100_000,
            features: 600,
            seed: 1,
            max_frames: None,
            serial: false,
            thresholds: vec![0.1, 0.2, 0.3],
            previews: 4,
            loop_closing: true,
            refine_extrinsics: false,
            klt_warp: true,
        }
    }

    /// The map settings: the `omnislam map` defaults with this run's voxel
    /// and capacity (depth and poses are the pipeline's own).
    pub fn map_params(&self) -> MapParams {
        MapParams {
            voxel: self.voxel,
            max_blocks: self.max_blocks,
            strategy: Strategy::Hybrid,
            ..MapParams::default()
        }
    }

    /// The schedule as `run.json` and the report write it.
    pub fn schedule_name(&self) -> String {
        match self.schedule {
            DepthSchedule::Keyframes => "keyframe".into(),
            DepthSchedule::Every(k) => format!("every {k}"),
        }
    }
}

/// Milliseconds per frame set of each stage (means over the run).
#[derive(Clone, Copy, Debug, Default, Serialize)]
pub struct StageMs {
    /// Loading the images.
    pub load: f64,
    /// Warping them into hybrid images and building their pyramids.
    pub warp: f64,
    /// Tracking and pose (KLT, RANSAC, pose-only BA).
    pub tracking: f64,
    /// Keyframe ORB features (beside the depth).
    pub keyframe_features: f64,
    /// Waiting for the depth map.
    pub depth_wait: f64,
    /// Keyframe landmarks and local BA.
    pub keyframe: f64,
    /// Handing the map to the TSDF thread.
    pub integration_queue: f64,
    /// The whole frame set, wall clock.
    pub frame: f64,
}

impl StageMs {
    /// The stages with the names the tables of `bench run` and the report
    /// show, in pipeline order, the wall clock last.
    pub fn rows(&self) -> [(&'static str, f64); 8] {
        [
            ("load images", self.load),
            ("hybrid warp + pyramids", self.warp),
            ("tracking (KLT, RANSAC, pose BA)", self.tracking),
            ("keyframe ORB", self.keyframe_features),
            ("waiting for depth", self.depth_wait),
            ("keyframe landmarks + local BA", self.keyframe),
            ("queueing the TSDF", self.integration_queue),
            ("frame set (wall clock)", self.frame),
        ]
    }
}

/// Work done beside the odometry, per run.
#[derive(Clone, Copy, Debug, Default, Serialize)]
pub struct BesideWork {
    /// Depth maps computed.
    pub depth_maps: usize,
    /// Depth estimation, ms per map.
    pub depth_ms_per_map: f64,
    /// Writing a map's files, ms per map.
    pub depth_write_ms_per_map: f64,
    /// Share of the depth thread's time hidden behind the odometry (1: the
    /// odometry never waited; 0: it waited for all of it).
    pub depth_overlap: f64,
    /// Maps fused.
    pub fused: usize,
    /// TSDF integration, ms per map.
    pub integration_ms_per_map: f64,
    /// Voxel updates dropped because the block store was full.
    pub voxels_dropped: u64,
    /// TSDF blocks at the end.
    pub blocks: usize,
}

/// One frame set's line of `run.json`.
#[derive(Clone, Debug, Serialize)]
pub struct FrameLine {
    /// Frame number in the dataset.
    pub frame: u64,
    /// `initializing`, `tracking` or `lost`.
    pub state: &'static str,
    /// Became a keyframe.
    pub keyframe: bool,
    /// Got a depth map.
    pub depth: bool,
    /// Its depth was fused.
    pub fused: bool,
    /// Pose inliers, all cameras.
    pub inliers: u32,
    /// Wall time of the frame set, ms.
    pub ms: f64,
}

/// What a run did: the contents of `run.json`.
#[derive(Clone, Debug, Serialize)]
pub struct RunSummary {
    /// The dataset.
    pub data: String,
    /// Settings: backend, depth schedule, voxel, features, seed, serial.
    pub settings: serde_json::Value,
    /// Frame sets in the dataset (or the selection).
    pub frames_total: usize,
    /// Frame sets processed.
    pub frames: usize,
    /// Stopped by SIGINT before the end.
    pub interrupted: bool,
    /// Frame sets per state.
    pub tracked: usize,
    /// Frame sets lost.
    pub lost: usize,
    /// Frame sets initialising.
    pub initializing: usize,
    /// Keyframes.
    pub keyframes: usize,
    /// Depth backend in use.
    pub backend: String,
    /// Frame sets per second of the loop (wall clock).
    pub frames_per_second: f64,
    /// Per stage, ms per frame set.
    pub stages_ms: StageMs,
    /// Depth and TSDF threads.
    pub beside: BesideWork,
    /// Meshing at the end, ms.
    pub meshing_ms: f64,
    /// Mesh size.
    pub mesh_vertices: usize,
    /// Mesh triangles.
    pub mesh_triangles: usize,
    /// Whole run, seconds (setup, loop, mesh, metrics, report).
    pub wall_s: f64,
    /// Per frame set.
    pub per_frame: Vec<FrameLine>,
    /// Files written.
    #[serde(skip)]
    pub written: Vec<PathBuf>,
    /// The metrics, when the dataset has ground truth.
    #[serde(skip)]
    pub metrics: Option<serde_json::Value>,
    /// Loop closing, when it was on.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub loop_closing: Option<crate::loop_closing::LoopClosingSummary>,
    /// With `refine_extrinsics`: how far each camera's refined extrinsics
    /// moved from the calibration.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub extrinsics: Option<Vec<crate::calib::rig_diff::ExtrinsicsDifference>>,
}
