//! `omnislam bench run`: throughput of the system (`omnislam run`) on a
//! dataset or on the demo's sequence (30 simulated urban frame sets of the
//! built-in rig), run twice on the same machine: with each depth map
//! computed beside the odometry (as `run` does) and in front of it
//! (`--serial`), so the overlap is measured, not assumed.

use super::super::progress::Bar;
use super::super::run::RUN_BAR;
use crate::depth::Backend;
use crate::run::{run_system, RunJob, RunSummary};
use anyhow::bail;
use clap::Args;
use omnislam_core::pipeline::DepthSchedule;
use std::path::PathBuf;
use std::sync::atomic::AtomicBool;

/// Arguments of `omnislam bench run`.
#[derive(Debug, Args)]
pub struct BenchRunArgs {
    /// Dataset to run on (default: simulate `--frames` frame sets of the
    /// urban scene into a temporary folder).
    #[arg(long)]
    pub data: Option<PathBuf>,
    /// Frame sets to simulate (without `--data`) or to run at most.
    #[arg(long, default_value_t = 30)]
    pub frames: usize,
    /// Depth backend.
    #[arg(long, value_enum, default_value_t = Backend::Vulkan)]
    pub backend: Backend,
    /// Depth on every K-th frame set instead of every keyframe.
    #[arg(long)]
    pub depth_every: Option<u32>,
    /// Print the result as JSON only.
    #[arg(long)]
    pub json: bool,
    /// Sweep shape and parameters (a smaller sweep shows the overlap where
    /// the depth takes about as long as the odometry).
    #[command(flatten)]
    pub sweep: super::super::depth::SweepOptions,
}

/// Runs `omnislam bench run`.
pub fn run(args: &BenchRunArgs) -> anyhow::Result<()> {
    if args.frames < 2 {
        bail!("--frames must be at least 2");
    }
    let (data, scratch) = super::sequence("run", args.data.as_ref(), args.frames)?;
    let schedule = args
        .depth_every
        .map_or(DepthSchedule::Keyframes, |k| DepthSchedule::Every(k.max(1)));
    let stop = AtomicBool::new(false);
    let mut results = Vec::new();
    for serial in [false, true] {
        let job = RunJob {
            backend: args.backend,
            schedule,
            sweep: args.sweep.settings(),
            max_frames: Some(args.frames),
            serial,
            // The loop closer runs after the frame sets: not what is timed.
            loop_closing: false,
            ..RunJob::new(
                data.clone(),
                scratch.join(if serial { "serial" } else { "beside" }),
            )
        };
        let summary = run_system(&job, &Bar::new(RUN_BAR).cleared(), &stop);
        results.push(summary);
    }
    let _ = std::fs::remove_dir_all(&scratch);
    let results = results.into_iter().collect::<anyhow::Result<Vec<_>>>()?;
    let (beside, serial) = (&results[0], &results[1]);
    let entry = |s: &RunSummary| {
        serde_json::json!({
            "frames_per_second": s.frames_per_second,
            "stages_ms": s.stages_ms,
            "beside": s.beside,
            "keyframes": s.keyframes,
            "tracked": s.tracked,
        })
    };
    let out = serde_json::json!({
        "frames": beside.frames,
        "backend": beside.backend,
        "depth_every": beside.settings["depth_every"],
        "beside": entry(beside),
        "serial": entry(serial),
        "speed_up": beside.frames_per_second / serial.frames_per_second.max(1e-9),
    });
    if args.json {
        println!("{}", serde_json::to_string_pretty(&out)?);
        return Ok(());
    }
    println!(
        "{} frame sets, {} keyframes, depth on `{}` ({}); ms per frame set:",
        beside.frames,
        beside.keyframes,
        out["depth_every"].as_str().unwrap_or_default(),
        beside.backend
    );
    println!("  {:<34} {:>9} {:>9}", "stage", "beside", "serial");
    for ((name, a), (_, b)) in beside
        .stages_ms
        .rows()
        .into_iter()
        .zip(serial.stages_ms.rows())
    {
        println!("  {name:<34} {a:9.1} {b:9.1}");
    }
    for (name, a, b) in [
        (
            "depth per map (its thread)",
            beside.beside.depth_ms_per_map,
            serial.beside.depth_ms_per_map,
        ),
        (
            "TSDF per map (its thread)",
            beside.beside.integration_ms_per_map,
            serial.beside.integration_ms_per_map,
        ),
    ] {
        println!("  {name:<34} {a:9.1} {b:9.1}");
    }
    println!(
        "frame sets per second: {:.2} beside, {:.2} serial (×{:.2}); {:.0} % of the depth thread's time hidden behind the odometry",
        beside.frames_per_second,
        serial.frames_per_second,
        beside.frames_per_second / serial.frames_per_second.max(1e-9),
        100.0 * beside.beside.depth_overlap
    );
    Ok(())
}
