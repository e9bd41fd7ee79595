//! `omnislam sim`: render a synthetic rig sequence with ground truth in the
//! public OmniMVS layout (see [`crate::sim::sequence`] for what is written).

use crate::sim::render::RenderOptions;
use crate::sim::scenes::{SceneKind, SceneParams};
use crate::sim::sequence::{generate, remove_written_entries, SequenceSpec};
use anyhow::{bail, Context};
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Most frame sets one run renders.
const MAX_FRAMES: usize = 100_000;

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

/// Checks the output folder: absent, an empty folder, or `force`.
fn check_out(out: &Path, force: bool) -> anyhow::Result<()> {
    if !out.exists() {
        return Ok(());
    }
    if !out.is_dir() {
        bail!("--out {} exists and is not a folder", out.display());
    }
    let mut entries =
        std::fs::read_dir(out).with_context(|| format!("reading {}", out.display()))?;
    if entries.next().is_some() && !force {
        bail!(
            "--out {} is not empty (pass --force to write into it)",
            out.display()
        );
    }
    Ok(())
}

/// The sequence the arguments describe, after checking them.
pub fn spec_of(args: &SimArgs) -> anyhow::Result<SequenceSpec> {
    if args.frames == 0 || args.frames > MAX_FRAMES {
        bail!("--frames must be 1 … {MAX_FRAMES}, got {}", args.frames);
    }
    if let Some(step) = args.step {
        if !(step > 0.0 && step <= 100.0) {
            bail!("--step must be a distance in (0, 100] metres, got {step}");
        }
    }
    if let Some(len) = args.loop_length {
        if !(len > 0.0 && len <= 1.0e5) {
            bail!("--loop-length must be in (0, 100000] metres, got {len}");
        }
    }
    if !(1..=8).contains(&args.supersample) {
        bail!("--supersample must be 1 … 8, got {}", args.supersample);
    }
    let mut scene = SceneParams::new(args.scene, args.seed);
    scene.loop_length = args.loop_length;
    let mut spec = SequenceSpec::new(scene, args.frames);
    spec.step = args.step;
    spec.revisit = args.revisit;
    spec.write_ply = !args.no_ply;
    spec.render = if args.ideal {
        RenderOptions {
            seed: args.seed,
            ..RenderOptions::default()
        }
    } else {
        RenderOptions::realistic(args.seed)
    };
    spec.render.supersample = args.supersample;
    spec.render.shared_noise = !args.full_shading;
    spec.render.candidates = !args.grid_walk;
    Ok(spec)
}

/// Runs `omnislam sim`.
pub fn run(args: &SimArgs) -> anyhow::Result<()> {
    let spec = spec_of(args)?;
    check_out(&args.out, args.force)?;
    let rig = super::calib::load_rig(args.config.as_deref())?;
    // Fail on a rig that does not make four cameras before writing anything.
    rig.rig().with_context(|| format!("rig {}", rig.name()))?;
    if args.force && args.out.is_dir() {
        let removed = remove_written_entries(&args.out, &rig)
            .with_context(|| format!("clearing {}", args.out.display()))?;
        if !removed.is_empty() {
            log::info!(
                "--force: removed {} entries of a former run from {}",
                removed.len(),
                args.out.display()
            );
        }
    }
    let bar = ProgressBar::new(spec.frames as u64);
    bar.set_style(
        ProgressStyle::with_template(
            "{msg} [{elapsed_precise}] {wide_bar} {pos}/{len} frame sets ({per_sec}, eta {eta})",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    bar.set_message(format!("sim {}", args.scene));
    let start = Instant::now();
    generate(&spec, &rig, &args.out, &|done| {
        bar.set_position(done as u64)
    })
    .with_context(|| format!("writing {}", args.out.display()))?;
    bar.finish();
    let secs = start.elapsed().as_secs_f64();
    println!(
        "wrote {} frame sets of `{}` (seed {}, rig {}) to {} in {:.1} s ({:.2} frame sets/s)",
        spec.frames,
        args.scene,
        args.seed,
        rig.name(),
        args.out.display(),
        secs,
        spec.frames as f64 / secs.max(1e-9)
    );
    Ok(())
}
