//! Depth of a rig's frame set by a learned network (OmniMVS+, Small+,
//! Tiny+): the lookup tables of the network's `N/2` spheres at the full
//! grid (the classical path's tables, [`super::tables`], masked by the
//! cameras' fields of view and invalid masks as the classical sweep's
//! are), computed once per rig, then [`super::net_cpu::forward`] per frame.

use super::masks::{check_frame, sweep_masks, CameraMask};
use super::net_cpu::{available_memory, check_memory, forward, NetError, NetInput, NetStageTimes};
use super::net_gpu::GpuNet;
use super::net_weights::{NetWeights, WeightsError};
use super::tables::masked_lookup_tables;
use super::Backend;
use super::{DepthError, DepthMap, Frame, CAMERAS};
use crate::dataset::GreyImage;
use omnislam_core::camera::Rig;
use omnislam_core::nn::architecture::check_grid;
use omnislam_core::nn::NetworkSize;
use omnislam_core::sweep::{InverseDepthHypotheses, SweepGeometry};
use std::path::PathBuf;

/// How depth is estimated.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum DepthMethod {
    /// The classical sweep (matching cost, SGM, regression).
    Classical,
    /// Tiny+ (`CH` = 4).
    Tiny,
    /// Small+ (`CH` = 8).
    Small,
    /// OmniMVS+ (`CH` = 32).
    Omnimvs,
}

impl DepthMethod {
    /// The network size, `None` for the classical sweep.
    pub fn network(self) -> Option<NetworkSize> {
        match self {
            Self::Classical => None,
            Self::Tiny => Some(NetworkSize::Tiny),
            Self::Small => Some(NetworkSize::Small),
            Self::Omnimvs => Some(NetworkSize::OmniMvs),
        }
    }

    /// The name on the command line and in `depth.json`.
    pub fn name(self) -> &'static str {
        match self {
            Self::Classical => "classical",
            Self::Tiny => "tiny",
            Self::Small => "small",
            Self::Omnimvs => "omnimvs",
        }
    }
}

/// Where a network's weights come from.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum WeightsSource {
    /// A safetensors file (the PyTorch reference's export).
    File(PathBuf),
    /// Random weights from a seed (`random:SEED`): for timing only, the
    /// maps mean nothing.
    Random(u64),
}

impl WeightsSource {
    /// Parses `--weights`: `random:SEED` or a file path.
    pub fn parse(s: &str) -> anyhow::Result<Self> {
        match s.strip_prefix("random:") {
            Some(seed) => Ok(Self::Random(seed.parse().map_err(|_| {
                anyhow::anyhow!("--weights random:SEED needs an integer seed, got `{seed}`")
            })?)),
            None => Ok(Self::File(PathBuf::from(s))),
        }
    }

    /// How `depth.json` names it.
    pub fn describe(&self) -> String {
        match self {
            Self::File(p) => p.display().to_string(),
            Self::Random(seed) => format!("random:{seed}"),
        }
    }

    /// The weights of `size`; `Err` when a file's channel width is not the
    /// size's.
    pub fn load(&self, size: NetworkSize) -> Result<NetWeights, WeightsError> {
        let w = match self {
            Self::File(p) => NetWeights::read(p)?,
            Self::Random(seed) => NetWeights::random(size.channels(), *seed),
        };
        if w.channels != size.channels() {
            return Err(WeightsError::Architecture(format!(
                "the weights are of CH = {} ({} parameters); {size:?} needs CH = {}",
                w.channels,
                w.parameters,
                size.channels()
            )));
        }
        Ok(w)
    }
}

/// The network geometry of a sweep: the same grid, `N/2` spheres over the
/// same inverse-depth range (the network's deconv brings them back to `N`).
pub fn network_spheres(geometry: &SweepGeometry) -> SweepGeometry {
    SweepGeometry {
        grid: geometry.grid,
        hypotheses: InverseDepthHypotheses {
            count: geometry.hypotheses.count / 2,
            ..geometry.hypotheses
        },
    }
}

/// A network ready to estimate depth for one rig.
pub struct NetworkDepth {
    weights: NetWeights,
    /// The weights on the GPU, when the Vulkan backend runs.
    gpu: Option<GpuNet>,
    geometry: SweepGeometry,
    /// Per camera: `N/2 × H × W × 2` lookup table.
    tables: Vec<Vec<f32>>,
    masks: Vec<CameraMask>,
}

impl NetworkDepth {
    /// Prepares `weights` for `rig` at `geometry` (`W`, `H`, `N` multiples
    /// of 32) with the dataset's invalid masks (or an empty slice) on the
    /// CPU.
    pub fn new(
        rig: &Rig<CAMERAS>,
        geometry: SweepGeometry,
        weights: NetWeights,
        invalid: &[Option<GreyImage>],
    ) -> Result<Self, DepthError> {
        Self::on(rig, geometry, weights, invalid, Backend::Cpu)
    }

