//! What a report shows: the typed input of [`super::render_report`], filled
//! by the run driver from what it computed (nothing here is read from
//! files).

use super::mesh_preview::MeshView;
use crate::dataset::GreyImage;
use crate::map::Mesh;
pub use omnislam_core::vo::odometry::TrackingState;

/// Everything one `report.html` shows. Every string is the caller's and is
/// escaped on output; empty lists and `None`s render as a short note
/// instead of their section's figure.
#[derive(Clone, Debug, Default)]
pub struct ReportData {
    /// Page title (e.g. `omnislam run: urban, 40 frame sets`).
    pub title: String,
    /// The dataset folder, as given on the command line.
    pub data_path: String,
    /// Settings of the run as `key → value` strings, in display order
    /// (backend, depth every K, voxel size, …). No dates: a report of the
    /// same run is the same file.
    pub settings: Vec<(String, String)>,
    /// The estimated rig trajectory, one pose per frame set, in order.
    pub trajectory: Vec<ReportPose>,
    /// Ground-truth rig positions (world frame, metres, the frame the
    /// trajectory is in), drawn beside the estimate; `None` without ground
    /// truth.
    pub ground_truth: Option<Vec<[f64; 3]>>,
    /// Rig positions after loop closing (world, metres), one per frame set;
    /// `None` when loop closing did not run.
    pub closed_trajectory: Option<Vec<[f64; 3]>>,
    /// Accepted loops as pairs of frame-set indices (query, candidate) into
    /// the trajectory.
    pub loops: Vec<[usize; 2]>,
    /// A few frame sets' images beside their depth maps.
    pub depth_previews: Vec<DepthPreview>,
    /// The fused mesh (world frame, metres), rendered to a preview image;
    /// `None` when nothing was fused.
    pub mesh: Option<Mesh>,
    /// How the mesh preview looks at the mesh (the default: an oblique
    /// view from above; set `max_height` to cut a ceiling away).
    pub mesh_view: MeshView,
    /// Metric tables (depth E, ATE/RPE, completeness/accuracy); empty
    /// without ground truth ("no ground truth: no metrics").
    pub metrics: Vec<MetricSection>,
    /// Time per stage: `(stage, milliseconds per frame set)`, in display
    /// order.
    pub stages: Vec<(String, f64)>,
    /// Free-form remarks shown at the end (warnings of the run, fallbacks).
    pub notes: Vec<String>,
}

/// The tracking state named `name` as [`TrackingState::name`] writes it
/// (`initializing`, `tracking`, `lost`; e.g. from `run.json`), `None` for
/// any other string.
pub fn tracking_state_from_name(name: &str) -> Option<TrackingState> {
    [
        TrackingState::Initializing,
        TrackingState::Tracking,
        TrackingState::Lost,
    ]
    .into_iter()
    .find(|s| s.name() == name)
}

/// One frame set's estimated pose.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ReportPose {
    /// Timestamp, seconds (the trajectory file's).
    pub t: f64,
    /// The rig's position in the world frame (metres): the translation of
    /// `T_world_rig`. The world is y-down like the rig, so height is `−y`.
    pub position: [f64; 3],
    /// The frame set became a keyframe.
    pub keyframe: bool,
    /// The odometry's state after this frame set.
    pub state: TrackingState,
}

/// One frame set's images and depth map, shown side by side.
#[derive(Clone, Debug)]
pub struct DepthPreview {
    /// The frame number (the dataset's file number).
    pub frame: u64,
    /// The four fisheye images (any count is shown), full size: the report
    /// downscales them to [`super::FISHEYE_WIDTH`] columns.
    pub images: Vec<GreyImage>,
    /// The colourised depth map.
    pub depth: DepthImage,
    /// A caption under the depth map (e.g. `estimated, cpu` or `ground
    /// truth`); may be empty.
    pub caption: String,
}

/// A colour image as the caller has it.
#[derive(Clone, Debug, PartialEq)]
pub enum DepthImage {
    /// The bytes of a PNG file (e.g. `depth/NNNNN.png` as `omnislam depth`
    /// writes it); checked by decoding, shrunk when wider than
    /// [`super::DEPTH_MAX_WIDTH`].
    Png(Vec<u8>),
    /// Row-major RGB pixels, 3 bytes each (e.g.
    /// [`crate::depth::colour::colourise_index`]'s output).
    Rgb {
        /// Columns.
        width: usize,
        /// Rows.
        height: usize,
        /// `3 · width · height` bytes.
        pixels: Vec<u8>,
    },
}

/// A titled table of metrics.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct MetricSection {
    /// Title of the table (e.g. `Trajectory (ATE after SE(3) alignment)`).
    pub title: String,
    /// Its rows, in display order.
    pub rows: Vec<MetricRow>,
}

/// One metric.
#[derive(Clone, Debug, PartialEq)]
pub struct MetricRow {
    /// What is measured (e.g. `ATE RMSE`).
    pub name: String,
    /// Its value.
    pub value: MetricValue,
    /// Unit or note (e.g. `m`, `% within 0.3 m`); may be empty.
    pub unit: String,
}

/// A metric's value: a number (shown with 4 significant digits) or text.
#[derive(Clone, Debug, PartialEq)]
pub enum MetricValue {
    /// A number; NaN and infinities are shown as `n/a`.
    Number(f64),
    /// Text shown as it is (escaped).
    Text(String),
}

impl MetricRow {
    /// A numeric row.
    pub fn number(name: impl Into<String>, value: f64, unit: impl Into<String>) -> Self {
        Self {
            name: name.into(),
            value: MetricValue::Number(value),
            unit: unit.into(),
        }
    }

    /// A text row.
    pub fn text(
        name: impl Into<String>,
        value: impl Into<String>,
        unit: impl Into<String>,
    ) -> Self {
        Self {
            name: name.into(),
            value: MetricValue::Text(value.into()),
            unit: unit.into(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn state_names_round_trip() {
        for state in [
            TrackingState::Initializing,
            TrackingState::Tracking,
            TrackingState::Lost,
        ] {
            assert_eq!(tracking_state_from_name(state.name()), Some(state));
        }
        assert_eq!(tracking_state_from_name("Tracking"), None);
        assert_eq!(tracking_state_from_name(""), None);
    }
}
