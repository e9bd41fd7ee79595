//! `omnislam run`: the system over a dataset — odometry, 360° depth and
//! the TSDF map at the estimated poses (see [`crate::run::run_system`] for
//! what it writes). SIGINT stops it cleanly after the current frame set,
//! with every output written for what was done.

use super::depth::SweepOptions;
use super::progress::Bar;
use crate::depth::Backend;
use crate::run::{number, run_system, RunJob, RunSummary};
use anyhow::Context;
use clap::Args;
use omnislam_core::pipeline::DepthSchedule;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

/// Arguments of `omnislam run`.
#[derive(Debug, Args)]
pub struct RunArgs {
    /// Dataset folder (OmniMVS layout).
    #[arg(long)]
    pub data: PathBuf,
    /// Output folder (created; a former run's outputs in it are replaced,
    /// a folder holding other tools' files of the same names is refused).
    #[arg(long)]
    pub out: PathBuf,
    /// Depth backend: `vulkan` (the CPU with a warning when no Vulkan
    /// driver exists) or `cpu`.
    #[arg(long, value_enum, default_value_t = Backend::Vulkan)]
    pub backend: Backend,
    /// Which frame sets get a depth map: `keyframe` (every keyframe) or a
    /// number K (every K-th frame set).
    #[arg(long, default_value = "keyframe", value_parser = parse_schedule)]
    pub depth_every: DepthSchedule,
    /// TSDF voxel edge, metres.
    #[arg(long, default_value_t = 0.15)]
    pub voxel: f32,
    /// ORB features per camera (the paper's 600 outdoor, 400 indoor).
    #[arg(long, default_value_t = 600)]
    pub features: usize,
    /// Seed of RANSAC's sampling.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Only the first N frame sets.
    #[arg(long)]
    pub frames: Option<usize>,
    /// Compute each depth map before the odometry goes on instead of
    /// beside it (the throughput baseline).
    #[arg(long)]
    pub serial: bool,
    /// Loop closing after the run: `on` writes `trajectory_closed.tum`,
    /// `loops.json` and `mesh_closed.ply` (the global map at the closed
    /// poses); `trajectory.tum` stays the odometry's.
    #[arg(long, value_enum, default_value_t = OnOff::On)]
    pub loop_closing: OnOff,
    /// Refine the cameras' extrinsics online (under a prior about the
    /// calibration) and write the refined rig as `rig_refined.yaml`.
    #[arg(long, value_enum, default_value_t = OnOff::Off)]
    pub refine_extrinsics: OnOff,
    /// KLT expects each landmark's patch to deform as the landmark's range
    /// and the predicted motion say (`off` only to measure what the warp
    /// does).
    #[arg(long, value_enum, default_value_t = OnOff::On)]
    pub klt_warp: OnOff,
    /// Sweep shape and parameters.
    #[command(flatten)]
    pub sweep: SweepOptions,
}

/// A switch.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum OnOff {
    /// On.
    On,
    /// Off.
    Off,
}

/// `keyframe` or a positive number of frame sets.
fn parse_schedule(s: &str) -> Result<DepthSchedule, String> {
    match s {
        "keyframe" | "keyframes" => Ok(DepthSchedule::Keyframes),
        k => match k.parse::<u32>() {
            Ok(k) if k > 0 => Ok(DepthSchedule::Every(k)),
            _ => Err(format!(
                "`{s}`: expected `keyframe` or a positive number of frame sets"
            )),
        },
    }
}

impl RunArgs {
    /// The library call these arguments ask for.
    pub fn job(&self) -> RunJob {
        RunJob {
            backend: self.backend,
            schedule: self.depth_every,
            sweep: self.sweep.settings(),
            voxel: self.voxel,
            features: self.features,
            seed: self.seed,
            max_frames: self.frames,
            serial: self.serial,
            loop_closing: self.loop_closing == OnOff::On,
            refine_extrinsics: self.refine_extrinsics == OnOff::On,
            klt_warp: self.klt_warp == OnOff::On,
            ..RunJob::new(self.data.clone(), self.out.clone())
        }
    }
}

/// The bar of `run`.
pub const RUN_BAR: &str = "run {bar:40} {pos}/{len} frame sets {elapsed_precise} ETA {eta} {msg}";

/// A flag that SIGINT sets (the first SIGINT stops the run cleanly; the
/// handler stays, so a second one does too, after the outputs are written).
pub fn interrupt_flag() -> anyhow::Result<Arc<AtomicBool>> {
    let stop = Arc::new(AtomicBool::new(false));
    let flag = Arc::clone(&stop);
    ctrlc::set_handler(move || {
        if !flag.swap(true, Ordering::Relaxed) {
            eprintln!("\ninterrupt: stopping after this frame set (outputs are written)");
        }
    })
    .context("installing the SIGINT handler")?;
    Ok(stop)
}

/// Runs `omnislam run`.
pub fn run(args: &RunArgs) -> anyhow::Result<()> {
    let stop = interrupt_flag()?;
    let summary = run_system(&args.job(), &Bar::new(RUN_BAR), &stop)?;
    print_summary(&summary);
    Ok(())
}

/// The run's result in a few lines on stdout.
pub fn print_summary(s: &RunSummary) {
    println!(
        "{}{} frame sets: {} tracked, {} lost, {} initializing, {} keyframes; {} depth maps ({}), {} fused",
        if s.interrupted { "interrupted: " } else { "" },
        s.frames,
        s.tracked,
        s.lost,
        s.initializing,
        s.keyframes,
        s.beside.depth_maps,
        s.backend,
        s.beside.fused
    );
    println!(
        "  {:.2} frame sets/s: {:.0} ms per frame set (tracking {:.0}, keyframe {:.0}, waiting for depth {:.0}); depth {:.0} ms per map beside it ({:.0} % hidden), TSDF {:.0} ms per map",
        s.frames_per_second,
        s.stages_ms.frame,
        s.stages_ms.tracking,
        s.stages_ms.keyframe_features + s.stages_ms.keyframe,
        s.stages_ms.depth_wait,
        s.beside.depth_ms_per_map,
        100.0 * s.beside.depth_overlap,
        s.beside.integration_ms_per_map
    );
    if let Some(m) = &s.metrics {
        let f = |p: &[&str], unit: &str| {
            number(m, p).map_or_else(|| "–".to_string(), |x| format!("{x:.3}{unit}"))
        };
        println!(
            "  depth: mean E {}; trajectory: ATE {} ({} of the path); map at 0.3 m: completeness {}, accuracy {}",
            f(&["depth", "metrics", "mean_e"], " %"),
            f(&["trajectory", "ate", "translation_m", "rmse"], " m"),
            f(&["trajectory", "ate", "rmse_percent_of_path"], " %"),
            score(m, 0.3, "completeness"),
            score(m, 0.3, "accuracy"),
        );
    }
    for p in &s.written {
        println!("wrote {}", p.display());
    }
}

/// The map score `key` at `threshold` metres, formatted.
pub fn score(m: &serde_json::Value, threshold: f64, key: &str) -> String {
    m["map"]["scores"]
        .as_array()
        .and_then(|a| {
            a.iter()
                .find(|s| s["threshold"].as_f64() == Some(threshold))
                .and_then(|s| s[key].as_f64())
        })
        .map_or_else(|| "–".to_string(), |x| format!("{x:.3}"))
}
