//! `omnislam depth`: 360° inverse-depth maps by spherical sweeping.
//!
//! Reads a dataset in the OmniMVS layout, runs the sweep (Vulkan, falling
//! back to the CPU reference with a warning, or the CPU reference) on the
//! selected frame sets and writes `OUT/NNNNN.tiff` (float32 inverse-depth
//! index), `OUT/NNNNN.png`, `OUT/NNNNN_conf.png` and `OUT/depth.json`.
//! The config's `invalid_mask` images (non-zero = invalid: the rig body,
//! the other cameras), where present, are taken out of every camera's
//! view ([`crate::depth::masks`]); a named mask that is missing is warned
//! about.

use crate::dataset::Dataset;
use crate::depth::output::{select_frames, write_frame, DepthMeta};
use crate::depth::{frame_of, Backend, DepthEstimator, StageTimes};
use anyhow::Context;
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use omnislam_core::sweep::{SweepGeometry, SweepParams};
use std::path::PathBuf;

/// Sweep parameters that the depth commands accept as options (each
/// defaults to the documented `core::sweep` default).
#[derive(Debug, Clone, Args)]
pub struct SweepOptions {
    /// Grid columns (longitude samples).
    #[arg(long, default_value_t = 640)]
    pub width: usize,
    /// Grid rows (latitude samples, ±45°).
    #[arg(long, default_value_t = 160)]
    pub height: usize,
    /// Number of inverse-depth hypotheses.
    #[arg(long, default_value_t = 192)]
    pub ndepth: usize,
    /// Closest sweep depth in metres (default: the config's `omnimvs_sweep_min_depth`).
    #[arg(long)]
    pub min_depth: Option<f64>,
    /// Truncation of the per-pair absolute difference (normalised grey units).
    #[arg(long)]
    pub truncation: Option<f32>,
    /// Cost of a ray seen by fewer than two cameras.
    #[arg(long)]
    pub invalid_cost: Option<f32>,
    /// Radius of the cost window (rays; window (2r+1)²).
    #[arg(long)]
    pub radius: Option<usize>,
    /// Turn off the per-ray confidence scaling of the cost before SGM.
    #[arg(long)]
    pub no_confidence: bool,
    /// Confidence scaling: a ray's lowest cost at or below this keeps its
    /// weight (cost units).
    #[arg(long)]
    pub confidence_good: Option<f32>,
    /// Confidence scaling: a ray's lowest cost at or above this scales the
    /// ray by `--confidence-floor` (cost units).
    #[arg(long)]
    pub confidence_poor: Option<f32>,
    /// Confidence scaling: the smallest weight of a poor ray, (0, 1].
    #[arg(long)]
    pub confidence_floor: Option<f32>,
    /// Confidence scaling: weight of the distinct-minimum boost (0 = none).
    #[arg(long)]
    pub confidence_boost: Option<f32>,
    /// Confidence scaling: hypotheses around the minimum left out of the
    /// second minimum.
    #[arg(long)]
    pub confidence_exclusion: Option<usize>,
    /// SGM penalty of a one-hypothesis step.
    #[arg(long)]
    pub p1: Option<f32>,
    /// SGM penalty of a larger jump.
    #[arg(long)]
    pub p2: Option<f32>,
    /// Softmax temperature of the regression.
    #[arg(long)]
    pub temperature: Option<f32>,
    /// Radius of the local normalisation window (fisheye pixels; 0 = whole image).
    #[arg(long)]
    pub local_radius: Option<usize>,
    /// Smallest local deviation the normalisation divides by (grey levels).
    #[arg(long)]
    pub local_min_std: Option<f32>,
    /// Passes of the [1,2,1]/4 blur over the normalised images before warping.
    #[arg(long)]
    pub prefilter: Option<usize>,
}

impl SweepOptions {
    /// The sweep geometry, with `config_min_depth` unless `--min-depth` is given.
    pub fn geometry(&self, config_min_depth: f64) -> anyhow::Result<SweepGeometry> {
        let min_depth = self.min_depth.unwrap_or(config_min_depth);
        if !(min_depth.is_finite() && min_depth > 0.0) {
            anyhow::bail!("--min-depth must be a positive number of metres");
        }
        if self.width < 8 || self.height < 2 || self.ndepth < 2 {
            anyhow::bail!("--width must be >= 8, --height >= 2 and --ndepth >= 2");
        }
        // The cost volume holds W·H·N floats and the lookup tables eight
        // times as many (2.5 GiB at this limit): a clear error instead of a
        // failed allocation.
        const MAX_VOLUME: usize = 4 * 640 * 160 * 192;
        if self.width > 4096 || self.height > 2048 || self.ndepth > 1024 {
            anyhow::bail!("--width must be <= 4096, --height <= 2048 and --ndepth <= 1024");
        }
        // Checked: within those bounds the product still exceeds a 32-bit usize.
        let volume = self
            .width
            .checked_mul(self.height)
            .and_then(|v| v.checked_mul(self.ndepth));
        if volume.is_none_or(|v| v > MAX_VOLUME) {
            anyhow::bail!(
                "--width × --height × --ndepth must be <= {MAX_VOLUME} (4 × 640 × 160 × 192), got {} × {} × {}",
                self.width,
                self.height,
                self.ndepth
            );
        }
        Ok(SweepGeometry::new(
            self.width,
            self.height,
            self.ndepth,
            min_depth,
        ))
    }

