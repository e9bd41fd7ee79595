//! The depth-output format: what `omnislam depth` writes and `omnislam map`
//! and `omnislam eval depth` read: `OUT/NNNNN.tiff` (float32 inverse-depth
//! index, `W × H`, single page, the layout of the datasets' ground truth),
//! `OUT/NNNNN.png` (colourised index, turbo, near = red),
//! `OUT/NNNNN_conf.png` (confidence, white = sure) and `OUT/depth.json`
//! (the sweep that produced them, so that indices can be turned back into
//! inverse depth, and the frames it wrote).
//!
//! A folder holds the maps of one sweep of one dataset: `depth.json` is
//! written before the first map and after each one, listing exactly the
//! frames whose files are complete, and a run into a folder that holds maps
//! of another sweep, another dataset or other parameters (or index maps
//! without a `depth.json`) is refused ([`DepthMeta::continue_in`]). Readers
//! take the listed frames only ([`DepthMeta::listed_index_paths`]).

use super::{read_tiff_f32, MapF32};
use anyhow::Context;
use omnislam_core::sweep::{SweepGeometry, SweepParams};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// File of the run's description inside the output folder.
pub const META_FILE: &str = "depth.json";

/// The sweep behind a folder of depth maps (`OUT/depth.json`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DepthMeta {
    /// Grid columns `W`.
    pub width: usize,
    /// Grid rows `H`.
    pub height: usize,
    /// Hypotheses `N` (index maps hold `0 … N−1`).
    pub ndepth: usize,
    /// Smallest inverse depth, 1/m (index 0; 0 = infinity).
    pub inv_min: f64,
    /// Largest inverse depth, 1/m (index `N−1`, `1/min_depth`).
    pub inv_max: f64,
    /// Latitude limit of the grid, degrees.
    pub max_latitude_deg: f64,
    /// Backend that ran (`cpu` or `vulkan (<device>)`).
    pub backend: String,
    /// The dataset the maps were computed from (its path as given, shown
    /// lossily where it is not UTF-8).
    pub data: String,
    /// Frame numbers written, in order.
    pub frames: Vec<u64>,
    /// The sweep parameters (cost, confidence scaling, SGM, regression) as
    /// `name = value`.
    pub params: serde_json::Value,
}

impl DepthMeta {
    /// The description of `geometry` / `params` run on `backend`.
    pub fn new(
        geometry: &SweepGeometry,
        params: &SweepParams,
        backend: String,
        data: &Path,
    ) -> Self {
        Self {
            width: geometry.grid.width,
            height: geometry.grid.height,
            ndepth: geometry.hypotheses.count,
            inv_min: geometry.hypotheses.inv_min,
            inv_max: geometry.hypotheses.inv_max,
            max_latitude_deg: geometry.grid.max_latitude.to_degrees(),
            backend,
            data: data.display().to_string(),
            frames: Vec::new(),
            params: params_json(params),
        }
    }

    /// The hypotheses the index maps refer to.
    pub fn hypotheses(&self) -> omnislam_core::sweep::InverseDepthHypotheses {
        omnislam_core::sweep::InverseDepthHypotheses {
            count: self.ndepth,
            inv_min: self.inv_min,
            inv_max: self.inv_max,
        }
    }

    /// Reads `dir/depth.json`, `None` when the folder has none.
    pub fn read(dir: &Path) -> anyhow::Result<Option<Self>> {
        let path = dir.join(META_FILE);
        if !path.is_file() {
            return Ok(None);
        }
        let text = std::fs::read_to_string(&path).with_context(|| format!("{}", path.display()))?;
        Self::parse(&text, &path).map(Some)
    }

    /// Parses the text of a `depth.json` read from `path` (named in errors).
    pub fn parse(text: &str, path: &Path) -> anyhow::Result<Self> {
        let meta: Self = serde_json::from_str(text)
            .with_context(|| format!("{}: not a depth description", path.display()))?;
        if meta.ndepth < 2 || !(meta.inv_max > meta.inv_min) {
            anyhow::bail!(
                "{}: ndepth must be >= 2 and inv_max > inv_min",
                path.display()
            );
        }
        Ok(meta)
    }

