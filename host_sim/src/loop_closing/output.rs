//! The loop closer of a run: keyframes captured as the odometry makes
//! them, and after the run the loops, the corrected trajectory, the global
//! map and their files (`trajectory_closed.tum`, `loops.json`,
//! `mesh_closed.ply`).

use super::close::frame_keyframes;
use super::keyframe::KeyframeOrb;
use super::{close_trajectory, detect_loops, DetectParams, Detection, GraphParams, LoopKeyframe};
use crate::io::depth_output::DepthMeta;
use crate::io::{write_tum, TumPose};
use crate::map::job::{integrator_config, mesh_config};
use crate::map::{write_ply, HostTsdf, MapParams};
use crate::vo::{RigOdometry, CAMS, LEVELS};
use anyhow::Context;
use omnislam_core::math::Se3;
use omnislam_core::sweep::EquirectGrid;
use omnislam_core::tsdf::DepthEncoding;
use omnislam_core::vo::hybrid::HybridProjection;
use omnislam_core::vo::odometry::CameraFrame;
use omnislam_core::vo::orb::OrbParams;
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// The files the loop closer writes into a run's folder.
pub const LOOP_CLOSING_FILES: [&str; 3] =
    ["trajectory_closed.tum", "loops.json", "mesh_closed.ply"];

/// One accepted loop as `loops.json` lists it.
#[derive(Clone, Debug, Serialize)]
pub struct LoopLine {
    /// The loop as detected.
    #[serde(flatten)]
    pub edge: super::LoopEdge,
    /// Measured `T_cand_query`: translation (m) and rotation (deg).
    pub translation_m: f64,
    /// Its rotation angle, degrees.
    pub rotation_deg: f64,
    /// Ground truth distance between the two rigs (m), where known.
    pub gt_distance_m: Option<f64>,
    /// Translation error of `T_cand_query` against the ground truth (m).
    pub gt_error_m: Option<f64>,
    /// Rotation error against the ground truth (deg).
    pub gt_error_deg: Option<f64>,
}

/// The `loop_closing` section of `run.json`.
#[derive(Clone, Debug, Serialize)]
pub struct LoopClosingSummary {
    /// Keyframes captured.
    pub keyframes: usize,
    /// Mean ORB features detected per keyframe (the query side, all cameras).
    pub features_per_keyframe: f64,
    /// The detector's counts and times.
    pub detection: Detection,
    /// The pose graph, when at least one loop was found.
    pub graph: Option<super::ClosedTrajectory>,
    /// Loop detection, ms in all.
    pub detect_ms: f64,
    /// Pose graph and correction, ms.
    pub graph_ms: f64,
    /// Rebuilding the global map, ms.
    pub map_ms: f64,
    /// The closed trajectory (the odometry's when no loop was found).
    #[serde(skip)]
    pub trajectory: Vec<TumPose>,
    /// Files written.
    #[serde(skip)]
    pub written: Vec<PathBuf>,
}

/// Keyframes captured during a run.
pub struct LoopCloser {
    keyframes: Vec<LoopKeyframe>,
    orb: KeyframeOrb,
}

/// What the run hands the loop closer at its end.
pub struct RunEnd<'a> {
    /// The run's folder.
    pub out: &'a Path,
    /// The odometry's trajectory, one pose per frame set.
    pub trajectory: &'a [TumPose],
    /// Indices of the frame sets whose depth was fused.
    pub fused: &'a [usize],
    /// Frame numbers of the dataset (index → number, the depth files' names).
    pub numbers: &'a [u64],
    /// Ground truth, one pose per frame set, where the dataset has it.
    pub gt: Option<&'a [TumPose]>,
    /// The rig's cam→rig poses.
    pub T_rig_cam: [Se3; CAMS],
    /// The run's map settings (the global map uses the same).
    pub map: MapParams,
    /// The detector's seed.
    pub seed: u64,
}

impl LoopCloser {
    /// No keyframes yet; keyframes will be described by ORB features of
    /// `orb` (the odometry's settings) in images of the `hybrid`
    /// projections.
    pub fn new(hybrid: &[HybridProjection; CAMS], orb: OrbParams) -> anyhow::Result<Self> {
        Ok(Self {
            keyframes: Vec::new(),
            orb: KeyframeOrb::new(hybrid, orb)?,
        })
    }

