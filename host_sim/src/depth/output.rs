//! What `omnislam depth` writes and `omnislam eval depth` reads:
//! `OUT/NNNNN.tiff` (float32 inverse-depth index, `W × H`, single page, the
//! layout of the datasets' ground truth), `OUT/NNNNN.png` (colourised index,
//! turbo, near = red), `OUT/NNNNN_conf.png` (confidence, white = sure) and
//! `OUT/depth.json` (the sweep that produced them, so that indices can be
//! turned back into inverse depth).

use super::colour::{write_confidence_png, write_index_png};
use super::DepthMap;
use crate::io::{read_tiff_f32, write_tiff_f32, MapF32};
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
    /// The dataset the maps were computed from.
    pub data: PathBuf,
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
            data: data.to_owned(),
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
        let meta: Self = serde_json::from_str(&text)
            .with_context(|| format!("{}: not a depth description", path.display()))?;
        if meta.ndepth < 2 || !(meta.inv_max > meta.inv_min) {
            anyhow::bail!(
                "{}: ndepth must be >= 2 and inv_max > inv_min",
                path.display()
            );
        }
        Ok(Some(meta))
    }

    /// Writes `dir/depth.json`.
    pub fn write(&self, dir: &Path) -> anyhow::Result<()> {
        let path = dir.join(META_FILE);
        std::fs::write(&path, serde_json::to_string_pretty(self)? + "\n")
            .with_context(|| format!("{}", path.display()))
    }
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
    })
}

/// Path of the index map of frame `number` in `dir` (`NNNNN.tiff`).
pub fn index_path(dir: &Path, number: u64) -> PathBuf {
    dir.join(format!("{number:05}.tiff"))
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
    write_index_png(&dir.join(format!("{number:05}.png")), map, ndepth)
        .with_context(|| format!("writing the colour map of frame {number}"))?;
    write_confidence_png(&dir.join(format!("{number:05}_conf.png")), map)
        .with_context(|| format!("writing the confidence map of frame {number}"))?;
    Ok(())
}

/// Reads the index map of frame `number` from `dir`, `None` when absent.
pub fn read_index(dir: &Path, number: u64) -> anyhow::Result<Option<MapF32>> {
    let path = index_path(dir, number);
    if !path.is_file() {
        return Ok(None);
    }
    Ok(Some(read_tiff_f32(&path)?))
}

/// Parses a `--frames` selection against a dataset's frame numbers and
/// returns the positions (indices into `numbers`) it selects.
///
/// Forms (frame numbers as in the file names, both ends inclusive): `A..B`,
/// `A..=B`, `A..`, `..B`, `A`; `None` selects all.
pub fn select_frames(spec: Option<&str>, numbers: &[u64]) -> anyhow::Result<Vec<usize>> {
    let Some(spec) = spec.map(str::trim) else {
        return Ok((0..numbers.len()).collect());
    };
    let parse = |s: &str, what: &str| -> anyhow::Result<Option<u64>> {
        let s = s.trim();
        if s.is_empty() {
            return Ok(None);
        }
        s.parse::<u64>()
            .map(Some)
            .map_err(|_| anyhow::anyhow!("--frames `{spec}`: {what} `{s}` is not a frame number"))
    };
    let (lo, hi) = match spec.split_once("..") {
        Some((a, b)) => (
            parse(a, "start")?,
            parse(b.strip_prefix('=').unwrap_or(b), "end")?,
        ),
        None => {
            let n = parse(spec, "frame")?;
            if n.is_none() {
                anyhow::bail!("--frames is empty");
            }
            (n, n)
        }
    };
    let (lo, hi) = (lo.unwrap_or(0), hi.unwrap_or(u64::MAX));
    if lo > hi {
        anyhow::bail!("--frames `{spec}`: start is after end");
    }
    let sel: Vec<usize> = numbers
        .iter()
        .enumerate()
        .filter(|(_, &n)| (lo..=hi).contains(&n))
        .map(|(i, _)| i)
        .collect();
    if sel.is_empty() {
        anyhow::bail!(
            "--frames `{spec}` selects none of the dataset's frames ({})",
            match (numbers.first(), numbers.last()) {
                (Some(a), Some(b)) => format!("{a}..{b}"),
                _ => "it has none".into(),
            }
        );
    }
    Ok(sel)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frame_selection() {
        let nums = [1, 2, 3, 4, 5];
        assert_eq!(select_frames(None, &nums).unwrap(), vec![0, 1, 2, 3, 4]);
        assert_eq!(select_frames(Some("2..3"), &nums).unwrap(), vec![1, 2]);
        assert_eq!(select_frames(Some("2..=3"), &nums).unwrap(), vec![1, 2]);
        assert_eq!(select_frames(Some("4.."), &nums).unwrap(), vec![3, 4]);
        assert_eq!(select_frames(Some("..1"), &nums).unwrap(), vec![0]);
        assert_eq!(select_frames(Some("5"), &nums).unwrap(), vec![4]);
        assert!(select_frames(Some("7..9"), &nums).is_err());
        assert!(select_frames(Some("3..2"), &nums).is_err());
        assert!(select_frames(Some("a..2"), &nums).is_err());
        assert!(select_frames(Some(""), &nums).is_err());
    }
}
