//! The CPU reference pipeline: `core::sweep` stages run with rayon.
//!
//! Lookup tables and field-of-view masks are computed once per rig
//! ([`CpuSweep::new`]); each frame then runs normalisation, warp, cost, SGM
//! and regression ([`CpuSweep::estimate`]), with the per-ray confidence
//! scaling of the cost between its window and SGM.
//!
//! Two compositions of the same arithmetic:
//! * [`CpuSweep::estimate`] (what the CLI runs) keeps its volumes
//!   **ray-major** (hypotheses contiguous per ray) in buffers it reuses
//!   from frame to frame: warp, pointwise cost and window filter fused per
//!   grid row ([`cost::cost_rows_ray_major`], rows over the threads, the
//!   warped volumes never stored; each chunk's rays then scaled by their
//!   confidence, [`confidence::scale_rays`]), SGM as two half sweeps over the rows
//!   (left→right + the three downward paths, right→left + the three upward
//!   ones, [`sgm::aggregate_half_ray_major`], one per thread), and the
//!   regression of their sum per ray ([`regression::regress_rays`]).
//! * the stage functions below ([`CpuSweep::warp_all`], [`cost_volume`],
//!   [`scale_confidence`], [`aggregate_guided`], [`regress`], composed by
//!   [`CpuSweep::estimate_staged`]) keep the hypothesis-major tensors of
//!   the Vulkan kernels, stage by stage, for the parity tests.
//!
//! Both give the same bits (`tests/depth_cpu_fast.rs`); the census cost
//! has no fused kernel and always runs staged.

use super::masks::{check_frame, sweep_masks, CameraMask};
use super::tables::masked_lookup_tables;
use super::{DepthError, DepthMap, Frame, StageTimes, CAMERAS};
use crate::dataset::GreyImage;
use omnislam_core::camera::Rig;
use omnislam_core::sweep::{
    confidence, cost, normalize, regression, sgm, warp, SweepGeometry, SweepParams, VolumeDims,
    SGM_PATHS,
};
use rayon::prelude::*;
use std::sync::Mutex;
use std::time::Instant;

/// The CPU sweep for one rig: its tables, masks and parameters.
pub struct CpuSweep {
    geometry: SweepGeometry,
    params: SweepParams,
    /// Per camera: `N × H × W × 2` lookup table (pixels, NaN = unseen).
    luts: Vec<Vec<f32>>,
    /// Per camera: image size and field-of-view mask.
    masks: Vec<CameraMask>,
    /// Buffers of the fast path, kept from frame to frame (fresh pages are
    /// slow to fault in).
    buffers: Mutex<FrameBuffers>,
}

/// The fast path's per-frame buffers (empty until the first frame).
#[derive(Default)]
struct FrameBuffers {
    /// Normalised images, one per camera.
    norm: Vec<Vec<f32>>,
    /// Normalisation scratch, one per camera.
    norm_scratch: Vec<Vec<f32>>,
    /// Ray-major cost volume `H × W × N`.
    cost: Vec<f32>,
    /// Ray-major sums of the two SGM halves.
    down: Vec<f32>,
    up: Vec<f32>,
    /// Fused cost scratch, one per row chunk.
    cost_scratch: Vec<Vec<f32>>,
    /// SGM scratch, one per half.
    sgm_scratch: [Vec<f32>; 2],
    /// Edge guide `H × W` (edge-aware SGM only).
    guide: Vec<f32>,
}

/// Resizes `v` to `len` (contents unspecified; no reallocation when it fits).
fn fit(v: &mut Vec<f32>, len: usize) {
    if v.len() != len {
        v.clear();
        v.resize(len, 0.0);
    }
}

/// Normalises the four images (per camera mean/std over its mask, over the
/// whole image or a local window as `params` says), then blurs them
/// `params.prefilter` times.
pub fn normalize_frame(
    masks: &[CameraMask],
    frame: &Frame<'_>,
    params: &normalize::NormalizeParams,
) -> Result<Vec<Vec<f32>>, DepthError> {
    let (mut out, mut scratch) = (Vec::new(), Vec::new());
    normalize_into(masks, frame, params, &mut out, &mut scratch)?;
    Ok(out)
}

/// [`normalize_frame`] into `out`, reusing `out` and `scratch` (one buffer
/// per camera each, resized as needed).
fn normalize_into(
    masks: &[CameraMask],
    frame: &Frame<'_>,
    params: &normalize::NormalizeParams,
    out: &mut Vec<Vec<f32>>,
    scratch: &mut Vec<Vec<f32>>,
) -> Result<(), DepthError> {
    check_frame(masks, frame)?;
    out.resize_with(CAMERAS, Vec::new);
    scratch.resize_with(CAMERAS, Vec::new);
    frame
        .par_iter()
        .zip(masks.par_iter())
        .zip(out.par_iter_mut().zip(scratch.par_iter_mut()))
        .try_for_each(|((img, (w, h, mask)), (out, scratch))| {
            fit(out, w * h);
            let per_pixel = if params.local_radius == 0 {
                1
            } else {
                normalize::LOCAL_SCRATCH_PER_PIXEL
            };
            fit(scratch, per_pixel * w * h);
            if params.local_radius == 0 {
                let st = normalize::image_stats(img, mask)?;
                normalize::normalize_image(img, mask, &st, out)?;
            } else {
                normalize::local_normalize(
                    img,
                    mask,
                    params.local_radius,
                    params.local_min_std,
                    scratch,
                    out,
                )?;
            }
            if params.prefilter > 0 {
                normalize::binomial_blur(out, *w, *h, params.prefilter, &mut scratch[..w * h])?;
            }
            Ok::<(), DepthError>(())
        })
}

