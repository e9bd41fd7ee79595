//! The spherical sweep on the GPU: the same stages as `core::sweep`, with
//! every tensor kept in device buffers between stages.
//!
//! Buffers (layouts as in `core::sweep`, hypothesis-major):
//! * lookup tables: per camera, in chunks of `chunk` hypotheses
//!   (`chunk × H × W × 2` floats each, to stay within `maxStorageBufferRange`);
//! * images and masks: per camera, bytes packed four per word;
//! * normalised images: per camera, `w × h` floats; the local
//!   normalisation's planes and their temporary: `3 × w × h` each (largest camera);
//! * warped: `cameras × chunk × H × W` (one chunk at a time);
//! * cost and the filter's temporary, aggregated volume: `N × H × W`;
//! * SGM scratch: `(N + 1) × max(W, H)` (`L_r` and its minimum per line); index and confidence: `H × W`.

use crate::buffer::Buffer;
use crate::commands::Commands;
use crate::context::Context;
use crate::error::VkError;
use crate::kernel::Kernel;
use crate::shaders;
use ash::vk;
use omnislam_core::camera::{Camera, CameraModel, Rig};
use omnislam_core::sweep::normalize::MIN_STD;
use omnislam_core::sweep::{
    EquirectGrid, InverseDepthHypotheses, SgmPath, SweepParams, VolumeDims, SGM_PATHS,
};
use std::time::Instant;

/// Loop iterations one SGM invocation may run per dispatch (lavapipe's
/// loop limiter stops at 65535).
const SGM_LOOP_BUDGET: usize = 32_768;

/// Most cameras the pair-cost kernel handles.
pub const MAX_CAMERAS: usize = 8;

/// Seconds spent in each stage of one frame on the GPU (submission and wait
/// included; the read-back of the maps is counted in `regression`).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct GpuStageTimes {
    /// Upload of the images, statistics and normalisation.
    pub normalize: f64,
    /// Warp of all cameras, all hypothesis chunks.
    pub warp: f64,
    /// Pointwise cost and the window filter.
    pub cost: f64,
    /// SGM over all paths.
    pub sgm: f64,
    /// Regression and read-back of index and confidence.
    pub regression: f64,
}

struct Kernels {
    lookup: Kernel,
    stats: Kernel,
    normalize: Kernel,
    local_premul: Kernel,
    local_normalize: Kernel,
    warp: Kernel,
    pair_cost: Kernel,
    box_x: Kernel,
    box_y: Kernel,
    sgm: Kernel,
    regress: Kernel,
}

impl Kernels {
    fn new(ctx: &Context) -> Result<Self, VkError> {
        let d = ctx.device();
        Ok(Self {
            lookup: Kernel::new(d, "lookup_ocam", shaders::LOOKUP_OCAM, 2, 9, 64)?,
            stats: Kernel::new(d, "image_stats", shaders::IMAGE_STATS, 3, 3, 256)?,
            normalize: Kernel::new(d, "normalize", shaders::NORMALIZE, 4, 2, 64)?,
            local_premul: Kernel::new(d, "local_premul", shaders::LOCAL_PREMUL, 3, 1, 64)?,
            local_normalize: Kernel::new(d, "local_normalize", shaders::LOCAL_NORMALIZE, 4, 2, 64)?,
            warp: Kernel::new(d, "warp", shaders::WARP, 3, 4, 64)?,
            pair_cost: Kernel::new(d, "pair_cost", shaders::PAIR_COST, 2, 5, 64)?,
            box_x: Kernel::new(d, "box_x", shaders::BOX_X, 2, 3, 64)?,
            box_y: Kernel::new(d, "box_y", shaders::BOX_Y, 2, 4, 64)?,
            sgm: Kernel::new(d, "sgm_path", shaders::SGM_PATH, 3, 11, 32)?,
            regress: Kernel::new(d, "regress", shaders::REGRESS, 3, 4, 64)?,
        })
    }
}

