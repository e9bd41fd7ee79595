//! The sweep's lookup tables of a rig (where each ray's point on each
//! hypothesis lands in each camera, `core::sweep::lookup`), computed with
//! rayon for both backends: the CPU's tables, and the GPU's where the kernel
//! cannot compute them (a non-OCam camera, or masked tables).

use super::masks::{mask_lookup_tables, CameraMask};
use super::{DepthError, CAMERAS};
use omnislam_core::camera::Rig;
use omnislam_core::sweep::{lookup, SweepGeometry};
use rayon::prelude::*;

/// Computes every camera's lookup table (all hypotheses), camera `k` at
/// index `k`, with rayon.
pub fn lookup_tables(
    rig: &Rig<CAMERAS>,
    geometry: &SweepGeometry,
) -> Result<Vec<Vec<f32>>, DepthError> {
    let dims = geometry.dims();
    let slice = 2 * dims.slice_len();
    let mut out = Vec::with_capacity(CAMERAS);
    for k in 0..CAMERAS {
        let (Some(cam), Some(pose)) = (rig.camera(k), rig.T_rig_cam(k)) else {
            return Err(DepthError::CameraSeesNothing(k));
        };
        let mut table = vec![0f32; dims.count * slice];
        let valid: Result<Vec<usize>, _> = table
            .par_chunks_mut(slice)
            .enumerate()
            .map(|(n, t)| {
                lookup::lookup_table(cam, pose, &geometry.grid, &geometry.hypotheses, n, t)
            })
            .collect();
        if valid?.iter().sum::<usize>() == 0 {
            return Err(DepthError::CameraSeesNothing(k));
        }
        out.push(table);
    }
    Ok(out)
}

/// [`lookup_tables`], with the entries that would sample a pixel outside
/// `sweep` (from [`super::masks::sweep_masks`]) unseen when `masked`.
pub fn masked_lookup_tables(
    rig: &Rig<CAMERAS>,
    geometry: &SweepGeometry,
    sweep: &[CameraMask],
    masked: bool,
) -> Result<Vec<Vec<f32>>, DepthError> {
    let mut luts = lookup_tables(rig, geometry)?;
    if masked {
        mask_lookup_tables(&mut luts, sweep)?;
    }
    Ok(luts)
}
