//! `omnislam sim`: render a synthetic rig sequence with ground truth in the
//! public OmniMVS layout (see [`crate::sim::sequence`] for what is written):
//! the job [`crate::sim::simulate`] with its options parsed.

use super::progress::Bar;
use crate::sim::scenes::SceneKind;
use crate::sim::{simulate, Jolt, SimParams, SimReport};
use clap::Args;
use std::path::PathBuf;

/// Arguments of `omnislam sim`.
#[derive(Debug, Args)]
pub struct SimArgs {
    /// Scene: `urban` (street loop around a city block), `indoor` (garage
    /// with textureless walls) or `things` (random objects around the rig).
    #[arg(long)]
    pub scene: SceneKind,
    /// Number of frame sets to render (1 … 100000).
    #[arg(long)]
    pub frames: usize,
    /// Output folder (created; must be empty or absent unless --force).
    #[arg(long)]
    pub out: PathBuf,
    /// Seed of every random choice (scene, camera gains, noise).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Rig file (OmniMVS config.yaml, Kalibr camchain.yaml or an OCamCalib
    /// rig file); default: the built-in 800×768 rig.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Distance between frames along the route, metres (default: urban 1,
    /// indoor 0.25, things 0.1).
    #[arg(long)]
    pub step: Option<f64>,
    /// Length of the route's loop, metres (default: urban 320, indoor 40,
    /// things π).
    #[arg(long)]
    pub loop_length: Option<f64>,
    /// After one loop, U-turn and revisit the route in the opposite direction.
    #[arg(long)]
    pub revisit: bool,
    /// A sudden turn of the rig about its vertical axis from frame set
    /// FRAME (0-based) on, DEGREES on top of the route's heading (a jolted
    /// hand-held rig, a swerve): `--jolt 10:30`.
    #[arg(long, value_name = "FRAME:DEGREES", value_parser = parse_jolt)]
    pub jolt: Option<Jolt>,
    /// Sub-samples per pixel side (anti-aliasing; 2 = 2×2).
    #[arg(long, default_value_t = 2)]
    pub supersample: usize,
    /// Render without camera effects (no gain spread, vignetting or noise).
    #[arg(long)]
    pub ideal: bool,
    /// Look the texture noise up for every sub-sample (slower; default: once
    /// per pixel where all its sub-samples meet the same surface, with
    /// geometry and pattern edges still anti-aliased).
    #[arg(long)]
    pub full_shading: bool,
    /// Walk the acceleration grid for every pixel instead of casting
    /// against per-tile candidate lists (the reference path: the same
    /// images, slower).
    #[arg(long)]
    pub grid_walk: bool,
    /// Do not write the ground-truth surface sample `scene_gt.ply`.
    #[arg(long)]
    pub no_ply: bool,
    /// Write into an existing, non-empty folder: first remove the entries
    /// sim writes itself (config.yaml, cam1..cam4/, mask1..mask4.png, the
    /// cam<id>/ and mask<id>.png of this rig's camera ids and of a former
    /// run's when its config.yaml is sim's, omnidepth_gt_640/,
    /// trajectory_gt.tum, scene.json, scene_gt.ply) so that nothing of a
    /// former run stays; everything else in the folder is kept.
    #[arg(long)]
    pub force: bool,
}

impl SimArgs {
    /// The job's parameters these options describe.
    pub fn params(&self) -> SimParams {
        SimParams {
            scene: self.scene,
            frames: self.frames,
            seed: self.seed,
            rig_file: self.config.clone(),
            step: self.step,
            loop_length: self.loop_length,
            revisit: self.revisit,
            jolt: self.jolt,
            supersample: self.supersample,
            ideal: self.ideal,
            full_shading: self.full_shading,
            grid_walk: self.grid_walk,
            write_ply: !self.no_ply,
            force: self.force,
        }
    }
}

/// Parses `FRAME:DEGREES` of `--jolt`.
fn parse_jolt(text: &str) -> Result<Jolt, String> {
    let (frame, degrees) = text
        .split_once(':')
        .ok_or_else(|| format!("expected FRAME:DEGREES (for instance 10:30), got {text:?}"))?;
    let frame = frame
        .trim()
        .parse()
        .map_err(|e| format!("frame {frame:?}: {e}"))?;
    let degrees: f64 = degrees
        .trim()
        .parse()
        .map_err(|e| format!("degrees {degrees:?}: {e}"))?;
    if !degrees.is_finite() {
        return Err(format!("degrees must be finite, got {degrees}"));
    }
    Ok(Jolt { frame, degrees })
}

/// Runs `omnislam sim`.
pub fn run(args: &SimArgs) -> anyhow::Result<()> {
    let bar = Bar::new(SIM_SETS).with_message(format!("sim {}", args.scene));
    let report = simulate(&args.params(), &args.out, &bar)?;
    print_report(&report, args.scene, args.seed);
    Ok(())
}

/// The bar of a simulated sequence.
pub const SIM_SETS: &str =
    "{msg} [{elapsed_precise}] {wide_bar} {pos}/{len} frame sets ({per_sec}, eta {eta})";

/// The one-line summary of a simulated sequence on stdout.
pub fn print_report(report: &SimReport, scene: SceneKind, seed: u64) {
    println!(
        "wrote {} frame sets of `{}` (seed {}, rig {}) to {} in {:.1} s ({:.2} frame sets/s)",
        report.frames,
        scene,
        seed,
        report.rig,
        report.out.display(),
        report.seconds,
        report.frames as f64 / report.seconds.max(1e-9)
    );
}
