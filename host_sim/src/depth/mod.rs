//! Omnidirectional depth by spherical sweeping: the host glue around the
//! `core::sweep` CPU reference and the `omnislam-vulkan` kernels.
//!
//! * [`cpu`] — the CPU reference pipeline (core stages run with rayon over
//!   disjoint hypotheses, rows and paths).
//! * [`gpu`] — the same pipeline on Vulkan (lavapipe on CI machines).
//! * [`estimator`] — backend choice (`vulkan` / `cpu`) with the fallback
//!   to the CPU when no Vulkan driver exists.
//! * [`colour`] — colourised index and confidence PNGs.
//! * [`eval`] — the paper's error (Eq. 1) against ground-truth inverse depth;
//!   [`dataset_eval`] measures a folder of maps against a dataset with it.
//! * [`synthetic`] — a small analytic textured world rendered through a rig,
//!   with ground truth, for tests and the benchmark.
//! * [`job`] — the sweep over a dataset's frames, written in the
//!   depth-output format of [`crate::io::depth_output`]; [`frame_loop`] is
//!   the frame loop it shares with the networks' job (`net_job`).
//! * [`photometric`] — plausibility on real data: photometric consistency of
//!   views warped through an estimated depth map.
//!
//! Stages (each a `core::sweep` function and a Vulkan kernel with the same
//! buffer layout): lookup tables → per-camera normalisation → warp →
//! truncated-AD pair cost + box window → per-ray confidence scaling of the
//! cost (`core::sweep::confidence`) → 8-path SGM wrapping in longitude →
//! soft-argmin regression with an entropy confidence.
//!
//! Why each stage and default is what it is, with the measured figures and
//! the commands that produced them: `docs/depth.md`.

pub mod colour;
pub mod cpu;
pub mod dataset_eval;
pub mod estimator;
pub mod eval;
pub mod frame_loop;
pub mod gpu;
pub mod job;
pub mod masks;
pub mod net_cpu;
pub mod net_depth;
pub mod net_fixture;
pub mod net_gpu;
pub mod net_job;
pub mod net_weights;
pub mod photometric;
pub mod safetensors;
pub mod synthetic;
pub mod tables;

use omnislam_core::image::ImageView;
use omnislam_core::sweep::SweepError;

pub use cpu::CpuSweep;
pub use estimator::{Backend, DepthEstimator};
pub use job::{run_dataset, DepthParams, DepthReport, SweepSettings};

/// The number of cameras of the sweep (the rig's).
pub const CAMERAS: usize = 4;

/// One frame set: the rig's grey images, camera order.
pub type Frame<'a> = [ImageView<'a>; CAMERAS];

/// The views of a frame set of owned grey images, checked for the rig's
/// camera count (sizes are checked by the estimators).
pub fn frame_of(images: &[crate::dataset::GreyImage]) -> Result<Frame<'_>, DepthError> {
    if images.len() != CAMERAS {
        return Err(DepthError::ImageCount {
            got: images.len(),
            want: CAMERAS,
        });
    }
    Ok(core::array::from_fn(|k| images[k].view()))
}

/// A depth estimate on the equirectangular grid.
#[derive(Clone, Debug, PartialEq)]
pub struct DepthMap {
    /// Grid columns `W`.
    pub width: usize,
    /// Grid rows `H`.
    pub height: usize,
    /// Fractional inverse-depth index per ray (0…N−1), row-major `H × W`.
    pub index: Vec<f32>,
    /// Confidence per ray in `[0, 1]` (1 − normalised entropy), row-major.
    pub confidence: Vec<f32>,
}

/// Wall-clock seconds spent in each stage of one frame.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct StageTimes {
    /// Upload (GPU only) and per-camera normalisation.
    pub normalize: f64,
    /// Warping all cameras onto all spheres (`0` on the CPU's fast path,
    /// whose warp is fused into `cost`).
    pub warp: f64,
    /// Pointwise cost and the window filter.
    pub cost: f64,
    /// SGM aggregation over all paths.
    pub sgm: f64,
    /// Soft-argmin regression and confidence (and the read-back on the GPU).
    pub regression: f64,
}

impl StageTimes {
    /// Sum of all stages, seconds.
    pub fn total(&self) -> f64 {
        self.normalize + self.warp + self.cost + self.sgm + self.regression
    }
}

/// Why depth estimation failed.
#[derive(Debug, thiserror::Error)]
pub enum DepthError {
    /// A sweep stage rejected its input (sizes, parameters, NaN).
    #[error("sweep stage failed: {0}")]
    Sweep(#[from] SweepError),
    /// An image's size differs from its camera's.
    #[error(
        "camera {camera}: image is {got_w}x{got_h} but the calibration says {want_w}x{want_h}"
    )]
    ImageSize {
        /// Camera index (0-based).
        camera: usize,
        /// Image width.
        got_w: usize,
        /// Image height.
        got_h: usize,
        /// Calibrated width.
        want_w: usize,
        /// Calibrated height.
        want_h: usize,
    },
    /// A frame set with another number of images than the rig has cameras.
    #[error("{got} images given, the rig has {want} cameras")]
    ImageCount {
        /// Images given.
        got: usize,
        /// Cameras of the rig.
        want: usize,
    },
    /// A camera's invalid mask differs in size from its images.
    #[error(
        "camera {camera}: invalid mask is {got_w}x{got_h} but the calibration says {want_w}x{want_h}"
    )]
    MaskSize {
        /// Camera index (0-based).
        camera: usize,
        /// Mask width.
        got_w: usize,
        /// Mask height.
        got_h: usize,
        /// Calibrated width.
        want_w: usize,
        /// Calibrated height.
        want_h: usize,
    },
    /// Invalid masks given for another number of cameras than the rig has.
    #[error("{got} invalid masks given, the rig has {want} cameras")]
    MaskCount {
        /// Masks given.
        got: usize,
        /// Cameras of the rig.
        want: usize,
    },
    /// A camera sees no ray of the sweep at all (a config that does not match the rig).
    #[error("camera {0} sees no ray of the sweep: does the config match the images?")]
    CameraSeesNothing(usize),
    /// The Vulkan backend failed.
    #[error("vulkan: {0}")]
    Vulkan(#[from] omnislam_vulkan::VkError),
}