/// The GPU sweep for one volume shape and one set of camera image sizes.
pub struct GpuSweep {
    // Buffers and kernels before the command recorder and the context:
    // fields drop in order, all before the device.
    luts: Vec<Vec<Buffer>>,
    images: Vec<Buffer>,
    masks: Vec<Buffer>,
    norm: Vec<Buffer>,
    stats: Buffer,
    planes: Buffer,
    planes_tmp: Buffer,
    warped: Buffer,
    cost: Buffer,
    tmp: Buffer,
    agg: Buffer,
    scratch: Buffer,
    index: Buffer,
    conf: Buffer,
    kernels: Kernels,
    cmds: Commands,
    ctx: Context,
    dims: VolumeDims,
    params: SweepParams,
    sizes: Vec<(usize, usize)>,
    chunk: usize,
}

fn f(v: f32) -> u32 {
    v.to_bits()
}

impl GpuSweep {
    /// Allocates the kernels and buffers for a `dims` sweep over cameras of
    /// image sizes `sizes` (`(width, height)`, 2…8 cameras).
    pub fn new(
        ctx: &Context,
        dims: VolumeDims,
        sizes: &[(usize, usize)],
        params: SweepParams,
    ) -> Result<Self, VkError> {
        dims.check()
            .map_err(|e| VkError::BadInput(format!("volume shape: {e}")))?;
        if !(2..=MAX_CAMERAS).contains(&sizes.len()) {
            return Err(VkError::BadInput(format!(
                "{} cameras (2…{MAX_CAMERAS} supported)",
                sizes.len()
            )));
        }
        for p in [params.cost.check(), params.sgm.check()] {
            p.map_err(|e| VkError::BadInput(e.to_string()))?;
        }
        let d = ctx.device();
        let hw = dims.slice_len();
        let cams = sizes.len();
        let range_words = d.limits().max_storage_buffer_range as usize / 4;
        let chunk = (range_words / (cams.max(2) * hw)).min(dims.count);
        if chunk == 0 || dims.len() > range_words {
            return Err(VkError::Unsupported(format!(
                "a {}x{}x{} volume exceeds the device's buffer range",
                dims.width, dims.height, dims.count
            )));
        }
        let chunks = dims.count.div_ceil(chunk);
        let mut luts = Vec::with_capacity(cams);
        for _ in 0..cams {
            let mut per = Vec::with_capacity(chunks);
            for c in 0..chunks {
                let n = chunk.min(dims.count - c * chunk);
                per.push(Buffer::new(d, 2 * n * hw)?);
            }
            luts.push(per);
        }
        let max_pixels = sizes.iter().map(|&(w, h)| w * h).max().unwrap_or(1);
        let mut images = Vec::new();
        let mut masks = Vec::new();
        let mut norm = Vec::new();
        for &(w, h) in sizes {
            images.push(Buffer::new(d, (w * h).div_ceil(4))?);
            masks.push(Buffer::new(d, (w * h).div_ceil(4))?);
            norm.push(Buffer::new(d, w * h)?);
        }
        Ok(Self {
            luts,
            images,
            masks,
            norm,
            stats: Buffer::new(d, 4 * cams)?,
            planes: Buffer::new(d, 3 * max_pixels)?,
            planes_tmp: Buffer::new(d, 3 * max_pixels)?,
            warped: Buffer::new(d, cams * chunk * hw)?,
            cost: Buffer::new(d, dims.len())?,
            tmp: Buffer::new(d, dims.len())?,
            agg: Buffer::new(d, dims.len())?,
            scratch: Buffer::new(d, (dims.count + 1) * dims.width.max(dims.height))?,
            index: Buffer::new(d, hw)?,
            conf: Buffer::new(d, hw)?,
            kernels: Kernels::new(ctx)?,
            cmds: Commands::new(d)?,
            ctx: ctx.clone(),
            dims,
            params,
            sizes: sizes.to_vec(),
            chunk,
        })
    }

    /// The device's name.
    pub fn device_name(&self) -> &str {
        self.ctx.name()
    }

    /// Hypotheses per lookup/warp chunk.
    pub fn chunk(&self) -> usize {
        self.chunk
    }

    /// The volume shape.
    pub fn dims(&self) -> VolumeDims {
        self.dims
    }

    /// Replaces the parameters.
    pub fn set_params(&mut self, params: SweepParams) -> Result<(), VkError> {
        for p in [params.cost.check(), params.sgm.check()] {
            p.map_err(|e| VkError::BadInput(e.to_string()))?;
        }
        self.params = params;
        Ok(())
    }