impl CpuSweep {
    /// Builds the tables and masks of `rig` for `geometry` (seconds at the
    /// full default size: done once per rig).
    pub fn new(
        rig: &Rig<CAMERAS>,
        geometry: SweepGeometry,
        params: SweepParams,
    ) -> Result<Self, DepthError> {
        Self::with_invalid_masks(rig, geometry, params, &[])
    }

    /// [`CpuSweep::new`] with the dataset's invalid masks (one per camera,
    /// `None` for none, or an empty slice): their pixels leave the
    /// normalisation and the lookup tables ([`super::masks`]).
    pub fn with_invalid_masks(
        rig: &Rig<CAMERAS>,
        geometry: SweepGeometry,
        params: SweepParams,
        invalid: &[Option<GreyImage>],
    ) -> Result<Self, DepthError> {
        geometry.dims().check()?;
        params.check()?;
        let (masks, masked) = sweep_masks(rig, invalid)?;
        let luts = masked_lookup_tables(rig, &geometry, &masks, masked)?;
        Ok(Self {
            geometry,
            params,
            luts,
            masks,
            buffers: Mutex::new(FrameBuffers::default()),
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

    /// The masks `(width, height, mask)` per camera: field of view less the
    /// invalid masks.
    pub fn masks(&self) -> &[CameraMask] {
        &self.masks
    }

    /// The parameters in use.
    pub fn params(&self) -> &SweepParams {
        &self.params
    }

    /// Replaces the parameters (tables stay valid).
    pub fn set_params(&mut self, params: SweepParams) -> Result<(), DepthError> {
        params.check()?;
        self.params = params;
        Ok(())
    }

    /// Estimates the inverse-depth index map of one frame set (the fast,
    /// ray-major composition; the same bits as [`Self::estimate_staged`]).
    pub fn estimate(&self, frame: &Frame<'_>) -> Result<(DepthMap, StageTimes), DepthError> {
        if self.params.cost.census_radius > 0 {
            return self.estimate_staged(frame);
        }
        let mut guard = self.buffers.lock().unwrap_or_else(|e| e.into_inner());
        let b = &mut *guard;
        let mut t = StageTimes::default();
        let t0 = Instant::now();
        normalize_into(
            &self.masks,
            frame,
            &self.params.normalize,
            &mut b.norm,
            &mut b.norm_scratch,
        )?;
        t.normalize = t0.elapsed().as_secs_f64();
        let dims = self.geometry.dims();
        let (w, h, n) = (dims.width, dims.height, dims.count);
        let rs = w * n;

        // Warp + cost, fused per row; rows in chunks over the threads.
        let t0 = Instant::now();
        let cams: Vec<cost::WarpSource<'_>> = b
            .norm
            .iter()
            .zip(&self.masks)
            .zip(&self.luts)
            .map(|((img, (iw, ih, _)), lut)| cost::WarpSource {
                image: img,
                width: *iw,
                height: *ih,
                lut,
            })
            .collect();
        let chunks = (2 * rayon::current_num_threads()).clamp(1, h);
        let rows_per = h.div_ceil(chunks);
        fit(&mut b.cost, dims.len());
        let need = cost::ray_cost_scratch_len(&dims, self.params.cost.radius, CAMERAS);
        b.cost_scratch.resize_with(h.div_ceil(rows_per), Vec::new);
        b.cost
            .par_chunks_mut(rows_per * rs)
            .zip(b.cost_scratch.par_iter_mut())
            .enumerate()
            .try_for_each(|(i, (out, scratch))| {
                fit(scratch, need);
                cost::cost_rows_ray_major(
                    &cams,
                    &dims,
                    &self.params.cost,
                    i * rows_per,
                    scratch,
                    out,
                )?;
                confidence::scale_rays(out, n, &self.params.confidence)
            })?;
        // The split of the time between warp, cost and confidence scaling
        // is not measured (one pass per row chunk): all of it is reported
        // as cost.
        t.warp = 0.0;
        t.cost = t0.elapsed().as_secs_f64();

        let t0 = Instant::now();
        let guide = if self.params.sgm.edge_alpha > 0.0 {
            fit(&mut b.guide, dims.slice_len());
            let cost = &b.cost;
            b.guide
                .par_chunks_mut(w)
                .enumerate()
                .for_each(|(y, g)| guide_row(cost, &cams, &dims, y, g));
            Some(b.guide.as_slice())
        } else {
            None
        };
        fit(&mut b.down, dims.len());
        fit(&mut b.up, dims.len());
        let need = sgm::half_ray_major_scratch_len(&dims);
        let [s0, s1] = &mut b.sgm_scratch;
        fit(s0, need);
        fit(s1, need);
        let (cost, p) = (&b.cost, &self.params.sgm);
        let (down, up) = (&mut b.down, &mut b.up);
        let (r0, r1) = rayon::join(
            || sgm::aggregate_half_ray_major(cost, guide, &dims, p, sgm::SgmHalf::Down, s0, down),
            || sgm::aggregate_half_ray_major(cost, guide, &dims, p, sgm::SgmHalf::Up, s1, up),
        );
        r0?;
        r1?;
        t.sgm = t0.elapsed().as_secs_f64();

        let t0 = Instant::now();
        let mut index = vec![0f32; dims.slice_len()];
        let mut confidence = vec![0f32; dims.slice_len()];
        let params = &self.params.regression;
        index
            .par_chunks_mut(w)
            .zip(confidence.par_chunks_mut(w))
            .zip(b.down.par_chunks(rs).zip(b.up.par_chunks(rs)))
            .try_for_each_init(
                || vec![0f32; 2 * n],
                |scratch, ((i, c), (d, u))| {
                    regression::regress_rays(&[d, u], n, params, scratch, i, c)
                },
            )?;
        t.regression = t0.elapsed().as_secs_f64();
        Ok((
            DepthMap {
                width: w,
                height: h,
                index,
                confidence,
            },
            t,
        ))
    }

    /// The same estimate composed of the hypothesis-major stage functions
    /// (the Vulkan kernels' tensors; fresh buffers every call).
    pub fn estimate_staged(&self, frame: &Frame<'_>) -> Result<(DepthMap, StageTimes), DepthError> {
        let mut t = StageTimes::default();
        let t0 = Instant::now();
        let norm = normalize_frame(&self.masks, frame, &self.params.normalize)?;
        t.normalize = t0.elapsed().as_secs_f64();
        let dims = self.geometry.dims();

        let t0 = Instant::now();
        let warped = self.warp_all(&norm)?;
        t.warp = t0.elapsed().as_secs_f64();

        let t0 = Instant::now();
        let mut cost = cost_volume(&warped, &dims, &self.params.cost)?;
        scale_confidence(&mut cost, &dims, &self.params.confidence)?;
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

/// Scales each ray of the hypothesis-major cost volume by its confidence
/// factor ([`confidence::factors_row`], rows in parallel; nothing when
/// `params.enabled` is false): the same values as the fast path's
/// [`confidence::scale_rays`].
pub fn scale_confidence(
    cost: &mut [f32],
    dims: &VolumeDims,
    params: &confidence::ConfidenceParams,
) -> Result<(), DepthError> {
    params.check()?;
    if !params.enabled {
        return Ok(());
    }
    let mut factors = vec![0f32; dims.slice_len()];
    {
        let cost = &*cost;
        factors
            .par_chunks_mut(dims.width)
            .enumerate()
            .try_for_each(|(y, f)| confidence::factors_row(cost, dims, params, y, f))?;
    }
    cost.par_chunks_mut(dims.slice_len())
        .for_each(|s| s.iter_mut().zip(&factors).for_each(|(c, f)| *c *= f));
    Ok(())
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

/// Row `y` of the edge guide ([`sgm::edge_guide`]) from the ray-major cost:
/// the arg-min hypothesis of each ray (lowest index among equal minima) and
/// the mean of the cameras' samples there, warped on the spot (the same
/// values and order of sums as the guide from the warped volumes).
fn guide_row(
    cost: &[f32],
    cams: &[cost::WarpSource<'_>],
    dims: &VolumeDims,
    y: usize,
    out: &mut [f32],
) {
    let (w, n) = (dims.width, dims.count);
    for (x, o) in out.iter_mut().enumerate() {
        let c = &cost[(y * w + x) * n..(y * w + x + 1) * n];
        let (mut best, mut arg) = (f32::INFINITY, 0usize);
        for (d, &v) in c.iter().enumerate() {
            if v < best {
                best = v;
                arg = d;
            }
        }
        let e = dims.index(arg, y, x);
        let (mut sum, mut k) = (0f32, 0u32);
        for cam in cams {
            let v = warp::sample_bilinear(
                cam.image,
                cam.width,
                cam.height,
                cam.lut[2 * e],
                cam.lut[2 * e + 1],
            );
            if !v.is_nan() {
                sum += v;
                k += 1;
            }
        }
        *o = if k == 0 { 0.0 } else { sum / k as f32 };
    }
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
        let mut scratch = vec![0f32; dims.count * sgm::SGM_LINE_BATCH];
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
