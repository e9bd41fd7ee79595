//! `omnislam bench vo`: wall-clock time of each stage of the odometry per
//! frame set (hybrid warp and pyramids, ORB, KLT, matching and landmarks,
//! RANSAC, pose-only BA, local BA), on a dataset or on a short simulated
//! urban sequence of the built-in rig (4 × 800 × 768). Depth estimation is
//! not timed: the odometry is given the dataset's true depth (or none).

use super::super::progress::Bar;
use crate::vo::{run_vo, DepthSource, StageTimes, VoJob};
use anyhow::bail;
use clap::Args;
use std::path::PathBuf;

/// Arguments of `omnislam bench vo`.
#[derive(Debug, Args)]
pub struct BenchVoArgs {
    /// Dataset to run on (default: simulate `--frames` frame sets of the
    /// urban scene into a temporary folder).
    #[arg(long)]
    pub data: Option<PathBuf>,
    /// Frame sets to simulate (without `--data`) or to run at most.
    #[arg(long, default_value_t = 20)]
    pub frames: usize,
    /// ORB features per camera.
    #[arg(long, default_value_t = 600)]
    pub features: usize,
    /// Depth given to the odometry: `gt` (the dataset's true depth, not
    /// timed) or `none`.
    #[arg(long, default_value = "gt")]
    pub depth: String,
    /// Print the result as JSON only.
    #[arg(long)]
    pub json: bool,
}

/// Runs `omnislam bench vo`.
pub fn run(args: &BenchVoArgs) -> anyhow::Result<()> {
    if args.frames < 2 {
        bail!("--frames must be at least 2 (the first frame set only initialises)");
    }
    let depth = match args.depth.as_str() {
        "gt" => DepthSource::GroundTruth,
        "none" => DepthSource::None,
        other => bail!("--depth must be gt or none, not `{other}`"),
    };
    let (data, scratch) = super::sequence("vo", args.data.as_ref(), args.frames)?;
    let job = VoJob {
        depth,
        features: args.features,
        max_frames: Some(args.frames),
        ..VoJob::new(data, scratch.join("vo"))
    };
    let bar = Bar::new("vo {bar:30} {pos}/{len} frame sets").cleared();
    let summary = run_vo(&job, &bar);
    let _ = std::fs::remove_dir_all(&scratch);
    let summary = summary?;
    // The first frame set only initialises: time the others.
    let timed: Vec<_> = summary.per_frame.iter().skip(1).collect();
    let n = timed.len().max(1) as f64;
    let mean = summary.times.per_frame(summary.frames);
    let odometry_mean = timed.iter().map(|f| f.odometry_ms).sum::<f64>() / n;
    let odometry_max = timed.iter().map(|f| f.odometry_ms).fold(0.0, f64::max);
    let out = serde_json::json!({
        "frames": summary.frames,
        "features_per_camera": summary.features,
        "depth": summary.depth,
        "tracked": summary.tracked,
        "keyframes": summary.keyframes,
        "mean_ms_per_frame_set": mean,
        "odometry_ms_after_first": { "mean": odometry_mean, "max": odometry_max },
        "frame_set_ms": mean.warp_ms + odometry_mean,
    });
    if args.json {
        println!("{}", serde_json::to_string_pretty(&out)?);
        return Ok(());
    }
    print_table(&mean, summary.frames, summary.keyframes);
    println!(
        "odometry after the first frame set: mean {odometry_mean:.1} ms, max {odometry_max:.1} ms; \
         a frame set (warp + odometry): {:.1} ms",
        mean.warp_ms + odometry_mean
    );
    Ok(())
}

fn print_table(t: &StageTimes, frames: usize, keyframes: usize) {
    println!("{frames} frame sets, {keyframes} keyframes; mean ms per frame set:");
    for (name, ms) in [
        ("load images", t.load_ms),
        ("hybrid warp + pyramids", t.warp_ms),
        ("KLT", t.klt_ms),
        ("RANSAC", t.ransac_ms),
        ("pose-only BA", t.pose_ba_ms),
        ("ORB (keyframes)", t.orb_ms),
        ("matching, landmarks (keyframes)", t.matching_ms),
        ("local BA (keyframes)", t.local_ba_ms),
        ("odometry in all", t.odometry_ms),
    ] {
        println!("  {name:<34} {ms:8.1}");
    }
}