    /// Captures the keyframe the odometry has just made at frame set
    /// `index` from its images `cur`.
    pub fn on_keyframe(
        &mut self,
        index: usize,
        odometry: &RigOdometry,
        cur: &[Option<CameraFrame<'_, LEVELS>>; CAMS],
    ) {
        let kf = LoopKeyframe::capture(index, odometry, cur, &mut self.orb);
        self.keyframes.push(kf);
    }

    /// The keyframes captured so far.
    pub fn keyframes(&self) -> &[LoopKeyframe] {
        &self.keyframes
    }

    /// Detects the loops, closes the trajectory, rebuilds the map and
    /// writes the files of [`LOOP_CLOSING_FILES`].
    pub fn finish(self, end: &RunEnd<'_>) -> anyhow::Result<LoopClosingSummary> {
        let t = Instant::now();
        let detection = detect_loops(
            &self.keyframes,
            &end.T_rig_cam,
            &DetectParams {
                seed: end.seed,
                ..DetectParams::default()
            },
        )?;
        let detect_ms = t.elapsed().as_secs_f64() * 1e3;
        let t = Instant::now();
        let frames: Vec<Se3> = end.trajectory.iter().map(|p| p.T_world_rig).collect();
        let graph = if detection.loops.is_empty() || self.keyframes.is_empty() {
            None
        } else {
            let kf_poses: Vec<Se3> = self.keyframes.iter().map(|k| k.T_world_rig).collect();
            let kf_frames: Vec<usize> = self.keyframes.iter().map(|k| k.frame).collect();
            let frame_kf = frame_keyframes(frames.len(), &kf_frames);
            Some(close_trajectory(
                &kf_poses,
                &detection.loops,
                &frames,
                &frame_kf,
                &GraphParams::default(),
            )?)
        };
        let graph_ms = t.elapsed().as_secs_f64() * 1e3;
        let closed: Vec<TumPose> = match &graph {
            Some(g) => end
                .trajectory
                .iter()
                .zip(&g.frames)
                .map(|(p, &T_world_rig)| TumPose {
                    t: p.t,
                    T_world_rig,
                })
                .collect(),
            None => end.trajectory.to_vec(),
        };
        let mut written = Vec::new();
        let path = end.out.join(LOOP_CLOSING_FILES[0]);
        write_tum(&path, &closed)?;
        written.push(path);
        let lines: Vec<LoopLine> = detection
            .loops
            .iter()
            .map(|e| loop_line(e, end.gt, &self.keyframes))
            .collect();
        let path = end.out.join(LOOP_CLOSING_FILES[1]);
        std::fs::write(&path, serde_json::to_string_pretty(&lines)?)
            .with_context(|| format!("writing {}", path.display()))?;
        written.push(path);
        let t = Instant::now();
        let path = end.out.join(LOOP_CLOSING_FILES[2]);
        let run_mesh = end.out.join("mesh.ply");
        if graph.is_none() && run_mesh.is_file() {
            // No loop: the closed poses are the odometry's, and so is the
            // global map (the run's own, fused at those poses).
            std::fs::copy(&run_mesh, &path)
                .with_context(|| format!("copying {} to {}", run_mesh.display(), path.display()))?;
        } else {
            rebuild_map(end, &closed, &path)?;
        }
        written.push(path);
        let map_ms = t.elapsed().as_secs_f64() * 1e3;
        let n = self.keyframes.len();
        Ok(LoopClosingSummary {
            keyframes: n,
            features_per_keyframe: self.keyframes.iter().map(|k| k.features()).sum::<usize>()
                as f64
                / n.max(1) as f64,
            detection,
            graph,
            detect_ms,
            graph_ms,
            map_ms,
            trajectory: closed,
            written,
        })
    }
}

fn degrees(T: &Se3) -> f64 {
    T.rotation.angle().to_degrees()
}

fn loop_line(e: &super::LoopEdge, gt: Option<&[TumPose]>, _keyframes: &[LoopKeyframe]) -> LoopLine {
    let truth = gt.and_then(|g| {
        let (a, b) = (g.get(e.candidate_frame)?, g.get(e.query_frame)?);
        Some(a.T_world_rig.inverse().compose(&b.T_world_rig))
    });
    let err = truth.map(|t| t.inverse().compose(&e.T_cand_query));
    LoopLine {
        edge: *e,
        translation_m: e.T_cand_query.translation.norm(),
        rotation_deg: degrees(&e.T_cand_query),
        gt_distance_m: truth.map(|t| t.translation.norm()),
        gt_error_m: err.map(|d| d.translation.norm()),
        gt_error_deg: err.map(|d| degrees(&d)),
    }
}

/// Fuses the run's depth maps of the fused frame sets at the `closed`
/// poses into `path` (the paper's post-processing global map).
fn rebuild_map(end: &RunEnd<'_>, closed: &[TumPose], path: &Path) -> anyhow::Result<()> {
    let depth_dir = end.out.join("depth");
    let meta = DepthMeta::read(&depth_dir)?
        .with_context(|| format!("{}: no depth.json", depth_dir.display()))?;
    let encoding = DepthEncoding::InverseDepthIndex(meta.hypotheses());
    let cfg = integrator_config(&end.map)?;
    let grid = EquirectGrid::new(meta.width, meta.height, meta.max_latitude_deg.to_radians());
    let mut tsdf = HostTsdf::new(grid, cfg, end.map.strategy, end.map.max_blocks)?;
    for &i in end.fused {
        let number = end.numbers.get(i).context("fused frame set out of range")?;
        let file = depth_dir.join(format!("{number:05}.tiff"));
        let depth = crate::io::tiff_f32::read_tiff_f32(&file)
            .with_context(|| format!("reading {}", file.display()))?;
        anyhow::ensure!(
            (depth.width, depth.height) == (meta.width, meta.height),
            "{}: not of depth.json's size",
            file.display()
        );
        let pose = closed
            .get(i)
            .context("no closed pose for a fused frame set")?;
        tsdf.integrate(&depth.data, encoding, None, &pose.T_world_rig)
            .with_context(|| format!("fusing {}", file.display()))?;
    }
    let mesh = tsdf.mesh(&mesh_config(&end.map))?;
    write_ply(path, &mesh)?;
    Ok(())
}

/// Adds the closed trajectory's evaluation against `gt` to a run's
/// `metrics.json` value, as `trajectory_closed` (its error in place of a
/// report when it cannot be computed).
pub fn add_closed_metrics(metrics: &mut serde_json::Value, closed: &[TumPose], gt: &[TumPose]) {
    use crate::trajectory::{evaluate, EvalOptions};
    let value = match evaluate(closed, gt, &EvalOptions::default()) {
        Ok(r) => serde_json::to_value(r)
            .unwrap_or_else(|e| serde_json::json!({ "error": e.to_string() })),
        Err(e) => serde_json::json!({ "error": e.to_string() }),
    };
    if let Some(m) = metrics.as_object_mut() {
        m.insert("trajectory_closed".into(), value);
    }
}
