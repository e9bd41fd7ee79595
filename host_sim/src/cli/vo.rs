//! `omnislam vo`: visual odometry of the rig over a dataset (see
//! [`crate::vo::run_vo`] for what it writes).

use super::progress::Bar;
use crate::vo::{run_vo, DepthSource, VoJob};
use clap::Args;
use std::path::PathBuf;

/// Arguments of `omnislam vo`.
#[derive(Debug, Args)]
pub struct VoArgs {
    /// Dataset folder (OmniMVS layout).
    #[arg(long)]
    pub data: PathBuf,
    /// Output folder: trajectory.tum, keyframes.tum, vo.json (created).
    #[arg(long)]
    pub out: PathBuf,
    /// Depth given to the odometry: `none` (triangulate, ROVO), `gt` (the
    /// dataset's ground-truth depth) or an `omnislam depth` output folder
    /// (frames without a map get none).
    #[arg(long, default_value = "none")]
    pub depth: String,
    /// ORB features per camera (the paper's 600 outdoor, 400 indoor).
    #[arg(long, default_value_t = 600)]
    pub features: usize,
    /// Seed of RANSAC's sampling.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Only the first N frame sets.
    #[arg(long)]
    pub frames: Option<usize>,
    /// Recover the tracks by descriptor matching when KLT loses most of
    /// them (`off` only to measure what the recovery does).
    #[arg(long, default_value = "on", value_parser = ["on", "off"])]
    pub recovery: String,
    /// Refine the cameras' extrinsics online (under a prior about the
    /// calibration) and write the refined rig as `rig_refined.yaml`.
    #[arg(long, default_value = "off", value_parser = ["on", "off"])]
    pub refine_extrinsics: String,
    /// KLT expects each landmark's patch to deform as the landmark's range
    /// and the predicted motion say (`off` only to measure what the warp
    /// does).
    #[arg(long, default_value = "on", value_parser = ["on", "off"])]
    pub klt_warp: String,
    /// Compare the tracks with the simulator's truth (a dataset of
    /// `omnislam sim`, its config taken as the true rig): pixel error by
    /// track age and by range, printed and in vo.json (`track_truth`).
    #[arg(long)]
    pub track_truth: bool,
}

impl VoArgs {
    /// The library call these arguments ask for.
    pub fn job(&self) -> VoJob {
        VoJob {
            depth: DepthSource::parse(&self.depth),
            features: self.features,
            seed: self.seed,
            max_frames: self.frames,
            recovery: self.recovery == "on",
            refine_extrinsics: self.refine_extrinsics == "on",
            klt_warp: self.klt_warp == "on",
            track_truth: self.track_truth,
            ..VoJob::new(self.data.clone(), self.out.clone())
        }
    }
}

/// Runs `omnislam vo`.
pub fn run(args: &VoArgs) -> anyhow::Result<()> {
    let bar =
        Bar::new("vo {bar:40} {pos}/{len} frame sets {elapsed_precise} ETA {eta} {msg}").cleared();
    let summary = run_vo(&args.job(), &bar)?;
    println!(
        "{} frame sets: {} tracked, {} lost, {} keyframes, {} recovered (depth: {}); odometry {:.1} ms per frame set",
        summary.frames,
        summary.tracked,
        summary.lost,
        summary.keyframes,
        summary.recovered,
        summary.depth,
        summary.times.odometry_ms / summary.frames.max(1) as f64
    );
    for d in summary.extrinsics.iter().flatten() {
        println!(
            "camera {}: refined extrinsics {:.4} m, {:.3}° from the calibration",
            d.cam_id, d.translation_m, d.rotation_deg
        );
    }
    if let Some(t) = &summary.track_truth {
        println!(
            "tracks against the truth ({} tracks; pixels of the hybrid image):",
            t.tracks
        );
        for f in t.by_age.iter().chain(&t.first_step_by_range) {
            let step = f
                .median_step_px
                .map_or(String::new(), |s| format!(", step median {s:.3}"));
            println!(
                "  {:<16} {:>7} median {:.3} p90 {:.3}, beyond 2 px {:>5.1} %{step}",
                f.group,
                f.count,
                f.median_px,
                f.p90_px,
                100.0 * f.beyond_2px
            );
        }
    }
    for p in &summary.written {
        println!("wrote {}", p.display());
    }
    Ok(())
}
