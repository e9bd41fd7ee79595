//! Datasets in the public OmniMVS layout:
//!
//! ```text
//! DIR/config.yaml                 rig (OmniMVS config; dataset.img_fmt/start/step/end)
//! DIR/cam1..cam4/NNNNN.png        frames (the config's img_fmt, e.g. cam%d/%05d.png)
//! DIR/mask1..mask4.png            invalid masks named by cameras[k].invalid_mask (non-zero = invalid)
//! DIR/omnidepth_gt_640/NNNNN.tiff ground-truth inverse depth, float32, 1/m (0 = nothing hit)
//! DIR/trajectory_gt.tum           ground-truth rig poses, TUM `t x y z qx qy qz qw` (rig→world)
//! DIR/scene.json                  what the simulator built (seed, parameters)
//! ```
//!
//! [`Dataset`] reads real samples (`sunny_single`: `cam%d/%04d.png`, RGB,
//! no masks) as well as the simulator's output; [`DatasetWriter`] writes it.

mod error;
mod grey;
mod img_fmt;
mod reader;
mod selection;
mod writer;

pub use error::DatasetError;
pub use grey::GreyImage;
pub use img_fmt::format_path;
pub use reader::{decode_grey, load_grey, Dataset, DatasetRange, MAX_IMAGE_DECODE_RATIO};
pub use selection::{select_frames, FrameSelection};
pub use writer::DatasetWriter;

/// Folder of the ground-truth inverse-depth maps.
pub const GT_DEPTH_DIR: &str = "omnidepth_gt_640";
/// File of the ground-truth trajectory.
pub const GT_TRAJECTORY: &str = "trajectory_gt.tum";
/// File describing a simulated scene.
pub const SCENE_JSON: &str = "scene.json";
/// Image pattern the writer uses (5 digits from 00001).
pub const WRITER_IMG_FMT: &str = "cam%d/%05d.png";
