//! Where the odometry's depth maps come from (`omnislam vo --depth`).

use crate::dataset::Dataset;
use crate::io::depth_output::{read_index, DepthMeta};
use anyhow::{bail, Context};
use omnislam_core::sweep::EquirectGrid;
use omnislam_core::vo::MapEncoding;
use std::path::PathBuf;

/// The depth the odometry is given, frame set by frame set.
#[derive(Clone, Debug, PartialEq)]
pub enum DepthSource {
    /// No depth: landmarks are triangulated (ROVO).
    None,
    /// The dataset's ground-truth inverse depth (`omnidepth_gt_640/`).
    GroundTruth,
    /// The index maps of an `omnislam depth` output folder; frames without a
    /// map have no depth, as in the paper.
    Predicted(PathBuf),
}

impl DepthSource {
    /// `none`, `gt`, or the path of a depth output folder.
    pub fn parse(s: &str) -> Self {
        match s {
            "none" => Self::None,
            "gt" => Self::GroundTruth,
            dir => Self::Predicted(PathBuf::from(dir)),
        }
    }

    /// Short description for reports.
    pub fn describe(&self) -> String {
        match self {
            Self::None => "none".into(),
            Self::GroundTruth => "gt".into(),
            Self::Predicted(p) => p.display().to_string(),
        }
    }
}

/// One frame set's depth map: values on an equirectangular grid.
pub struct FrameDepth {
    /// The grid.
    pub grid: EquirectGrid,
    /// Row-major values.
    pub values: Vec<f32>,
    /// How the values decode.
    pub encoding: MapEncoding,
}

/// Reads the depth of each frame set of a dataset from a [`DepthSource`].
pub enum DepthReader {
    /// No depth.
    None,
    /// The dataset's ground truth.
    GroundTruth,
    /// An `omnislam depth` folder and its description.
    Predicted(PathBuf, DepthMeta),
}

impl DepthReader {
    /// Checks the source against the dataset: ground truth must exist for
    /// `gt` (at least for the first frame set), a predicted folder must hold
    /// a `depth.json`.
    pub fn open(source: DepthSource, data: &Dataset) -> anyhow::Result<Self> {
        Ok(match source {
            DepthSource::Predicted(dir) => {
                let meta = DepthMeta::read(&dir)?.with_context(|| {
                    format!(
                        "{}: no depth.json (not an `omnislam depth` output folder)",
                        dir.display()
                    )
                })?;
                Self::Predicted(dir, meta)
            }
            DepthSource::GroundTruth => {
                if data.load_gt_inverse_depth(0)?.is_none() {
                    bail!(
                        "{}: --depth gt needs the dataset's ground-truth depth (omnidepth_gt_640/), which it does not have",
                        data.dir.display()
                    );
                }
                Self::GroundTruth
            }
            DepthSource::None => Self::None,
        })
    }

    /// The depth of frame set `index` (number `number`), `None` when there is none.
    pub fn frame(
        &self,
        data: &Dataset,
        index: usize,
        number: u64,
    ) -> anyhow::Result<Option<FrameDepth>> {
        match self {
            Self::None => Ok(None),
            Self::GroundTruth => Ok(data.load_gt_inverse_depth(index)?.map(|m| FrameDepth {
                grid: EquirectGrid::new(m.width, m.height, core::f64::consts::FRAC_PI_4),
                values: m.data,
                encoding: MapEncoding::InverseDepth,
            })),
            Self::Predicted(dir, meta) => {
                if !meta.frames.contains(&number) {
                    return Ok(None);
                }
                Ok(read_index(dir, number)?.map(|m| FrameDepth {
                    grid: EquirectGrid::new(
                        meta.width,
                        meta.height,
                        meta.max_latitude_deg.to_radians(),
                    ),
                    values: m.data,
                    encoding: MapEncoding::Index(meta.hypotheses()),
                }))
            }
        }
    }
}
