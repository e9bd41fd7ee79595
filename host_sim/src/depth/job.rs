//! Depth over a dataset: the sweep run on a dataset's frame sets, each
//! map written in the depth-output format ([`crate::io::depth_output`]).
//! `omnislam depth` is this job with its options parsed.
//!
//! The config's `invalid_mask` images (non-zero = invalid: the rig body,
//! the other cameras), where present, are taken out of every camera's
//! view ([`crate::depth::masks`]); a named mask that is missing is warned
//! about.

use super::colour::{write_confidence_png, write_index_png};
use super::frame_loop::estimate_frames;
use super::{Backend, DepthEstimator, DepthMap, StageTimes};
use crate::dataset::{select_frames, Dataset, FrameSelection};
use crate::io::depth_output::{colour_path, confidence_path, index_path, DepthMeta};
use crate::io::{write_tiff_f32, MapF32};
use crate::progress::Progress;
use anyhow::Context;
use omnislam_core::sweep::{SweepGeometry, SweepParams};
use std::path::{Path, PathBuf};

/// The sweep's shape and parameters.
#[derive(Clone, Debug, PartialEq)]
pub struct SweepSettings {
    /// Grid columns (longitude samples). Default 640.
    pub width: usize,
    /// Grid rows (latitude samples, ±45°). Default 160.
    pub height: usize,
    /// Number of inverse-depth hypotheses. Default 192.
    pub ndepth: usize,
    /// Closest sweep depth in metres; default `None`: the config's
    /// `omnimvs_sweep_min_depth`.
    pub min_depth: Option<f64>,
    /// Cost, confidence scaling, SGM, regression and normalisation
    /// parameters. Default: `SweepParams::default()`.
    pub params: SweepParams,
}

impl Default for SweepSettings {
    fn default() -> Self {
        Self {
            width: 640,
            height: 160,
            ndepth: 192,
            min_depth: None,
            params: SweepParams::default(),
        }
    }
}

impl SweepSettings {
    /// The sweep geometry, with `config_min_depth` unless
    /// [`min_depth`](Self::min_depth) is given; an error for a shape the
    /// sweep cannot run.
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
}

/// What [`run_dataset`] computes.
#[derive(Clone, Debug, PartialEq)]
pub struct DepthParams {
    /// Frames to process; default `None`: all.
    pub frames: Option<FrameSelection>,
    /// Implementation; default [`Backend::Vulkan`] (falling back to the CPU
    /// with a warning when no Vulkan driver exists).
    pub backend: Backend,
    /// Sweep shape and parameters.
    pub sweep: SweepSettings,
}

impl Default for DepthParams {
    /// All frames, on Vulkan, with the default sweep.
    fn default() -> Self {
        Self {
            frames: None,
            backend: Backend::Vulkan,
            sweep: SweepSettings::default(),
        }
    }
}

/// What [`run_dataset`] did.
#[derive(Clone, Debug, PartialEq)]
pub struct DepthReport {
    /// The folder written.
    pub out: PathBuf,
    /// The backend that ran (`cpu` or `vulkan (<device>)`).
    pub backend: String,
    /// Numbers of the frames computed by this run, in order.
    pub frames: Vec<u64>,
    /// Seconds per stage, summed over those frames.
    pub times: StageTimes,
}

impl DepthReport {
    /// Seconds per stage and frame (the sums when no frame was computed).
    pub fn mean_times(&self) -> StageTimes {
        let n = self.frames.len().max(1) as f64;
        let t = &self.times;
        StageTimes {
            normalize: t.normalize / n,
            warp: t.warp / n,
            cost: t.cost / n,
            sgm: t.sgm / n,
            regression: t.regression / n,
        }
    }
}

/// Estimates the depth of the selected frame sets of the dataset `data`
/// into `out` (created; it may hold the maps of an earlier run of the same
/// sweep, see [`DepthMeta::continue_in`]): `NNNNN.tiff`, `NNNNN.png`,
/// `NNNNN_conf.png` per frame and `depth.json`.
pub fn run_dataset(
    data: &Path,
    out: &Path,
    params: &DepthParams,
    progress: &dyn Progress,
) -> anyhow::Result<DepthReport> {
    let ds =
        Dataset::open(data).with_context(|| format!("opening the dataset {}", data.display()))?;
    let rig = ds.config.rig()?;
    let selected = select_frames(params.frames.as_ref(), &ds.frames)?;
    let geometry = params.sweep.geometry(ds.config.min_depth)?;
    let sweep = params.sweep.params;
    sweep
        .check()
        .map_err(|e| anyhow::anyhow!("{e} (check the sweep options)"))?;
    // The folder is checked (and described) before the lookup tables are
    // built: a folder of another sweep is refused before any work.
    let mut meta = DepthMeta::new(&geometry, &sweep, String::new(), data);
    meta.continue_in(out)?;
    progress.message(&format!(
        "preparing the sweep ({}x{}x{}, min depth {} m) for {}",
        geometry.grid.width,
        geometry.grid.height,
        geometry.hypotheses.count,
        1.0 / geometry.hypotheses.inv_max,
        ds.config.name()
    ));
    let invalid = load_invalid_masks(&ds, progress)?;
    let mut est =
        DepthEstimator::with_invalid_masks(&rig, geometry, sweep, params.backend, &invalid)?;
    meta.backend = est.backend_name();
    progress.message(&format!("backend: {}", meta.backend));

    let done = estimate_frames(&ds, &selected, out, &mut meta, progress, |frame| {
        est.estimate(frame)
    })?;
    Ok(DepthReport {
        out: out.to_path_buf(),
        backend: meta.backend,
        frames: done.frames,
        times: done.times,
    })
}

/// The dataset's invalid masks (rig body, other cameras) by camera, where
/// its config names them and the files exist; a named mask that is missing
/// is warned about through `progress`.
pub fn load_invalid_masks(
    ds: &Dataset,
    progress: &dyn Progress,
) -> anyhow::Result<Vec<Option<crate::dataset::GreyImage>>> {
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
        progress.message(&format!(
            "warning: the config names {named} invalid masks, {found} of them are there; the others' cameras are used unmasked"
        ));
    }
    Ok(invalid)
}

/// Writes the three files of frame `number`: index TIFF, colour PNG and
/// confidence PNG.
pub fn write_frame(dir: &Path, number: u64, map: &DepthMap, ndepth: usize) -> anyhow::Result<()> {
    let tiff = index_path(dir, number);
    write_tiff_f32(
        &tiff,
        &MapF32 {
            width: map.width,
            height: map.height,
            data: map.index.clone(),
        },
    )?;
    write_index_png(&colour_path(dir, number), map, ndepth)
        .with_context(|| format!("writing the colour map of frame {number}"))?;
    write_confidence_png(&confidence_path(&tiff), map)
        .with_context(|| format!("writing the confidence map of frame {number}"))?;
    Ok(())
}