    fn chunks(&self) -> impl Iterator<Item = (usize, usize)> + '_ {
        (0..self.dims.count.div_ceil(self.chunk)).map(|c| {
            let n0 = c * self.chunk;
            (n0, self.chunk.min(self.dims.count - n0))
        })
    }

    /// Uploads CPU lookup tables (one `N × H × W × 2` table per camera).
    pub fn upload_luts(&mut self, luts: &[&[f32]]) -> Result<(), VkError> {
        let hw = self.dims.slice_len();
        if luts.len() != self.sizes.len() {
            return Err(VkError::BadInput(format!(
                "{} lookup tables for {} cameras",
                luts.len(),
                self.sizes.len()
            )));
        }
        let chunks: Vec<(usize, usize)> = self.chunks().collect();
        for (k, lut) in luts.iter().enumerate() {
            if lut.len() != 2 * self.dims.len() {
                return Err(VkError::BadInput(format!(
                    "lookup table {k} has {} floats, {} expected",
                    lut.len(),
                    2 * self.dims.len()
                )));
            }
            for (c, &(n0, n)) in chunks.iter().enumerate() {
                self.luts[k][c].write_f32(0, &lut[2 * n0 * hw..2 * (n0 + n) * hw])?;
            }
        }
        Ok(())
    }

    /// Computes the lookup tables on the GPU (OCam cameras only; other
    /// models: compute them with `core::sweep::lookup` and
    /// [`Self::upload_luts`]).
    pub fn compute_luts<const N: usize>(
        &mut self,
        rig: &Rig<N>,
        grid: &EquirectGrid,
        hyps: &InverseDepthHypotheses,
    ) -> Result<(), VkError> {
        if N != self.sizes.len()
            || grid.width != self.dims.width
            || grid.height != self.dims.height
            || hyps.count != self.dims.count
        {
            return Err(VkError::BadInput(
                "rig or grid does not match the sweep".into(),
            ));
        }
        let d = self.ctx.device().clone();
        let chunks: Vec<(usize, usize)> = self.chunks().collect();
        let mut params = Vec::new();
        for k in 0..N {
            let (Some(Camera::Ocam(cam)), Some(pose)) = (rig.camera(k), rig.T_rig_cam(k)) else {
                return Err(VkError::Unsupported(format!(
                    "camera {k}: the GPU lookup kernel handles OCam cameras only"
                )));
            };
            let (poly, inv) = (cam.poly(), cam.inv_poly());
            if poly.len() > 24 || inv.len() > 24 {
                return Err(VkError::Unsupported(
                    "OCam polynomials beyond 24 terms".into(),
                ));
            }
            let r = pose.inverse();
            let m = r.matrix();
            let tc = r.transform_vector(&pose.translation);
            let mut p = vec![0f32; 68];
            for i in 0..3 {
                for j in 0..3 {
                    p[3 * i + j] = m[(i, j)] as f32;
                }
            }
            p[9] = tc.x as f32;
            p[10] = tc.y as f32;
            p[11] = tc.z as f32;
            p[12] = cam.center()[0] as f32;
            p[13] = cam.center()[1] as f32;
            let a = cam.affine();
            p[14] = a[0] as f32;
            p[15] = a[1] as f32;
            p[16] = a[2] as f32;
            let s = cam.image_size();
            p[17] = s.width as f32;
            p[18] = s.height as f32;
            p[19] = (0.5 * cam.max_fov()) as f32;
            for (i, &c) in poly.iter().enumerate() {
                p[20 + i] = c as f32;
            }
            for (i, &c) in inv.iter().enumerate() {
                p[44 + i] = c as f32;
            }
            let mut b = Buffer::new(&d, 68)?;
            b.write_f32(0, &p)?;
            params.push((b, poly.len() as u32, inv.len() as u32));
        }
        for (k, (pbuf, np, ni)) in params.iter().enumerate() {
            for (c, &(n0, n)) in chunks.iter().enumerate() {
                let push = [
                    grid.width as u32,
                    grid.height as u32,
                    n0 as u32,
                    n as u32,
                    f(hyps.inv_min as f32),
                    f(hyps.step() as f32),
                    f(grid.max_latitude as f32),
                    *np,
                    *ni,
                ];
                let entries = (n * self.dims.slice_len()) as u64;
                self.cmds.dispatch(
                    &self.kernels.lookup,
                    &[pbuf, &self.luts[k][c]],
                    &push,
                    entries,
                )?;
            }
        }
        self.cmds.submit()
    }

    /// Reads camera `k`'s lookup table back (`N × H × W × 2` floats).
    pub fn read_lut(&self, k: usize) -> Result<Vec<f32>, VkError> {
        let per = self
            .luts
            .get(k)
            .ok_or_else(|| VkError::BadInput(format!("no camera {k}")))?;
        let mut out = Vec::with_capacity(2 * self.dims.len());
        for b in per {
            out.extend(b.read_f32(0, b.words())?);
        }
        Ok(out)
    }

    /// Uploads the cameras' valid masks (`w·h` bytes each, non-zero = valid).
    pub fn upload_masks(&mut self, masks: &[&[u8]]) -> Result<(), VkError> {
        self.check_images(masks, "mask")?;
        for (b, m) in self.masks.iter_mut().zip(masks) {
            b.write_bytes(m)?;
        }
        Ok(())
    }

    fn check_images(&self, images: &[&[u8]], what: &str) -> Result<(), VkError> {
        if images.len() != self.sizes.len() {
            return Err(VkError::BadInput(format!(
                "{} {what}s for {} cameras",
                images.len(),
                self.sizes.len()
            )));
        }
        for (k, (img, &(w, h))) in images.iter().zip(&self.sizes).enumerate() {
            if img.len() != w * h {
                return Err(VkError::BadInput(format!(
                    "camera {k}: {what} has {} bytes, {w}x{h} expected",
                    img.len()
                )));
            }
        }
        Ok(())
    }

    /// Stage 1: uploads the grey images (packed `w·h` bytes each) and normalises them.
    pub fn normalize(&mut self, images: &[&[u8]]) -> Result<(), VkError> {
        self.check_images(images, "image")?;
        for (b, img) in self.images.iter_mut().zip(images) {
            b.write_bytes(img)?;
        }
        let r = self.params.normalize.local_radius;
        for k in 0..self.sizes.len() {
            let pixels = (self.sizes[k].0 * self.sizes[k].1) as u32;
            if r > 0 {
                self.local_normalize(k, r)?;
                continue;
            }
            self.cmds.dispatch(
                &self.kernels.stats,
                &[&self.images[k], &self.masks[k], &self.stats],
                &[pixels, k as u32, f(MIN_STD)],
                256,
            )?;
            self.cmds.dispatch(
                &self.kernels.normalize,
                &[&self.images[k], &self.masks[k], &self.stats, &self.norm[k]],
                &[pixels, k as u32],
                u64::from(pixels),
            )?;
        }
        self.cmds.submit()
    }

    /// Records the local normalisation of camera `k` (window radius `r`):
    /// planes m·I, m·I², m; their box means (the cost's box kernels); the
    /// normalised image.
    fn local_normalize(&mut self, k: usize, r: usize) -> Result<(), VkError> {
        let (w, h) = self.sizes[k];
        if 2 * r + 1 > w {
            return Err(VkError::BadInput(
                "normalisation window wider than the image".into(),
            ));
        }
        let pixels = (w * h) as u32;
        let total = 3 * pixels;
        self.cmds.dispatch(
            &self.kernels.local_premul,
            &[&self.images[k], &self.masks[k], &self.planes],
            &[pixels],
            u64::from(pixels),
        )?;
        self.cmds.dispatch(
            &self.kernels.box_x,
            &[&self.planes, &self.planes_tmp],
            &[w as u32, total, r as u32],
            u64::from(total),
        )?;
        self.cmds.dispatch(
            &self.kernels.box_y,
            &[&self.planes_tmp, &self.planes],
            &[w as u32, h as u32, total, r as u32],
            u64::from(total),
        )?;
        self.cmds.dispatch(
            &self.kernels.local_normalize,
            &[&self.images[k], &self.masks[k], &self.planes, &self.norm[k]],
            &[pixels, f(self.params.normalize.local_min_std)],
            u64::from(pixels),
        )
    }

    /// Camera `k`'s normalised image.
    pub fn read_normalized(&self, k: usize) -> Result<Vec<f32>, VkError> {
        let b = self
            .norm
            .get(k)
            .ok_or_else(|| VkError::BadInput(format!("no camera {k}")))?;
        b.read_f32(0, b.words())
    }

    /// The per-camera `(mean, std)` of the last [`Self::normalize`].
    pub fn read_stats(&self) -> Result<Vec<(f32, f32)>, VkError> {
        let s = self.stats.read_f32(0, 4 * self.sizes.len())?;
        Ok(s.chunks(4).map(|c| (c[0], c[1])).collect())
    }

    /// Stage 2 for chunk `c`: warps every camera onto its hypotheses into the
    /// warped buffer (`cameras × n × H × W`). Returns `(n0, n)`.
    pub fn warp_chunk(&mut self, c: usize) -> Result<(usize, usize), VkError> {
        let (n0, n) = self
            .chunks()
            .nth(c)
            .ok_or_else(|| VkError::BadInput(format!("no chunk {c}")))?;
        let entries = n * self.dims.slice_len();
        for k in 0..self.sizes.len() {
            let (w, h) = self.sizes[k];
            self.cmds.dispatch(
                &self.kernels.warp,
                &[&self.norm[k], &self.luts[k][c], &self.warped],
                &[w as u32, h as u32, entries as u32, (k * entries) as u32],
                entries as u64,
            )?;
        }
        self.cmds.submit()?;
        Ok((n0, n))
    }

    /// The warped buffer after [`Self::warp_chunk`]: `cameras × n × H × W`.
    pub fn read_warped(&self, n: usize) -> Result<Vec<f32>, VkError> {
        self.warped
            .read_f32(0, self.sizes.len() * n * self.dims.slice_len())
    }

    /// Stage 3a for chunk `c` (after its warp): pointwise cost into the cost volume.
    pub fn cost_chunk(&mut self, c: usize) -> Result<(), VkError> {
        let (n0, n) = self
            .chunks()
            .nth(c)
            .ok_or_else(|| VkError::BadInput(format!("no chunk {c}")))?;
        let entries = n * self.dims.slice_len();
        let p = self.params.cost;
        self.cmds.dispatch(
            &self.kernels.pair_cost,
            &[&self.warped, &self.cost],
            &[
                entries as u32,
                self.sizes.len() as u32,
                f(p.truncation),
                f(p.invalid_cost),
                (n0 * self.dims.slice_len()) as u32,
            ],
            entries as u64,
        )?;
        self.cmds.submit()
    }

    /// Stage 3b: the window mean of the cost volume (horizontal then vertical).
    pub fn filter_cost(&mut self) -> Result<(), VkError> {
        let r = self.params.cost.radius;
        if r == 0 {
            return Ok(());
        }
        if 2 * r + 1 > self.dims.width {
            return Err(VkError::BadInput("cost window wider than the grid".into()));
        }
        let total = self.dims.len() as u32;
        let (w, h) = (self.dims.width as u32, self.dims.height as u32);
        self.cmds.dispatch(
            &self.kernels.box_x,
            &[&self.cost, &self.tmp],
            &[w, total, r as u32],
            u64::from(total),
        )?;
        self.cmds.dispatch(
            &self.kernels.box_y,
            &[&self.tmp, &self.cost],
            &[w, h, total, r as u32],
            u64::from(total),
        )?;
        self.cmds.submit()
    }

    /// Replaces the cost volume (`N × H × W`), e.g. to test SGM alone.
    pub fn upload_cost(&mut self, cost: &[f32]) -> Result<(), VkError> {
        if cost.len() != self.dims.len() {
            return Err(VkError::BadInput("cost volume size".into()));
        }
        self.cost.write_f32(0, cost)
    }

    /// The cost volume.
    pub fn read_cost(&self) -> Result<Vec<f32>, VkError> {
        self.cost.read_f32(0, self.dims.len())
    }

    /// Stage 4: 8-path SGM of the cost volume into the aggregated volume.
    pub fn aggregate(&mut self) -> Result<(), VkError> {
        self.aggregate_paths(&SGM_PATHS)
    }

    /// SGM of the cost volume along `paths` only, their sum into the
    /// aggregated volume (for tests of single paths).
    pub fn aggregate_paths(&mut self, paths: &[SgmPath]) -> Result<(), VkError> {
        let p = self.params.sgm;
        self.cmds.fill_zero(&self.agg)?;
        // Steps per dispatch: lavapipe ends a loop after 65535 iterations
        // of one invocation, and a step costs `count + 1` of them.
        let per = (SGM_LOOP_BUDGET / (self.dims.count + 1)).max(1);
        for &path in paths {
            let lines = path.lines(&self.dims) as u32;
            let steps = path.steps(&self.dims, p.warmup);
            for first in (0..steps).step_by(per) {
                self.cmds.dispatch(
                    &self.kernels.sgm,
                    &[&self.cost, &self.agg, &self.scratch],
                    &[
                        self.dims.width as u32,
                        self.dims.height as u32,
                        self.dims.count as u32,
                        path.dx as u32,
                        path.dy as u32,
                        p.warmup as u32,
                        f(p.p1),
                        f(p.p2),
                        lines,
                        first as u32,
                        (first + per).min(steps) as u32,
                    ],
                    u64::from(lines),
                )?;
            }
            // Dispatches share the scratch lines: each is followed by a
            // barrier (recorded by `dispatch`).
        }
        self.cmds.submit()
    }

    /// Replaces the aggregated volume, e.g. to test the regression alone.
    pub fn upload_aggregated(&mut self, agg: &[f32]) -> Result<(), VkError> {
        if agg.len() != self.dims.len() {
            return Err(VkError::BadInput("aggregated volume size".into()));
        }
        self.agg.write_f32(0, agg)
    }

    /// The aggregated volume.
    pub fn read_aggregated(&self) -> Result<Vec<f32>, VkError> {
        self.agg.read_f32(0, self.dims.len())
    }

    /// Stage 5: regression; returns `(index, confidence)` (`H × W` each).
    /// NaN in the aggregated cost is an error.
    pub fn regress(&mut self) -> Result<(Vec<f32>, Vec<f32>), VkError> {
        let t = self.params.regression.temperature;
        if !(t > 0.0 && t.is_finite()) {
            return Err(VkError::BadInput("temperature".into()));
        }
        let rays = self.dims.slice_len() as u32;
        self.cmds.dispatch(
            &self.kernels.regress,
            &[&self.agg, &self.index, &self.conf],
            &[
                rays,
                self.dims.count as u32,
                f(1.0 / t),
                f((self.dims.count as f32).ln()),
            ],
            u64::from(rays),
        )?;
        self.cmds.submit()?;
        let index = self.index.read_f32(0, rays as usize)?;
        if index.iter().any(|v| !v.is_finite()) {
            return Err(VkError::BadInput(
                "the aggregated cost holds NaN or infinity".into(),
            ));
        }
        Ok((index, self.conf.read_f32(0, rays as usize)?))
    }

    /// The whole frame: normalise, warp + cost per chunk, filter, SGM,
    /// regression. Returns `(index, confidence, times)`.
    pub fn run(
        &mut self,
        images: &[&[u8]],
    ) -> Result<(Vec<f32>, Vec<f32>, GpuStageTimes), VkError> {
        let mut t = GpuStageTimes::default();
        let t0 = Instant::now();
        self.normalize(images)?;
        t.normalize = t0.elapsed().as_secs_f64();
        let chunks = self.dims.count.div_ceil(self.chunk);
        for c in 0..chunks {
            let t0 = Instant::now();
            self.warp_chunk(c)?;
            t.warp += t0.elapsed().as_secs_f64();
            let t0 = Instant::now();
            self.cost_chunk(c)?;
            t.cost += t0.elapsed().as_secs_f64();
        }
        let t0 = Instant::now();
        self.filter_cost()?;
        t.cost += t0.elapsed().as_secs_f64();
        let t0 = Instant::now();
        self.aggregate()?;
        t.sgm = t0.elapsed().as_secs_f64();
        let t0 = Instant::now();
        let (index, conf) = self.regress()?;
        t.regression = t0.elapsed().as_secs_f64();
        Ok((index, conf, t))
    }
}

// Keep `vk` in use for the docs of buffer limits.
const _: vk::DeviceSize = vk::WHOLE_SIZE;