    /// Writes `dir/depth.json` (through a temporary file, so that an
    /// interrupted write leaves the former description).
    pub fn write(&self, dir: &Path) -> anyhow::Result<()> {
        let path = dir.join(META_FILE);
        let tmp = dir.join(format!("{META_FILE}.tmp"));
        std::fs::write(&tmp, serde_json::to_string_pretty(self)? + "\n")
            .with_context(|| format!("{}", tmp.display()))?;
        std::fs::rename(&tmp, &path).with_context(|| format!("{}", path.display()))
    }

    /// Whether `self` and `other` describe the same sweep of the same data
    /// (grid, hypotheses, parameters, dataset; the backend may differ).
    fn same_sweep(&self, other: &DepthMeta) -> bool {
        (self.width, self.height, self.ndepth) == (other.width, other.height, other.ndepth)
            && (self.inv_min, self.inv_max, self.max_latitude_deg)
                == (other.inv_min, other.inv_max, other.max_latitude_deg)
            && self.data == other.data
            && self.params == other.params
    }

    /// Prepares `dir` for a run described by `self` (its `frames` empty):
    /// a folder without depth maps is fine; one whose `depth.json` is the
    /// same sweep keeps the frames it lists that are still on disk (they
    /// go into `self.frames`, and a frame computed again replaces its
    /// files); one with maps of another sweep, or index maps without a
    /// `depth.json`, is refused, since mixed maps would be decoded with one
    /// set of hypotheses. Writes `self` to `dir` before any map.
    pub fn continue_in(&mut self, dir: &Path) -> anyhow::Result<()> {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        match DepthMeta::read(dir)? {
            Some(old) if !old.same_sweep(self) => anyhow::bail!(
                "--out {} holds the depth maps of another sweep ({}×{}×{} from {:.3} m of {}, \
                 other parameters or another dataset) than this one ({}×{}×{} from {:.3} m of {}): \
                 choose another --out",
                dir.display(),
                old.width,
                old.height,
                old.ndepth,
                1.0 / old.inv_max,
                old.data,
                self.width,
                self.height,
                self.ndepth,
                1.0 / self.inv_max,
                self.data
            ),
            Some(old) => {
                self.frames = old
                    .frames
                    .into_iter()
                    .filter(|&n| index_path(dir, n).is_file())
                    .collect();
            }
            None => {
                let stray = list_index_maps(dir)?;
                if let Some(first) = stray.first() {
                    anyhow::bail!(
                        "--out {} holds {} index maps (first {}) but no {META_FILE}: \
                         they cannot be told from this run's, choose another --out",
                        dir.display(),
                        stray.len(),
                        first.display()
                    );
                }
            }
        }
        self.write(dir)
    }

    /// Records frame `number` as written (once, in order) and rewrites
    /// `dir/depth.json`.
    pub fn add_frame(&mut self, dir: &Path, number: u64) -> anyhow::Result<()> {
        if let Err(at) = self.frames.binary_search(&number) {
            self.frames.insert(at, number);
        }
        self.write(dir)
    }

    /// The index maps of the listed frames, in frame order (an error when a
    /// listed one is missing). Other `NNNNN.tiff` in `dir` (left over from
    /// an aborted or older run) are ignored, with a warning on stderr that
    /// says they are not `used` ("evaluated", "fused").
    pub fn listed_index_paths(&self, dir: &Path, used: &str) -> anyhow::Result<Vec<PathBuf>> {
        let mut listed = Vec::with_capacity(self.frames.len());
        for &n in &self.frames {
            let path = index_path(dir, n);
            if !path.is_file() {
                anyhow::bail!(
                    "{} lists frame {n} but {} is missing",
                    dir.join(META_FILE).display(),
                    path.display()
                );
            }
            listed.push(path);
        }
        let unlisted = list_index_maps(dir)?
            .iter()
            .filter(|p| !listed.contains(p))
            .count();
        if unlisted > 0 {
            eprintln!(
                "warning: {} holds {unlisted} index maps that its depth.json does not list (left by an aborted run?); they are not {used}",
                dir.display()
            );
        }
        Ok(listed)
    }
}

