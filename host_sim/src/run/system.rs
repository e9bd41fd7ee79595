//! `omnislam run` as a library call: the core pipeline over a dataset,
//! with the depth and the TSDF on threads of their own beside the
//! odometry.
//!
//! Writes into `OUT` the design's output contract: `trajectory.tum` (one
//! pose per frame set, `T_world_rig`, with the ground truth's timestamps
//! where the dataset has them, else the frame number), `keyframes.tum`,
//! `depth/` (the maps the schedule asked for: index TIFFs, colourised PNGs,
//! `depth.json`), `mesh.ply` (the TSDF of the depth at the estimated
//! poses), `run.json` ([`RunSummary`]), `metrics.json` and `map_gt/` where
//! the dataset has ground truth, and `report.html`. A run stopped through
//! `stop` (SIGINT in the CLI) ends after its current frame set and writes
//! all of these for what it has done.

use super::depth_worker::{DepthWorker, SweepSetup};
use super::job::{BesideWork, FrameLine, RunJob, RunSummary, StageMs};
use super::map_worker::MapWorker;
use super::metrics::{evaluate_run, REFERENCE_DIR};
use super::report::write_run_report;
use crate::dataset::Dataset;
use crate::depth::frame_of;
use crate::depth::job::load_invalid_masks;
use crate::io::{write_tum, OwnedDir};
use crate::loop_closing::{LoopCloser, RunEnd, LOOP_CLOSING_FILES};
use crate::map::job::{integrator_config, mesh_config};
use crate::map::{write_ply, HostTsdf};
use crate::progress::Progress;
use crate::vo::write_refined_rig;
use crate::vo::{
    build_odometry, host_micros, odometry_params, on_odometry_thread, start_pose, HybridFrames,
    OdometryBuffers, RigTables, Trajectories, CAMS, MAX_KF_OBSERVATIONS, MAX_LANDMARKS, MAX_TRACKS,
    WINDOW,
};
use anyhow::{bail, Context};
use omnislam_core::math::Se3;
use omnislam_core::pipeline::{Pipeline, PipelineError, PipelineMicros};
use omnislam_core::vo::local_ba::ExtrinsicsRefinement;
use omnislam_core::vo::odometry::TrackingState;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

/// The pipeline the host runs.
pub type RigPipeline = Pipeline<CAMS, MAX_TRACKS, MAX_LANDMARKS, WINDOW, MAX_KF_OBSERVATIONS>;

/// What `run` writes into its output folder, and its marker.
pub const RUN_DIR: OwnedDir<'static> = OwnedDir {
    tool: "run",
    marker: ".omnislam-run",
    entries: &[
        "trajectory.tum",
        "keyframes.tum",
        "depth",
        "mesh.ply",
        "run.json",
        "metrics.json",
        REFERENCE_DIR,
        "report.html",
        LOOP_CLOSING_FILES[0],
        LOOP_CLOSING_FILES[1],
        LOOP_CLOSING_FILES[2],
        "rig_refined.yaml",
    ],
};

/// Runs the system over `job.data` into `job.out`, reporting each frame
/// set to `progress`; ends early (writing every output for the frame sets
/// done) once `stop` is set.
pub fn run_system(
    job: &RunJob,
    progress: &dyn Progress,
    stop: &AtomicBool,
) -> anyhow::Result<RunSummary> {
    on_odometry_thread("pipeline", || run_on_this_thread(job, progress, stop))
}

/// The pipeline's error as a host error.
fn host_error(e: PipelineError<anyhow::Error, anyhow::Error>) -> anyhow::Error {
    match e {
        PipelineError::Depth(e) => e.context("depth"),
        PipelineError::Map(e) => e.context("TSDF"),
        PipelineError::DepthMap(e) => anyhow::anyhow!("depth map does not fit its grid: {e:?}"),
    }
}

fn ms(t: Instant) -> f64 {
    t.elapsed().as_secs_f64() * 1e3
}

