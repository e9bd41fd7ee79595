//! Where a TSDF map is integrated: [`MapBackend`] names it (`omnislam map
//! --backend`, `omnislam bench tsdf --backend`), [`Fusion`] is a map
//! integrated there, with the Vulkan path falling back to the CPU (with a
//! warning) when no Vulkan driver exists, as `omnislam depth` does.

use super::fusion::{HostTsdf, Strategy};
use super::gpu::{VulkanFrameTimes, VulkanTsdf};
use omnislam_core::math::Se3;
use omnislam_core::sweep::EquirectGrid;
use omnislam_core::tsdf::{DepthEncoding, IntegrationStats, IntegratorConfig};
use omnislam_vulkan::{GpuTsdfError, VkError};

/// Which implementation integrates the depth maps.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum MapBackend {
    /// The CPU integrators of `core::tsdf`, with the chosen strategy.
    #[default]
    Cpu,
    /// The Vulkan kernels (lavapipe without a GPU): the projective strategy
    /// on the device ([`VulkanTsdf`]); falls back to the CPU with a warning
    /// when no Vulkan driver exists.
    Vulkan,
}

/// A TSDF map integrated on the CPU or on a Vulkan device.
pub enum Fusion {
    /// The CPU integrators.
    Cpu(Box<HostTsdf>),
    /// The Vulkan integration (its host map holds the read-back voxels).
    Vulkan(Box<VulkanTsdf>),
}

impl Fusion {
    /// An empty map for depth maps on `grid`, integrating with `cfg`,
    /// holding at most `max_blocks` blocks, on `backend`: on the CPU with
    /// `strategy`; on Vulkan with the projective strategy on the device
    /// chosen by `OMNISLAM_VULKAN_DEVICE` (else the best available), or,
    /// when there is no Vulkan driver or device at all
    /// ([`VkError::NoVulkan`]), on the CPU with `strategy` and a warning on
    /// stderr; every other Vulkan failure is an error.
    pub fn new(
        grid: EquirectGrid,
        cfg: IntegratorConfig,
        strategy: Strategy,
        max_blocks: usize,
        backend: MapBackend,
    ) -> Result<Self, GpuTsdfError> {
        if backend == MapBackend::Vulkan {
            match VulkanTsdf::new(grid, cfg, max_blocks, None) {
                Ok(v) => {
                    log::info!("TSDF integration on Vulkan device `{}`", v.device_name());
                    return Ok(Self::Vulkan(Box::new(v)));
                }
                // Only a missing driver falls back: any other failure (out
                // of memory, a limit, a device that is not there) is the
                // user's to see, not a CPU run under a Vulkan label.
                Err(GpuTsdfError::Vulkan(e @ VkError::NoVulkan(_))) => {
                    log::warn!("Vulkan backend unavailable ({e}); integrating on the CPU");
                    eprintln!(
                        "warning: Vulkan backend unavailable ({e}); integrating on the CPU ({strategy:?})"
                    );
                }
                Err(e) => return Err(e),
            }
        }
        Ok(Self::Cpu(Box::new(HostTsdf::new(
            grid, cfg, strategy, max_blocks,
        )?)))
    }

    /// A short name of the backend in use (`cpu` or `vulkan (device)`).
    pub fn backend_name(&self) -> String {
        match self {
            Self::Cpu(_) => "cpu".into(),
            Self::Vulkan(v) => format!("vulkan ({})", v.device_name()),
        }
    }

    /// The strategy in use (the projective one on Vulkan).
    pub fn strategy(&self) -> Strategy {
        match self {
            Self::Cpu(m) => m.strategy(),
            Self::Vulkan(_) => Strategy::Projective,
        }
    }

    /// Fuses one depth map (row-major on the grid, encoded as `encoding`,
    /// optional confidence) taken at `T_world_rig`; on Vulkan also the
    /// seconds of its steps.
    pub fn integrate(
        &mut self,
        values: &[f32],
        encoding: DepthEncoding,
        confidence: Option<&[f32]>,
        T_world_rig: &Se3,
    ) -> Result<(IntegrationStats, Option<VulkanFrameTimes>), GpuTsdfError> {
        match self {
            Self::Cpu(m) => Ok((
                m.integrate(values, encoding, confidence, T_world_rig)?,
                None,
            )),
            Self::Vulkan(v) => {
                let (st, t) = v.integrate(values, encoding, confidence, T_world_rig)?;
                Ok((st, Some(t)))
            }
        }
    }

    /// The host map (block store, meshing, evaluation); on Vulkan it holds
    /// the voxels read back after every frame.
    pub fn map(&mut self) -> &mut HostTsdf {
        match self {
            Self::Cpu(m) => m,
            Self::Vulkan(v) => v.map(),
        }
    }
}