    /// The defaults with the given overrides.
    pub fn params(&self) -> SweepParams {
        let mut p = SweepParams::default();
        if let Some(v) = self.truncation {
            p.cost.truncation = v;
        }
        if let Some(v) = self.invalid_cost {
            p.cost.invalid_cost = v;
        }
        if let Some(v) = self.radius {
            p.cost.radius = v;
        }
        let c = &mut p.confidence;
        c.enabled = !self.no_confidence;
        if let Some(v) = self.confidence_good {
            c.good = v;
        }
        if let Some(v) = self.confidence_poor {
            c.poor = v;
        }
        if let Some(v) = self.confidence_floor {
            c.floor = v;
        }
        if let Some(v) = self.confidence_boost {
            c.peak_boost = v;
        }
        if let Some(v) = self.confidence_exclusion {
            c.exclusion = v;
        }
        if let Some(v) = self.p1 {
            p.sgm.p1 = v;
        }
        if let Some(v) = self.p2 {
            p.sgm.p2 = v;
        }
        if let Some(v) = self.temperature {
            p.regression.temperature = v;
        }
        if let Some(v) = self.local_radius {
            p.normalize.local_radius = v;
        }
        if let Some(v) = self.local_min_std {
            p.normalize.local_min_std = v;
        }
        if let Some(v) = self.prefilter {
            p.normalize.prefilter = v;
        }
        p
    }
}

/// Arguments of `omnislam depth`.
#[derive(Debug, Args)]
pub struct DepthArgs {
    /// Dataset folder in the OmniMVS layout (config.yaml, cam1..cam4/).
    #[arg(long)]
    pub data: PathBuf,
    /// Frame numbers to process, as in the file names, both ends
    /// inclusive: `A..B`, `A..`, `..B` or `A` (default: all).
    #[arg(long)]
    pub frames: Option<String>,
    /// Output folder (created). It may hold the maps of an earlier run of
    /// the same sweep (frames are added, or replaced when computed again),
    /// not of another sweep, dataset or parameters (refused).
    #[arg(long)]
    pub out: PathBuf,
    /// Implementation: `vulkan` (falls back to `cpu` with a warning when no
    /// Vulkan driver exists) or `cpu`.
    #[arg(long, value_enum, default_value_t = Backend::Vulkan)]
    pub backend: Backend,
    /// Sweep shape and parameters.
    #[command(flatten)]
    pub sweep: SweepOptions,
}

/// Runs `omnislam depth`.
pub fn run(args: &DepthArgs) -> anyhow::Result<()> {
    let ds = Dataset::open(&args.data)
        .with_context(|| format!("opening the dataset {}", args.data.display()))?;
    let rig = ds.config.rig()?;
    let selected = select_frames(args.frames.as_deref(), &ds.frames)?;
    let geometry = args.sweep.geometry(ds.config.min_depth)?;
    let params = args.sweep.params();
    params
        .check()
        .map_err(|e| anyhow::anyhow!("{e} (check the sweep options)"))?;
    // The folder is checked (and described) before the lookup tables are
    // built: a folder of another sweep is refused before any work.
    let mut meta = DepthMeta::new(&geometry, &params, String::new(), &args.data);
    meta.continue_in(&args.out)?;
    eprintln!(
        "preparing the sweep ({}x{}x{}, min depth {} m) for {}",
        geometry.grid.width,
        geometry.grid.height,
        geometry.hypotheses.count,
        1.0 / geometry.hypotheses.inv_max,
        ds.config.name()
    );
    // The dataset's invalid masks (rig body, other cameras), where its
    // config names them and the files exist.
    let invalid = (0..ds.config.cameras.len())
        .map(|k| ds.load_mask(k))
        .collect::<Result<Vec<_>, _>>()
        .context("reading the invalid masks")?;
    let named = ds
        .config
        .cameras
        .iter()
        .filter(|c| c.invalid_mask.is_some())
        .count();
    let found = invalid.iter().filter(|m| m.is_some()).count();
    if found < named {
        eprintln!(
            "warning: the config names {named} invalid masks, {found} of them are there; the others' cameras are used unmasked"
        );
    }
    let mut est =
        DepthEstimator::with_invalid_masks(&rig, geometry, params, args.backend, &invalid)?;
    meta.backend = est.backend_name();
    eprintln!("backend: {}", meta.backend);

    let bar = ProgressBar::new(selected.len() as u64);
    bar.set_style(
        ProgressStyle::with_template(
            "{bar:40} {pos}/{len} frames {elapsed_precise} ETA {eta} {msg}",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let mut total = StageTimes::default();
    for &i in &selected {
        let number = ds.frames[i];
        let images = ds
            .load_frame_set(i)
            .with_context(|| format!("loading frame {number}"))?;
        let frame = frame_of(&images)?;
        let (map, t) = est
            .estimate(&frame)
            .with_context(|| format!("depth of frame {number}"))?;
        write_frame(&args.out, number, &map, geometry.hypotheses.count)?;
        meta.add_frame(&args.out, number)?;
        total.normalize += t.normalize;
        total.warp += t.warp;
        total.cost += t.cost;
        total.sgm += t.sgm;
        total.regression += t.regression;
        bar.set_message(format!("{:.2} s/frame", t.total()));
        bar.inc(1);
    }
    bar.finish();
    let n = selected.len().max(1) as f64;
    eprintln!(
        "wrote {} depth maps to {} ({:.2} s/frame: normalise {:.3}, warp {:.3}, cost {:.3}, sgm {:.3}, regression {:.3})",
        selected.len(),
        args.out.display(),
        total.total() / n,
        total.normalize / n,
        total.warp / n,
        total.cost / n,
        total.sgm / n,
        total.regression / n
    );
    Ok(())
}