fn run_on_this_thread(
    job: &RunJob,
    progress: &dyn Progress,
    stop: &AtomicBool,
) -> anyhow::Result<RunSummary> {
    let started = Instant::now();
    // Everything that can be checked is checked before OUT is touched.
    let data = Dataset::open(&job.data)
        .with_context(|| format!("opening the dataset {}", job.data.display()))?;
    let total = job.max_frames.map_or(data.len(), |n| n.min(data.len()));
    if total == 0 {
        bail!("{}: no frame sets", job.data.display());
    }
    let mut params = odometry_params(job.features)?;
    params.predict_warp = job.klt_warp;
    if job.refine_extrinsics {
        params.refine_extrinsics = Some(ExtrinsicsRefinement::default());
    }
    let rig = data.config.rig()?;
    let geometry = job.sweep.geometry(data.config.min_depth)?;
    job.sweep
        .params
        .check()
        .map_err(|e| anyhow::anyhow!("{e} (check the sweep options)"))?;
    let map_params = job.map_params();
    let tsdf_cfg = integrator_config(&map_params)?;
    if let Some(t) = job
        .thresholds
        .iter()
        .find(|t| !(t.is_finite() && **t > 0.0))
    {
        bail!("--thresholds must be positive metres, got {t}");
    }
    let gt = data.load_gt_trajectory()?;
    let mut tables = RigTables::new(&data.config)?;
    let hybrid = tables.hybrid;
    let T_rig_cam: [Se3; CAMS] = core::array::from_fn(|c| data.config.cameras[c].T_rig_cam);
    let invalid = load_invalid_masks(&data, progress)?;
    RUN_DIR.prepare(&job.out)?;

    progress.message(&format!(
        "preparing the sweep ({}x{}x{}) and the odometry for {}",
        geometry.grid.width,
        geometry.grid.height,
        geometry.hypotheses.count,
        data.config.name()
    ));
    let setup = SweepSetup {
        rig,
        geometry,
        params: job.sweep.params,
        backend: job.backend,
        invalid,
    };
    let numbers = data.frames[..total].to_vec();
    let mut depth =
        DepthWorker::start(setup, &job.data, numbers, job.out.join("depth"), job.serial)?;
    progress.message(&format!("depth backend: {}", depth.backend()));
    let tsdf = HostTsdf::new(
        geometry.grid,
        tsdf_cfg,
        map_params.strategy,
        map_params.max_blocks,
    )?;
    let mut map = MapWorker::start(tsdf)?;

    let views = tables.views()?;
    let mut frames = HybridFrames::new(&views);
    let mut buffers = OdometryBuffers::new(&hybrid, &params)?;
    let odometry = build_odometry(
        &hybrid,
        T_rig_cam,
        params,
        start_pose(gt.as_deref()),
        job.seed,
    )?;
    let mut pipeline: Box<RigPipeline> =
        Box::new(Pipeline::new(odometry, job.schedule).with_clock(host_micros));

    progress.start(total);
    let loop_start = Instant::now();
    let (mut load_ms, mut warp_ms) = (0.0, 0.0);
    let mut poses = Trajectories::default();
    let mut per_frame = Vec::with_capacity(total);
    let mut fused = Vec::new();
    let mut interrupted = false;
    let mut loop_closer = match job.loop_closing {
        true => Some(LoopCloser::new(&hybrid, params.orb)?),
        false => None,
    };
    for index in 0..total {
        if stop.load(Ordering::Relaxed) {
            interrupted = true;
            break;
        }
        let t_frame = Instant::now();
        let number = data.frames[index];
        let t = Instant::now();
        let images = data.load_frame_set(index)?;
        let fisheye = frame_of(&images)?;
        load_ms += ms(t);
        let t = Instant::now();
        let slot = index % 2;
        frames.load(&views, slot, &images);
        let (prev, cur) = frames.frames(&views, slot);
        warp_ms += ms(t);
        let outcome = pipeline
            .process(
                index as u32,
                &fisheye,
                &prev,
                &cur,
                &mut depth,
                &mut map,
                &mut buffers.scratch(),
            )
            .map_err(host_error)
            .with_context(|| format!("frame {number}"))?;
        let report = &outcome.report;
        poses.push(
            gt.as_deref(),
            index,
            number,
            report.T_world_rig,
            report.keyframe,
        );
        if report.keyframe {
            if let Some(lc) = loop_closer.as_mut() {
                lc.on_keyframe(index, pipeline.odometry(), &cur);
            }
        }
        if outcome.fused {
            fused.push(index);
        }
        per_frame.push(FrameLine {
            frame: number,
            state: report.state.name(),
            keyframe: report.keyframe,
            depth: outcome.depth,
            fused: outcome.fused,
            inliers: report.inliers.iter().map(|&n| u32::from(n)).sum(),
            ms: ms(t_frame),
        });
        let status = pipeline.status();
        progress.advance(
            index + 1,
            &format!(
                "{} · {} keyframes · {} fused",
                report.state.name(),
                status.keyframes,
                status.map.frames
            ),
        );
    }
    progress.finish();
    let Trajectories {
        frames: trajectory,
        keyframes,
    } = poses;
    let loop_s = loop_start.elapsed().as_secs_f64();
    let done = per_frame.len();
    if interrupted {
        progress.message(&format!(
            "interrupted after {done} of {total} frame sets: writing what was done"
        ));
    }

    let backend = depth.backend().to_string();
    let depth_work = depth.stop();
    let mut written = Vec::new();
    for (name, poses) in [
        ("trajectory.tum", &trajectory),
        ("keyframes.tum", &keyframes),
    ] {
        let path = job.out.join(name);
        write_tum(&path, poses)?;
        written.push(path);
    }
    let extrinsics = match job.refine_extrinsics {
        true => {
            let (path, moved) =
                write_refined_rig(&data.config, pipeline.odometry().extrinsics(), &job.out)?;
            written.push(path);
            Some(moved)
        }
        false => None,
    };
    progress.message("meshing the map");
    let (mut tsdf, map_work) = map.finish()?;
    let t = Instant::now();
    let mesh = tsdf.mesh(&mesh_config(&map_params))?;
    let meshing_ms = ms(t);
    let mesh_path = job.out.join("mesh.ply");
    write_ply(&mesh_path, &mesh)?;
    written.push(mesh_path);
    if map_work.voxels_dropped > 0 {
        progress.message(&format!(
            "warning: the block store filled up ({} blocks); {} voxel updates were dropped",
            tsdf.block_capacity(),
            map_work.voxels_dropped
        ));
    }

    let loop_closing = match loop_closer {
        Some(lc) => {
            progress.message(&format!(
                "closing loops over {} keyframes",
                lc.keyframes().len()
            ));
            let summary = lc.finish(&RunEnd {
                out: &job.out,
                trajectory: &trajectory,
                fused: &fused,
                numbers: &data.frames,
                gt: gt.as_deref(),
                T_rig_cam,
                map: map_params.clone(),
                seed: job.seed,
            })?;
            written.extend(summary.written.iter().cloned());
            Some(summary)
        }
        None => None,
    };

    let count = |s: TrackingState| per_frame.iter().filter(|f| f.state == s.name()).count();
    let per = |us: u64| us as f64 / 1e3 / done.max(1) as f64;
    let t: PipelineMicros = pipeline.status().total;
    let depth_busy_ms = (depth_work.estimate_s + depth_work.write_s) * 1e3;
    let wait_ms = t.depth_wait as f64 / 1e3;
    let summary = RunSummary {
        data: job.data.display().to_string(),
        settings: serde_json::json!({
            "backend": format!("{:?}", job.backend).to_lowercase(),
            "depth_every": job.schedule_name(),
            "voxel_m": job.voxel,
            "features": job.features,
            "seed": job.seed,
            "serial": job.serial,
            "sweep": { "width": geometry.grid.width, "height": geometry.grid.height,
                       "ndepth": geometry.hypotheses.count },
        }),
        frames_total: total,
        frames: done,
        interrupted,
        tracked: count(TrackingState::Tracking),
        lost: count(TrackingState::Lost),
        initializing: count(TrackingState::Initializing),
        keyframes: keyframes.len(),
        backend,
        frames_per_second: done as f64 / loop_s.max(1e-9),
        stages_ms: StageMs {
            load: load_ms / done.max(1) as f64,
            warp: warp_ms / done.max(1) as f64,
            tracking: per(t.tracking),
            keyframe_features: per(t.keyframe_features),
            depth_wait: per(t.depth_wait),
            keyframe: per(t.keyframe),
            integration_queue: per(t.integration),
            frame: loop_s * 1e3 / done.max(1) as f64,
        },
        beside: BesideWork {
            depth_maps: depth_work.maps,
            depth_ms_per_map: depth_work.estimate_s * 1e3 / depth_work.maps.max(1) as f64,
            depth_write_ms_per_map: depth_work.write_s * 1e3 / depth_work.maps.max(1) as f64,
            depth_overlap: if depth_busy_ms > 0.0 {
                ((depth_busy_ms - wait_ms) / depth_busy_ms).clamp(0.0, 1.0)
            } else {
                0.0
            },
            fused: map_work.frames,
            integration_ms_per_map: map_work.integrate_s * 1e3 / map_work.frames.max(1) as f64,
            voxels_dropped: map_work.voxels_dropped,
            blocks: map_work.blocks,
        },
        meshing_ms,
        mesh_vertices: mesh.vertices.len(),
        mesh_triangles: mesh.triangles.len(),
        wall_s: 0.0,
        per_frame,
        written: Vec::new(),
        metrics: None,
        loop_closing,
        extrinsics,
    };

    let metrics = match &gt {
        Some(gt) if !trajectory.is_empty() => {
            let mut m = evaluate_run(job, &data, gt, &trajectory, &fused, progress)?;
            if let Some(lc) = &summary.loop_closing {
                crate::loop_closing::add_closed_metrics(&mut m, &lc.trajectory, gt);
            }
            let path = job.out.join("metrics.json");
            std::fs::write(&path, serde_json::to_string_pretty(&m)?)
                .with_context(|| format!("writing {}", path.display()))?;
            written.push(path);
            Some(m)
        }
        _ => None,
    };
    let mut summary = RunSummary { metrics, ..summary };
    progress.message("writing the report");
    write_run_report(job, &data, &summary, &trajectory, gt.as_deref(), mesh)?;
    written.push(job.out.join("report.html"));
    summary.wall_s = started.elapsed().as_secs_f64();
    let path = job.out.join("run.json");
    std::fs::write(&path, serde_json::to_string_pretty(&summary)?)
        .with_context(|| format!("writing {}", path.display()))?;
    written.push(path);
    written.push(job.out.join("depth"));
    Ok(RunSummary { written, ..summary })
}
