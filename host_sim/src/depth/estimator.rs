//! Backend choice: Vulkan or the CPU reference, with a warning and a
//! fallback to the CPU when Vulkan is unavailable.

use super::gpu::VulkanSweep;
use super::{CpuSweep, DepthError, DepthMap, Frame, StageTimes, CAMERAS};
use crate::dataset::GreyImage;
use omnislam_core::camera::Rig;
use omnislam_core::sweep::{SweepGeometry, SweepParams};

/// Which implementation runs the sweep.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Backend {
    /// The Vulkan kernels (lavapipe without a GPU); falls back to the CPU
    /// with a warning when no Vulkan driver exists.
    Vulkan,
    /// The CPU reference (`core::sweep` with rayon).
    Cpu,
}

/// A depth estimator for one rig on one backend.
pub enum DepthEstimator {
    /// CPU reference.
    Cpu(Box<CpuSweep>),
    /// Vulkan.
    Vulkan(Box<VulkanSweep>),
}

impl DepthEstimator {
    /// Prepares `rig` on `backend`; Vulkan failures fall back to the CPU
    /// with a logged warning.
    pub fn new(
        rig: &Rig<CAMERAS>,
        geometry: SweepGeometry,
        params: SweepParams,
        backend: Backend,
    ) -> Result<Self, DepthError> {
        Self::with_invalid_masks(rig, geometry, params, backend, &[])
    }

    /// [`DepthEstimator::new`] with the dataset's invalid masks (one per
    /// camera, `None` for none, or an empty slice; see [`super::masks`]).
    pub fn with_invalid_masks(
        rig: &Rig<CAMERAS>,
        geometry: SweepGeometry,
        params: SweepParams,
        backend: Backend,
        invalid: &[Option<GreyImage>],
    ) -> Result<Self, DepthError> {
        if backend == Backend::Vulkan {
            match VulkanSweep::with_invalid_masks(rig, geometry, params, None, invalid) {
                Ok(v) => {
                    log::info!("depth on Vulkan device `{}`", v.device_name());
                    return Ok(Self::Vulkan(Box::new(v)));
                }
                Err(e) => {
                    log::warn!(
                        "Vulkan backend unavailable ({e}); falling back to the CPU reference"
                    );
                    eprintln!("warning: Vulkan backend unavailable ({e}); using the CPU reference");
                }
            }
        }
        Ok(Self::Cpu(Box::new(CpuSweep::with_invalid_masks(
            rig, geometry, params, invalid,
        )?)))
    }

    /// A short name of the backend in use (`cpu` or the device's name).
    pub fn backend_name(&self) -> String {
        match self {
            Self::Cpu(_) => "cpu".into(),
            Self::Vulkan(v) => format!("vulkan ({})", v.device_name()),
        }
    }

    /// Replaces the sweep parameters (tables stay valid).
    pub fn set_params(&mut self, params: SweepParams) -> Result<(), DepthError> {
        match self {
            Self::Cpu(c) => c.set_params(params),
            Self::Vulkan(v) => v.set_params(params),
        }
    }

    /// Estimates one frame set.
    pub fn estimate(&mut self, frame: &Frame<'_>) -> Result<(DepthMap, StageTimes), DepthError> {
        match self {
            Self::Cpu(c) => c.estimate(frame),
            Self::Vulkan(v) => v.estimate(frame),
        }
    }
}
