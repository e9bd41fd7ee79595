//! Dataset glue for mapping: which depth maps and poses `omnislam map` fuses.
//!
//! Layout read (the OmniMVS layout plus the simulator's ground truth):
//! `DIR/config.yaml` (only `omnimvs_sweep_min_depth` is read here),
//! `DIR/omnidepth_gt_640/NNNNN.tiff` (float32 inverse depth, 1/m),
//! `DIR/trajectory_gt.tum` (rig→world, one line per frame in frame order).
//! Predicted depth directories hold `NNNNN.tiff` inverse-depth **index** maps
//! and, from `omnislam depth`, `NNNNN_conf.png` confidence maps (8-bit grey,
//! confidence `value/255` in `[0, 1]`).

use crate::io::depth_output::{confidence_path, DepthMeta};
use crate::io::{read_tiff_f32, read_tum, MapF32};
use anyhow::{bail, Context};
use omnislam_core::math::Se3;
use omnislam_core::sweep::InverseDepthHypotheses;
use omnislam_core::tsdf::DepthEncoding;
use std::path::{Path, PathBuf};

/// Folder of ground-truth inverse depth inside a dataset.
pub const GT_DEPTH_DIR: &str = "omnidepth_gt_640";
/// Ground-truth trajectory file inside a dataset.
pub const GT_TRAJECTORY: &str = "trajectory_gt.tum";

/// Where depth maps come from.
#[derive(Clone, Debug, PartialEq)]
pub enum DepthSource {
    /// `DIR/omnidepth_gt_640/*.tiff`, inverse depth in 1/m.
    GroundTruth,
    /// A folder of `*.tiff` inverse-depth index maps.
    Predicted(PathBuf),
}

impl DepthSource {
    /// `gt` or a folder path.
    pub fn parse(s: &str) -> Self {
        if s == "gt" {
            DepthSource::GroundTruth
        } else {
            DepthSource::Predicted(PathBuf::from(s))
        }
    }
}

/// Where poses come from.
#[derive(Clone, Debug, PartialEq)]
pub enum PoseSource {
    /// `DIR/trajectory_gt.tum`.
    GroundTruth,
    /// A TUM file.
    File(PathBuf),
}

impl PoseSource {
    /// `gt` or a file path.
    pub fn parse(s: &str) -> Self {
        if s == "gt" {
            PoseSource::GroundTruth
        } else {
            PoseSource::File(PathBuf::from(s))
        }
    }
}

/// One frame to fuse.
#[derive(Clone, Debug, PartialEq)]
pub struct MappingFrame {
    /// The depth map file.
    pub depth: PathBuf,
    /// Its confidence map (`NNNNN_conf.png` beside a predicted depth map),
    /// when there is one.
    pub confidence: Option<PathBuf>,
    /// Its pose `T_world_rig`.
    pub T_world_rig: Se3,
}

/// Everything `omnislam map` fuses.
#[derive(Clone, Debug, PartialEq)]
pub struct MappingInput {
    /// Frames in order.
    pub frames: Vec<MappingFrame>,
    /// How the depth values are encoded.
    pub encoding: DepthEncoding,
}

impl MappingInput {
    /// Reads the depth map of frame `i`.
    pub fn read_depth(&self, i: usize) -> anyhow::Result<MapF32> {
        let f = self.frames.get(i).context("frame index out of range")?;
        Ok(read_tiff_f32(&f.depth)?)
    }

    /// Reads the confidence map of frame `i` (`[0, 1]`, row-major, of
    /// `width × height` like its depth map); an error when it has none or
    /// its size differs.
    pub fn read_confidence(
        &self,
        i: usize,
        width: usize,
        height: usize,
    ) -> anyhow::Result<Vec<f32>> {
        let f = self.frames.get(i).context("frame index out of range")?;
        let path = f.confidence.as_ref().with_context(|| {
            format!(
                "{}: no confidence map beside it (NNNNN_conf.png, written by `omnislam depth`)",
                f.depth.display()
            )
        })?;
        let img = image::open(path)
            .with_context(|| format!("reading {}", path.display()))?
            .into_luma8();
        if (img.width() as usize, img.height() as usize) != (width, height) {
            bail!(
                "{}: {}×{} confidence map for a {width}×{height} depth map",
                path.display(),
                img.width(),
                img.height()
            );
        }
        Ok(img
            .into_raw()
            .into_iter()
            .map(|c| f32::from(c) / 255.0)
            .collect())
    }
}

fn find_key<'v>(v: &'v serde_norway::Value, key: &str) -> Option<&'v serde_norway::Value> {
    match v {
        serde_norway::Value::Mapping(m) => {
            for (k, val) in m {
                if k.as_str() == Some(key) {
                    return Some(val);
                }
            }
            m.iter().find_map(|(_, val)| find_key(val, key))
        }
        serde_norway::Value::Sequence(s) => s.iter().find_map(|val| find_key(val, key)),
        _ => None,
    }
}