/// The `NNNNN.tiff` files in `dir` (five or more digits, as
/// [`index_path`] names them), sorted.
fn list_index_maps(dir: &Path) -> anyhow::Result<Vec<PathBuf>> {
    let mut v = Vec::new();
    for entry in std::fs::read_dir(dir).with_context(|| format!("listing {}", dir.display()))? {
        let path = entry?.path();
        let is_index = path.extension().is_some_and(|e| e == "tiff")
            && path
                .file_stem()
                .and_then(|s| s.to_str())
                .is_some_and(|s| s.len() >= 5 && s.bytes().all(|b| b.is_ascii_digit()));
        if is_index {
            v.push(path);
        }
    }
    v.sort();
    Ok(v)
}

/// The sweep parameters as a JSON object.
pub fn params_json(p: &SweepParams) -> serde_json::Value {
    serde_json::json!({
        "cost": "truncated absolute difference over camera pairs, box window",
        "truncation": p.cost.truncation,
        "invalid_cost": p.cost.invalid_cost,
        "window_radius": p.cost.radius,
        "confidence_scaling": p.confidence.enabled,
        "confidence_good": p.confidence.good,
        "confidence_poor": p.confidence.poor,
        "confidence_floor": p.confidence.floor,
        "confidence_peak_boost": p.confidence.peak_boost,
        "confidence_exclusion": p.confidence.exclusion,
        "sgm_paths": 8,
        "sgm_p1": p.sgm.p1,
        "sgm_p2": p.sgm.p2,
        "sgm_warmup": p.sgm.warmup,
        "softmax_temperature": p.regression.temperature,
        "regression_window": p.regression.window,
    })
}

/// Path of the index map of frame `number` in `dir` (`NNNNN.tiff`).
pub fn index_path(dir: &Path, number: u64) -> PathBuf {
    dir.join(format!("{number:05}.tiff"))
}

/// Path of the colourised index map of frame `number` in `dir` (`NNNNN.png`).
pub fn colour_path(dir: &Path, number: u64) -> PathBuf {
    dir.join(format!("{number:05}.png"))
}

/// Path of the confidence map beside the index map `index`
/// (`NNNNN.tiff` → `NNNNN_conf.png`).
pub fn confidence_path(index: &Path) -> PathBuf {
    let stem = index.file_stem().unwrap_or_default().to_string_lossy();
    index.with_file_name(format!("{stem}_conf.png"))
}

/// How far outside `0 … N−1` a stored index may lie (the soft-argmin's
/// rounding).
pub const INDEX_SLACK: f64 = 1e-3;

/// The first value of `index` that is no index of `count` hypotheses (NaN,
/// ±∞, or outside `0 … N−1` by more than [`INDEX_SLACK`]), with its ray.
pub fn first_non_index(index: &[f32], count: usize) -> Option<(usize, f32)> {
    let max = count.saturating_sub(1) as f64;
    index
        .iter()
        .position(|&v| !(f64::from(v) >= -INDEX_SLACK && f64::from(v) <= max + INDEX_SLACK))
        .map(|ray| (ray, index[ray]))
}

/// Reads the index map of frame `number` from `dir`, `None` when absent.
pub fn read_index(dir: &Path, number: u64) -> anyhow::Result<Option<MapF32>> {
    let path = index_path(dir, number);
    if !path.is_file() {
        return Ok(None);
    }
    Ok(Some(read_tiff_f32(&path)?))
}
