//! The CPU reference pipeline: `core::sweep` stages run with rayon.
//!
//! Lookup tables and field-of-view masks are computed once per rig
//! ([`CpuSweep::new`]); each frame then runs normalisation, warp, cost, SGM
//! and regression ([`CpuSweep::estimate`]). Work is split over disjoint
//! hypothesis slices (warp, cost), rows (regression) and path groups (SGM,
//! each group into its own accumulator, summed at the end).

use super::{DepthError, DepthMap, Frame, StageTimes, CAMERAS};
use omnislam_core::camera::{CameraModel, Rig};
use omnislam_core::sweep::{
    cost, lookup, normalize, regression, sgm, warp, SweepGeometry, SweepParams, VolumeDims,
    SGM_PATHS,
};
use rayon::prelude::*;
use std::time::Instant;

/// The CPU sweep for one rig: its tables, masks and parameters.
pub struct CpuSweep {
    geometry: SweepGeometry,
    params: SweepParams,
    /// Per camera: `N × H × W × 2` lookup table (pixels, NaN = unseen).
    luts: Vec<Vec<f32>>,
    /// Per camera: image size and field-of-view mask.
    masks: Vec<(usize, usize, Vec<u8>)>,
}

/// Computes camera `k`'s lookup table (all hypotheses) with rayon.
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

/// Field-of-view masks of the rig's cameras: `(width, height, mask)`.
pub fn fov_masks(rig: &Rig<CAMERAS>) -> Result<Vec<(usize, usize, Vec<u8>)>, DepthError> {
    rig.cameras()
        .par_iter()
        .map(|cam| {
            let s = cam.image_size();
            let (w, h) = (s.width as usize, s.height as usize);
            let mut mask = vec![0u8; w * h];
            // Row by row in parallel.
            mask.par_chunks_mut(w).enumerate().for_each(|(y, row)| {
                for (x, m) in row.iter_mut().enumerate() {
                    let px = nalgebra::Vector2::new(x as f64, y as f64);
                    *m = u8::from(cam.unproject(&px).is_some());
                }
            });
            Ok((w, h, mask))
        })
        .collect()
}

/// Checks that every image has its camera's calibrated size.
pub fn check_frame(masks: &[(usize, usize, Vec<u8>)], frame: &Frame<'_>) -> Result<(), DepthError> {
    for (k, (img, (w, h, _))) in frame.iter().zip(masks).enumerate() {
        if img.width() != *w || img.height() != *h {
            return Err(DepthError::ImageSize {
                camera: k,
                got_w: img.width(),
                got_h: img.height(),
                want_w: *w,
                want_h: *h,
            });
        }
    }
    Ok(())
}

/// Normalises the four images (per camera mean/std over its mask, over the
/// whole image or a local window as `params` says), then blurs them
/// `params.prefilter` times.
pub fn normalize_frame(
    masks: &[(usize, usize, Vec<u8>)],
    frame: &Frame<'_>,
    params: &normalize::NormalizeParams,
) -> Result<Vec<Vec<f32>>, DepthError> {
    check_frame(masks, frame)?;
    frame
        .par_iter()
        .zip(masks.par_iter())
        .map(|(img, (w, h, mask))| {
            let mut out = vec![0f32; w * h];
            if params.local_radius == 0 {
                let st = normalize::image_stats(img, mask)?;
                normalize::normalize_image(img, mask, &st, &mut out)?;
            } else {
                let mut scratch = vec![0f32; normalize::LOCAL_SCRATCH_PER_PIXEL * w * h];
                normalize::local_normalize(
                    img,
                    mask,
                    params.local_radius,
                    params.local_min_std,
                    &mut scratch,
                    &mut out,
                )?;
            }
            if params.prefilter > 0 {
                let mut scratch = vec![0f32; w * h];
                normalize::binomial_blur(&mut out, *w, *h, params.prefilter, &mut scratch)?;
            }
            Ok(out)
        })
        .collect()
}