/// `omnimvs_sweep_min_depth` (metres) from `DIR/config.yaml` (found at any
/// nesting level; OmniMVS puts it under `config:`).
pub fn read_sweep_min_depth(dir: &Path) -> anyhow::Result<f64> {
    let path = dir.join("config.yaml");
    let text =
        std::fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?;
    let v: serde_norway::Value =
        serde_norway::from_str(&text).with_context(|| format!("parsing {}", path.display()))?;
    let d = find_key(&v, "omnimvs_sweep_min_depth")
        .and_then(|x| x.as_f64())
        .with_context(|| format!("{}: no numeric omnimvs_sweep_min_depth", path.display()))?;
    if !(d > 0.0 && d.is_finite()) {
        bail!(
            "{}: omnimvs_sweep_min_depth must be > 0, is {d}",
            path.display()
        );
    }
    Ok(d)
}

/// The `*.tiff` files of a folder, sorted by name.
pub fn list_tiffs(dir: &Path) -> anyhow::Result<Vec<PathBuf>> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .with_context(|| format!("listing {}", dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.extension()
                .and_then(|e| e.to_str())
                .is_some_and(|e| e.eq_ignore_ascii_case("tiff") || e.eq_ignore_ascii_case("tif"))
        })
        .collect();
    v.sort();
    Ok(v)
}

/// Pairs depth maps with poses. The `k`-th line of the trajectory is the
/// `k`-th frame of the dataset (the sorted ground-truth depth files). Depth
/// files are matched to frames by file name when the dataset's ground-truth
/// folder lists them, otherwise by order (then the counts must agree).
/// Predicted index maps are the frames the folder's `depth.json` (written
/// by `omnislam depth`) lists, decoded with its hypotheses; without one,
/// every `*.tiff` of the folder, decoded with `num_hypotheses` and the
/// config's minimum depth.
pub fn load_mapping_input(
    dir: &Path,
    depth: &DepthSource,
    poses: &PoseSource,
    num_hypotheses: usize,
) -> anyhow::Result<MappingInput> {
    let tum = match poses {
        PoseSource::GroundTruth => dir.join(GT_TRAJECTORY),
        PoseSource::File(p) => p.clone(),
    };
    let poses = read_tum(&tum)?;
    let gt_dir = dir.join(GT_DEPTH_DIR);
    let gt_files = if gt_dir.is_dir() {
        list_tiffs(&gt_dir)?
    } else {
        Vec::new()
    };
    let (files, encoding) = match depth {
        DepthSource::GroundTruth => (gt_files.clone(), DepthEncoding::InverseDepth),
        DepthSource::Predicted(p) => match DepthMeta::read(p)? {
            Some(meta) => (
                meta.listed_index_paths(p, "fused")?,
                DepthEncoding::InverseDepthIndex(meta.hypotheses()),
            ),
            None => {
                let min_depth = read_sweep_min_depth(dir)?;
                if num_hypotheses < 2 {
                    bail!("need at least 2 inverse-depth hypotheses");
                }
                (
                    list_tiffs(p)?,
                    DepthEncoding::InverseDepthIndex(InverseDepthHypotheses::from_min_depth(
                        num_hypotheses,
                        min_depth,
                    )),
                )
            }
        },
    };
    if files.is_empty() {
        bail!("no depth maps found");
    }
    let by_name = !gt_files.is_empty() && gt_files.len() == poses.len();
    let mut frames = Vec::with_capacity(files.len());
    for (k, f) in files.iter().enumerate() {
        let idx = if by_name {
            let name = f.file_name();
            gt_files
                .iter()
                .position(|g| g.file_name() == name)
                .with_context(|| {
                    format!(
                        "{}: no frame of that name in {}",
                        f.display(),
                        gt_dir.display()
                    )
                })?
        } else {
            if files.len() != poses.len() {
                bail!(
                    "{} depth maps but {} poses in {}",
                    files.len(),
                    poses.len(),
                    tum.display()
                );
            }
            k
        };
        let pose = poses
            .get(idx)
            .with_context(|| format!("no pose for frame {idx} in {}", tum.display()))?;
        let confidence = match depth {
            DepthSource::GroundTruth => None,
            DepthSource::Predicted(_) => Some(confidence_path(f)).filter(|c| c.is_file()),
        };
        frames.push(MappingFrame {
            depth: f.clone(),
            confidence,
            T_world_rig: pose.T_world_rig,
        });
    }
    Ok(MappingInput { frames, encoding })
}
