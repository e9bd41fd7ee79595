//! Spherical-sweep geometry shared by depth estimation, the simulator's
//! ground truth and TSDF fusion (the equirectangular ray grid and the
//! inverse-depth hypotheses, exactly as `DESIGN.md` defines them), and the
//! CPU reference of every depth-estimation kernel:
//!
//! | stage | module | in → out |
//! |---|---|---|
//! | lookup tables | [`lookup`] | rig, grid, hypotheses → `N×H×W×2` pixels per camera |
//! | normalisation | [`normalize`] | grey image, mask → zero-mean unit-std `f32` image (whole image or local window) |
//! | warp | [`warp`] | normalised image, table → `N×H×W` warped values (NaN = unseen) |
//! | matching cost | [`cost`] | warped values of all cameras → `N×H×W` cost |
//! | confidence scaling | [`confidence`] | cost → `N×H×W` cost, each ray scaled by its factor |
//! | aggregation | [`sgm`] | cost → `N×H×W` 8-path SGM sum |
//! | regression | [`regression`] | aggregated cost → `H×W` index and confidence |
//!
//! All volumes share the hypothesis-major layout of [`VolumeDims`], the same
//! as the Vulkan kernels' buffers. No stage allocates: the caller hands in
//! every buffer, and each stage takes a range of hypotheses, rows or lines so
//! that a host can run disjoint parts in parallel.

pub mod confidence;
pub mod cost;
mod equirect;
mod hypotheses;
pub mod lookup;
pub mod normalize;
pub mod regression;
pub mod sgm;
mod volume;
pub mod warp;

pub use confidence::ConfidenceParams;
pub use cost::CostParams;
pub use equirect::EquirectGrid;
pub use hypotheses::InverseDepthHypotheses;
pub use regression::RegressionParams;
pub use sgm::{SgmParams, SgmPath, SGM_PATHS};
pub use volume::{SweepError, VolumeDims};

/// The sweep's shape: the ray grid and the hypotheses.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SweepGeometry {
    /// Equirectangular grid (default 640 × 160, ±45°).
    pub grid: EquirectGrid,
    /// Inverse-depth hypotheses (default 192, from infinity to `min_depth`).
    pub hypotheses: InverseDepthHypotheses,
}

impl SweepGeometry {
    /// The design's default full-resolution sweep (640 × 160 × 192, ±45°)
    /// down to `min_depth` metres (the config's `omnimvs_sweep_min_depth`).
    pub fn full(min_depth: f64) -> Self {
        Self {
            grid: EquirectGrid::default(),
            hypotheses: InverseDepthHypotheses::from_min_depth(192, min_depth),
        }
    }

    /// A `width × height × count` sweep with latitude `±45°`.
    pub fn new(width: usize, height: usize, count: usize, min_depth: f64) -> Self {
        Self {
            grid: EquirectGrid::new(width, height, core::f64::consts::FRAC_PI_4),
            hypotheses: InverseDepthHypotheses::from_min_depth(count, min_depth),
        }
    }

    /// The half-resolution variant the networks use: `W/2 × H/2` rays and
    /// `N/2` spheres over the same latitude and depth range.
    pub fn half(&self) -> Self {
        let d = self.dims().half();
        Self {
            grid: EquirectGrid::new(d.width, d.height, self.grid.max_latitude),
            hypotheses: InverseDepthHypotheses {
                count: d.count,
                ..self.hypotheses
            },
        }
    }

    /// The volume shape `N × H × W`.
    pub fn dims(&self) -> VolumeDims {
        VolumeDims::new(self.grid.width, self.grid.height, self.hypotheses.count)
    }
}

/// All tunable parameters of the classical sweep, with documented defaults.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SweepParams {
    /// Per-camera normalisation.
    pub normalize: normalize::NormalizeParams,
    /// Matching cost.
    pub cost: CostParams,
    /// Per-ray confidence scaling of the windowed cost, before SGM.
    pub confidence: ConfidenceParams,
    /// SGM aggregation.
    pub sgm: SgmParams,
    /// Soft-argmin regression.
    pub regression: RegressionParams,
}

impl SweepParams {
    /// `Err` unless the normalisation, cost, confidence and SGM parameters
    /// are valid ([`normalize::NormalizeParams::check`],
    /// [`CostParams::check`], [`ConfidenceParams::check`],
    /// [`SgmParams::check`]).
    pub fn check(&self) -> Result<(), SweepError> {
        self.normalize.check()?;
        self.cost.check()?;
        self.confidence.check()?;
        self.sgm.check()
    }
}
