//! The Vulkan pipeline for one rig: lookup tables on the GPU (OCam cameras;
//! other models get the CPU tables uploaded), masks uploaded once.

use super::masks::{check_frame, sweep_masks, CameraMask};
use super::tables::masked_lookup_tables;
use super::{DepthError, DepthMap, Frame, StageTimes, CAMERAS};
use crate::dataset::GreyImage;
use omnislam_core::camera::{Camera, Rig};
use omnislam_core::sweep::{SweepGeometry, SweepParams};
use omnislam_vulkan::{Context, GpuSweep};

/// The GPU sweep of one rig.
pub struct VulkanSweep {
    sweep: GpuSweep,
    geometry: SweepGeometry,
    masks: Vec<CameraMask>,
}

impl VulkanSweep {
    /// Opens the device (`device`: index or name substring, else the
    /// `OMNISLAM_VULKAN_DEVICE` variable) and prepares the rig.
    pub fn new(
        rig: &Rig<CAMERAS>,
        geometry: SweepGeometry,
        params: SweepParams,
        device: Option<&str>,
    ) -> Result<Self, DepthError> {
        Self::with_invalid_masks(rig, geometry, params, device, &[])
    }

    /// [`VulkanSweep::new`] with the dataset's invalid masks, as
    /// [`CpuSweep::with_invalid_masks`](super::CpuSweep::with_invalid_masks):
    /// with any, the lookup tables are computed and masked on the host
    /// (the same tables as the CPU's) instead of by the kernel.
    pub fn with_invalid_masks(
        rig: &Rig<CAMERAS>,
        geometry: SweepGeometry,
        params: SweepParams,
        device: Option<&str>,
        invalid: &[Option<GreyImage>],
    ) -> Result<Self, DepthError> {
        let ctx = Context::new(device)?;
        let (masks, masked) = sweep_masks(rig, invalid)?;
        let sizes: Vec<(usize, usize)> = masks.iter().map(|(w, h, _)| (*w, *h)).collect();
        let mut sweep = GpuSweep::new(&ctx, geometry.dims(), &sizes, params)?;
        if !masked && rig.cameras().iter().all(|c| matches!(c, Camera::Ocam(_))) {
            sweep.compute_luts(rig, &geometry.grid, &geometry.hypotheses)?;
        } else {
            let luts = masked_lookup_tables(rig, &geometry, &masks, masked)?;
            let refs: Vec<&[f32]> = luts.iter().map(Vec::as_slice).collect();
            sweep.upload_luts(&refs)?;
        }
        let mrefs: Vec<&[u8]> = masks.iter().map(|(_, _, m)| m.as_slice()).collect();
        sweep.upload_masks(&mrefs)?;
        Ok(Self {
            sweep,
            geometry,
            masks,
        })
    }

    /// The device's name.
    pub fn device_name(&self) -> &str {
        self.sweep.device_name()
    }

    /// The underlying GPU pipeline (stage-level access for tests and benches).
    pub fn gpu(&mut self) -> &mut GpuSweep {
        &mut self.sweep
    }

    /// Replaces the parameters.
    pub fn set_params(&mut self, params: SweepParams) -> Result<(), DepthError> {
        Ok(self.sweep.set_params(params)?)
    }

    /// Estimates one frame set.
    pub fn estimate(&mut self, frame: &Frame<'_>) -> Result<(DepthMap, StageTimes), DepthError> {
        check_frame(&self.masks, frame)?;
        // Pack strided views tightly.
        let packed: Vec<Vec<u8>> = frame
            .iter()
            .map(|v| {
                (0..v.height())
                    .flat_map(|y| v.row(y).unwrap_or(&[]).iter().copied())
                    .collect()
            })
            .collect();
        let refs: Vec<&[u8]> = packed.iter().map(Vec::as_slice).collect();
        let (index, confidence, t) = self.sweep.run(&refs)?;
        let d = self.geometry.dims();
        Ok((
            DepthMap {
                width: d.width,
                height: d.height,
                index,
                confidence,
            },
            StageTimes {
                normalize: t.normalize,
                warp: t.warp,
                cost: t.cost,
                sgm: t.sgm,
                regression: t.regression,
            },
        ))
    }
}