impl CpuSweep {
    /// Builds the tables and masks of `rig` for `geometry` (seconds at the
    /// full default size: done once per rig).
    pub fn new(
        rig: &Rig<CAMERAS>,
        geometry: SweepGeometry,
        params: SweepParams,
    ) -> Result<Self, DepthError> {
        geometry.dims().check()?;
        params.cost.check()?;
        params.sgm.check()?;
        Ok(Self {
            geometry,
            params,
            luts: lookup_tables(rig, &geometry)?,
            masks: fov_masks(rig)?,
        })
    }

    /// The sweep's shape.
    pub fn geometry(&self) -> &SweepGeometry {
        &self.geometry
    }

    /// The lookup tables, one `N × H × W × 2` table per camera.
    pub fn luts(&self) -> &[Vec<f32>] {
        &self.luts
    }

    /// The field-of-view masks `(width, height, mask)` per camera.
    pub fn masks(&self) -> &[(usize, usize, Vec<u8>)] {
        &self.masks
    }

    /// The parameters in use.
    pub fn params(&self) -> &SweepParams {
        &self.params
    }

    /// Replaces the parameters (tables stay valid).
    pub fn set_params(&mut self, params: SweepParams) -> Result<(), DepthError> {
        params.cost.check()?;
        params.sgm.check()?;
        self.params = params;
        Ok(())
    }

    /// Estimates the inverse-depth index map of one frame set.
    pub fn estimate(&self, frame: &Frame<'_>) -> Result<(DepthMap, StageTimes), DepthError> {
        let mut t = StageTimes::default();
        let t0 = Instant::now();
        let norm = normalize_frame(&self.masks, frame, &self.params.normalize)?;
        t.normalize = t0.elapsed().as_secs_f64();
        let dims = self.geometry.dims();

        let t0 = Instant::now();
        let warped = self.warp_all(&norm)?;
        t.warp = t0.elapsed().as_secs_f64();

        let t0 = Instant::now();
        let cost = cost_volume(&warped, &dims, &self.params.cost)?;
        t.cost = t0.elapsed().as_secs_f64();

        let t0 = Instant::now();
        let guide = if self.params.sgm.edge_alpha > 0.0 {
            Some(edge_guide(&cost, &warped, &dims)?)
        } else {
            None
        };
        drop(warped);
        let agg = aggregate_guided(&cost, guide.as_deref(), &dims, &self.params.sgm)?;
        drop(cost);
        t.sgm = t0.elapsed().as_secs_f64();

        let t0 = Instant::now();
        let map = regress(&agg, &dims, &self.params.regression)?;
        t.regression = t0.elapsed().as_secs_f64();
        Ok((map, t))
    }

    /// Warps every camera's normalised image: `CAMERAS` volumes `N × H × W`.
    pub fn warp_all(&self, norm: &[Vec<f32>]) -> Result<Vec<Vec<f32>>, DepthError> {
        let dims = self.geometry.dims();
        let hw = dims.slice_len();
        let mut out = Vec::with_capacity(CAMERAS);
        for ((img, (w, h, _)), lut) in norm.iter().zip(&self.masks).zip(&self.luts) {
            let mut vol = vec![0f32; dims.len()];
            vol.par_chunks_mut(hw)
                .zip(lut.par_chunks(2 * hw))
                .try_for_each(|(o, l)| warp::warp(img, *w, *h, l, o))?;
            out.push(vol);
        }
        Ok(out)
    }
}

