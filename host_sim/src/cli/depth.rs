//! `omnislam depth`: 360° inverse-depth maps by spherical sweeping.
//!
//! Reads a dataset in the OmniMVS layout, runs the sweep (Vulkan, falling
//! back to the CPU reference with a warning, or the CPU reference) on the
//! selected frame sets and writes `OUT/NNNNN.tiff` (float32 inverse-depth
//! index), `OUT/NNNNN.png`, `OUT/NNNNN_conf.png` and `OUT/depth.json`:
//! the job [`crate::depth::run_dataset`] with its options parsed.

use super::progress::{Bar, FRAMES};
use crate::dataset::{Dataset, FrameSelection};
use crate::depth::job::load_invalid_masks;
use crate::depth::masks::sweep_masks;
use crate::depth::net_depth::{network_spheres, DepthMethod, WeightsSource};
use crate::depth::net_job::{run_dataset_network, NetJobParams, NetJobReport};
use crate::depth::net_weights::builtin_file;
use crate::depth::safetensors::write_f32;
use crate::depth::tables::masked_lookup_tables;
use crate::depth::CAMERAS;
use crate::depth::{run_dataset, Backend, DepthParams, DepthReport, SweepSettings};
use anyhow::Context;
use clap::Args;
use omnislam_core::sweep::{SweepGeometry, SweepParams};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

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
    /// Half-width of the regression's window around the arg-min
    /// (hypotheses; 0 = the expectation over every hypothesis).
    #[arg(long)]
    pub regression_window: Option<usize>,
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
    /// The sweep these options describe.
    pub fn settings(&self) -> SweepSettings {
        SweepSettings {
            width: self.width,
            height: self.height,
            ndepth: self.ndepth,
            min_depth: self.min_depth,
            params: self.params(),
        }
    }

    /// The sweep geometry, with `config_min_depth` unless `--min-depth` is given.
    pub fn geometry(&self, config_min_depth: f64) -> anyhow::Result<SweepGeometry> {
        self.settings().geometry(config_min_depth)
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
        if let Some(v) = self.regression_window {
            p.regression.window = v;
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
    /// Depth method: the classical sweep, or a network (`tiny`, `small`,
    /// `omnimvs`: Tiny+, Small+, OmniMVS+; grid and `--ndepth` multiples of
    /// 32). `tiny` without `--weights` runs the shipped weights
    /// (`host_sim/src/depth/weights/PROVENANCE.md`); the others need
    /// `--weights`.
    #[arg(long, value_enum, default_value_t = DepthMethod::Classical)]
    pub method: DepthMethod,
    /// The network's weights: a safetensors file (`training/omnimvs/export.py`),
    /// or `random:SEED` (random weights, for timing only); default for
    /// `tiny`: the shipped weights.
    #[arg(long)]
    pub weights: Option<String>,
    /// Sweep shape and parameters.
    #[command(flatten)]
    pub sweep: SweepOptions,
    /// Write the network's lookup tables of this dataset's rig at this
    /// grid (`N/2` spheres, masked as the network sees them) to FILE as
    /// safetensors and stop: tensor `tables`, `4 × N/2 × H × W × 2` float32
    /// image pixels `(col, row)`, NaN = unseen. The check of the training
    /// code's tables (`training/omnimvs/tables.py`).
    #[arg(long, value_name = "FILE")]
    pub dump_tables: Option<PathBuf>,
}

/// Writes the network's lookup tables of `args`' dataset and grid to `path`
/// ([`DepthArgs::dump_tables`]).
fn dump_tables(args: &DepthArgs, path: &Path) -> anyhow::Result<()> {
    let ds = Dataset::open(&args.data)
        .with_context(|| format!("opening the dataset {}", args.data.display()))?;
    let rig = ds.config.rig()?;
    let geometry = network_spheres(&args.sweep.geometry(ds.config.min_depth)?);
    let invalid = load_invalid_masks(&ds, &Bar::new(FRAMES))?;
    let (masks, masked) = sweep_masks(&rig, &invalid)?;
    let tables = masked_lookup_tables(&rig, &geometry, &masks, masked)?;
    let flat = tables.concat();
    let shape = vec![
        CAMERAS,
        geometry.hypotheses.count,
        geometry.grid.height,
        geometry.grid.width,
        2,
    ];
    let meta = BTreeMap::from([
        ("format".to_string(), "omnislam-net-tables".to_string()),
        (
            "min_depth_m".to_string(),
            format!("{}", 1.0 / geometry.hypotheses.inv_max),
        ),
        ("masked".to_string(), masked.to_string()),
    ]);
    write_f32(path, &[("tables".into(), shape, &flat)], &meta)?;
    eprintln!(
        "wrote the lookup tables ({} spheres at {}x{}) to {}",
        geometry.hypotheses.count,
        geometry.grid.width,
        geometry.grid.height,
        path.display()
    );
    Ok(())
}

/// The weights of `--method` without `--weights`: the shipped ones
/// ([`builtin_file`], Tiny+ only), written once into the temporary folder so
/// that `depth.json` names them by their hash.
fn default_weights(method: DepthMethod) -> anyhow::Result<WeightsSource> {
    let ch = method.network().map_or(0, |s| s.channels());
    let dir = std::env::temp_dir().join("omnislam-weights");
    match builtin_file(ch, method.name(), &dir)? {
        Some(path) => Ok(WeightsSource::File(path)),
        None => anyhow::bail!(
            "--method {} needs --weights FILE (a safetensors export) or --weights random:SEED (only tiny has shipped weights)",
            method.name()
        ),
    }
}

/// Runs `omnislam depth`.
pub fn run(args: &DepthArgs) -> anyhow::Result<()> {
    let frames = args
        .frames
        .as_deref()
        .map(FrameSelection::parse)
        .transpose()?;
    if let Some(path) = &args.dump_tables {
        return dump_tables(args, path);
    }
    if args.method != DepthMethod::Classical {
        let weights = match args.weights.as_deref() {
            Some(w) => WeightsSource::parse(w)?,
            None => default_weights(args.method)?,
        };
        if args.backend == Backend::Vulkan {
            eprintln!(
                "warning: the networks run on the CPU reference only (no Vulkan kernels yet)"
            );
        }
        let params = NetJobParams {
            frames,
            method: args.method,
            weights,
            sweep: args.sweep.settings(),
            backend: args.backend,
        };
        let report = run_dataset_network(&args.data, &args.out, &params, &Bar::new(FRAMES))?;
        print_network_report(&report);
        return Ok(());
    }
    if args.weights.is_some() {
        anyhow::bail!("--weights is for --method tiny|small|omnimvs");
    }
    let params = DepthParams {
        frames,
        backend: args.backend,
        sweep: args.sweep.settings(),
    };
    let report = run_dataset(&args.data, &args.out, &params, &Bar::new(FRAMES))?;
    print_report(&report);
    Ok(())
}

/// The one-line summary of a depth run on stderr.
pub fn print_report(report: &DepthReport) {
    let mean = report.mean_times();
    eprintln!(
        "wrote {} depth maps to {} ({:.2} s/frame: normalise {:.3}, warp {:.3}, cost {:.3}, sgm {:.3}, regression {:.3})",
        report.frames.len(),
        report.out.display(),
        mean.total(),
        mean.normalize,
        mean.warp,
        mean.cost,
        mean.sgm,
        mean.regression
    );
}

/// The one-line summary of a network depth run on stderr.
pub fn print_network_report(report: &NetJobReport) {
    let n = report.frames.len().max(1) as f64;
    let t = &report.times;
    eprintln!(
        "wrote {} depth maps to {} ({:.2} s/frame: features {:.3}, sweep {:.3}, encoder {:.3}, decoder {:.3}, regression {:.3})",
        report.frames.len(),
        report.out.display(),
        t.total() / n,
        t.features / n,
        t.sweep / n,
        t.encoder / n,
        t.decoder / n,
        t.regression / n
    );
}