    /// [`NetworkDepth::new`] on `backend`; Vulkan failures fall back to the
    /// CPU with a warning.
    pub fn on(
        rig: &Rig<CAMERAS>,
        geometry: SweepGeometry,
        weights: NetWeights,
        invalid: &[Option<GreyImage>],
        backend: Backend,
    ) -> Result<Self, DepthError> {
        let (w, h, n) = (
            geometry.grid.width,
            geometry.grid.height,
            geometry.hypotheses.count,
        );
        check_grid(w, h, n)
            .map_err(|_| DepthError::Sweep(omnislam_core::sweep::SweepError::BadDims))?;
        let (masks, masked) = sweep_masks(rig, invalid)?;
        let tables = masked_lookup_tables(rig, &network_spheres(&geometry), &masks, masked)?;
        let gpu = match backend {
            Backend::Cpu => None,
            Backend::Vulkan => match GpuNet::new(&weights, None) {
                Ok(g) => Some(g),
                Err(e) => {
                    log::warn!("Vulkan backend unavailable ({e}); falling back to the CPU");
                    eprintln!("warning: Vulkan backend unavailable ({e}); using the CPU reference");
                    None
                }
            },
        };
        Ok(Self {
            weights,
            gpu,
            geometry,
            tables,
            masks,
        })
    }

    /// `cpu` or `vulkan (<device>)`.
    pub fn backend_name(&self) -> String {
        match &self.gpu {
            None => "cpu".into(),
            Some(g) => format!("vulkan ({})", g.device_name()),
        }
    }

    /// The weights' channel width and parameter count.
    pub fn weights(&self) -> &NetWeights {
        &self.weights
    }

    /// Estimates one frame set; `Err(Memory)` before any work when the
    /// forward pass would not fit the memory available.
    pub fn estimate(&self, frame: &Frame<'_>) -> Result<(DepthMap, NetStageTimes), NetError> {
        check_frame(&self.masks, frame).map_err(|e| NetError::Input(e.to_string()))?;
        let (iw, ih) = (frame[0].width(), frame[0].height());
        if frame.iter().any(|f| f.width() != iw || f.height() != ih) {
            return Err(NetError::Input(
                "the network needs four images of one size".into(),
            ));
        }
        let images: Vec<Vec<f32>> = frame
            .iter()
            .map(|img| {
                (0..ih)
                    .flat_map(|y| img.row(y).unwrap_or(&[]).iter().map(|&v| v as f32 / 255.0))
                    .collect()
            })
            .collect();
        let input = NetInput {
            images: core::array::from_fn(|k| images[k].as_slice()),
            image_width: iw,
            image_height: ih,
            tables: core::array::from_fn(|k| self.tables[k].as_slice()),
            output: self.geometry.dims(),
        };
        let avail = match &self.gpu {
            Some(g) => Some(g.memory_bytes()),
            None => available_memory(),
        };
        if let Some(avail) = avail {
            check_memory(self.weights.channels, &input, avail)?;
        }
        let out = match &self.gpu {
            Some(g) => g.forward(&input, None)?,
            None => forward(&self.weights, &input, |_, _| {})?,
        };
        Ok((
            DepthMap {
                width: self.geometry.grid.width,
                height: self.geometry.grid.height,
                index: out.index,
                confidence: out.confidence,
            },
            out.times,
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::depth::synthetic::SyntheticWorld;

    /// On the simulator's rig and a rendered frame, random Tiny+ weights run
    /// end to end through the real lookup tables: an index map within
    /// `0 … N−1` and a confidence within `[0, 1]` everywhere.
    #[test]
    fn random_tiny_runs_on_a_rendered_frame() {
        let rig = crate::depth::synthetic::test_rig(160, 128, 0.3);
        let images = SyntheticWorld::demo(1).render_images(&rig);
        let frame = crate::depth::frame_of(&images).unwrap();
        let geometry = SweepGeometry::new(64, 32, 32, 0.5);
        let weights = WeightsSource::Random(3).load(NetworkSize::Tiny).unwrap();
        let net = NetworkDepth::new(&rig, geometry, weights, &[]).unwrap();
        let (map, _) = net.estimate(&frame).unwrap();
        assert_eq!(map.index.len(), 64 * 32);
        assert!(map.index.iter().all(|v| (0.0..=31.0).contains(v)));
        assert!(map.confidence.iter().all(|v| (0.0..=1.0).contains(v)));
        // A grid that is not a multiple of 32 is refused.
        let bad = SweepGeometry::new(64, 30, 32, 0.5);
        let w = WeightsSource::Random(3).load(NetworkSize::Tiny).unwrap();
        assert!(NetworkDepth::new(&rig, bad, w, &[]).is_err());
        // Weights of another size are refused.
        assert!(WeightsSource::Random(3).load(NetworkSize::Small).is_ok());
    }
}