/// Pointwise cost then the separable window mean: one `N × H × W` volume.
pub fn cost_volume(
    warped: &[Vec<f32>],
    dims: &VolumeDims,
    params: &cost::CostParams,
) -> Result<Vec<f32>, DepthError> {
    let hw = dims.slice_len();
    let mut raw = vec![0f32; dims.len()];
    raw.par_chunks_mut(hw).enumerate().try_for_each(|(n, o)| {
        let views: Vec<&[f32]> = warped.iter().map(|v| &v[n * hw..(n + 1) * hw]).collect();
        if params.census_radius > 0 {
            cost::census_cost_slice(&views, dims.width, dims.height, params, o)
        } else {
            cost::pointwise_cost(&views, params, o)
        }
    })?;
    if params.radius == 0 {
        return Ok(raw);
    }
    let mut tmp = vec![0f32; dims.len()];
    raw.par_chunks(hw)
        .zip(tmp.par_chunks_mut(hw))
        .try_for_each(|(i, o)| cost::box_filter_x(i, dims.width, params.radius, o))?;
    tmp.par_chunks(hw)
        .zip(raw.par_chunks_mut(hw))
        .try_for_each(|(i, o)| cost::box_filter_y(i, dims.width, dims.height, params.radius, o))?;
    Ok(raw)
}

/// The `H × W` guide image of edge-aware SGM ([`sgm::edge_guide`]), rows in parallel.
pub fn edge_guide(
    cost: &[f32],
    warped: &[Vec<f32>],
    dims: &VolumeDims,
) -> Result<Vec<f32>, DepthError> {
    let views: Vec<&[f32]> = warped.iter().map(|v| v.as_slice()).collect();
    let mut g = vec![0f32; dims.slice_len()];
    g.par_chunks_mut(dims.width)
        .enumerate()
        .try_for_each(|(y, row)| sgm::edge_guide(cost, &views, dims, y, row))?;
    Ok(g)
}

/// 8-path SGM: paths split into two groups (one accumulator each), summed.
pub fn aggregate(
    cost: &[f32],
    dims: &VolumeDims,
    params: &sgm::SgmParams,
) -> Result<Vec<f32>, DepthError> {
    aggregate_guided(cost, None, dims, params)
}

/// [`aggregate`] with an optional edge guide (`H × W`, [`edge_guide`]).
pub fn aggregate_guided(
    cost: &[f32],
    guide: Option<&[f32]>,
    dims: &VolumeDims,
    params: &sgm::SgmParams,
) -> Result<Vec<f32>, DepthError> {
    let run = |paths: &[sgm::SgmPath]| -> Result<Vec<f32>, DepthError> {
        let mut acc = vec![0f32; dims.len()];
        let mut scratch = vec![0f32; dims.count * sgm::SGM_LANES];
        for &p in paths {
            sgm::aggregate_path_guided(
                cost,
                guide,
                dims,
                params,
                p,
                0..p.lines(dims),
                &mut scratch,
                &mut acc,
            )?;
        }
        Ok(acc)
    };
    // Two halves of equal work for the two cores: each takes one horizontal
    // path (whose lanes are rows apart in memory, the slowest), one vertical
    // and two diagonals.
    let [h0, h1, v0, v1, d0, d1, d2, d3] = SGM_PATHS;
    let (a, b) = rayon::join(|| run(&[h0, v0, d0, d1]), || run(&[h1, v1, d2, d3]));
    let (mut a, b) = (a?, b?);
    a.par_chunks_mut(dims.slice_len())
        .zip(b.par_chunks(dims.slice_len()))
        .for_each(|(a, b)| a.iter_mut().zip(b).for_each(|(a, b)| *a += b));
    Ok(a)
}

/// Soft-argmin regression of all rows in parallel.
pub fn regress(
    agg: &[f32],
    dims: &VolumeDims,
    params: &regression::RegressionParams,
) -> Result<DepthMap, DepthError> {
    let w = dims.width;
    let mut index = vec![0f32; dims.slice_len()];
    let mut confidence = vec![0f32; dims.slice_len()];
    index
        .par_chunks_mut(w)
        .zip(confidence.par_chunks_mut(w))
        .enumerate()
        .try_for_each(|(y, (i, c))| {
            let mut scratch = vec![0f32; regression::REGRESSION_SCRATCH_PER_COLUMN * w];
            regression::regress_rows(agg, dims, params, y, &mut scratch, i, c)
        })?;
    Ok(DepthMap {
        width: dims.width,
        height: dims.height,
        index,
        confidence,
    })
}
