//! The spherical sweep on the GPU: the same stages as `core::sweep`, with
//! every tensor kept in device buffers between stages.
//!
//! The GPU keeps its volumes **ray-major**, `[ray][hypothesis]` with
//! `ray = y·W + x` and the hypotheses padded to a multiple of 32
//! (`n4 = 32·⌈N/32⌉ ≤ 256`; padding entries hold +inf cost): every kernel
//! then reads and writes a ray's hypotheses as `vec4`s, which on lavapipe
//! (whose storage-buffer accesses are per-lane loops) costs a quarter of
//! scalar accesses, and SGM keeps a line's `L_r` in the registers of one
//! 8-lane subgroup (`n4/32` vec4 per lane). The host-side
//! accessors ([`GpuSweep::read_cost`], [`GpuSweep::upload_cost`], …) convert
//! from and to `core::sweep`'s hypothesis-major layout.
//!
//! Buffers:
//! * lookup tables: per camera, in chunks of rays (`rays × n4 × 2` floats
//!   each, to stay within `maxStorageBufferRange`);
//! * images and masks: per camera, bytes packed four per word;
//! * normalised images: per camera, `w × h` floats, and their bilinear taps
//!   (`(w+1) × (h+1)` vec4, `pack_taps.comp`); the local normalisation's
//!   planes (interleaved vec4 m·I, m·I², m, I, written by the host), per
//!   camera, and one temporary (`4 × w × h`, largest camera; also the blur's
//!   scratch image);
//! * cost and the filter's temporary, aggregated volume: `H × W × n4`;
//! * index and confidence: `H × W`.
//!
//! Warp and pointwise cost are one kernel (`warp_cost.comp`): the warped
//! values never reach memory. After the window filter, `confidence.comp`
//! scales each ray of the cost in place (`core::sweep::confidence`).

use crate::buffer::Buffer;
use crate::commands::Commands;
use crate::context::Context;
use crate::error::VkError;
use crate::kernel::{scalar_texel_bit, Kernel};
use crate::shaders;
use omnislam_core::camera::{Camera, CameraModel, Rig};
use omnislam_core::sweep::normalize::{self, MIN_STD};
use omnislam_core::sweep::{
    EquirectGrid, InverseDepthHypotheses, SgmPath, SweepParams, VolumeDims, SGM_PATHS,
};
use std::time::Instant;

/// Lanes of the SGM kernel's subgroup: one line per 8-invocation workgroup.
const SGM_SUBGROUP_LANES: usize = 8;

/// Most vec4 of hypotheses one SGM lane keeps (`sgm_path.comp`): at most
/// `4 · 8 · 8 = 256` hypotheses.
const SGM_MAX_K: usize = 8;

/// Push-constant words of `sgm_path.comp`.
const SGM_PUSH: u32 = 12;

/// Most cameras the warp-and-cost kernel handles.
pub const MAX_CAMERAS: usize = 8;

/// Seconds spent in each stage of one frame on the GPU (submission and wait
/// included).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct GpuStageTimes {
    /// Upload of the images, normalisation and packing of the bilinear taps.
    pub normalize: f64,
    /// Warp of all cameras and the pointwise cost: one fused kernel.
    pub warp: f64,
    /// The cost's window filter and the per-ray confidence scaling.
    pub cost: f64,
    /// SGM over all paths (and its edge guide, when edge-aware), with the
    /// soft-argmin regression fused into the last path.
    pub sgm: f64,
    /// The read-back of index and confidence (the regression itself runs
    /// inside the last SGM path).
    pub regression: f64,
}

struct Kernels {
    lookup: Kernel,
    stats: Kernel,
    normalize: Kernel,
    nbox_x: Kernel,
    nbox_y: Kernel,
    pack_taps: Kernel,
    warp_cost: Kernel,
    vbox_x: Kernel,
    vbox_y: Kernel,
    confidence: Kernel,
    /// SGM's first path (stores `L_r`), the others (add theirs), and the
    /// last path with the regression fused in (`sgm_path.comp`'s `MODE`).
    sgm_first: Kernel,
    sgm: Kernel,
    sgm_last: Kernel,
    edge_guide: Kernel,
    regress: Kernel,
    blur: Kernel,
}

impl Kernels {
    /// Kernels for `nc` vec4 of hypotheses per ray, `cams` cameras and the
    /// window radii of `params` (specialization constants: the sliding box
    /// filters keep their windows in registers).
    fn new(ctx: &Context, nc: u32, cams: u32, params: &SweepParams) -> Result<Self, VkError> {
        let rc = params.cost.radius as u32;
        let rn = params.normalize.local_radius as u32;
        let d = ctx.device();
        // `t`: bindings read as texel buffers (bit i = binding i).
        let sp = |name, spv, b, w, l, spec: &[u32], t| {
            Kernel::specialized(d, name, spv, b, w, l, spec, t)
        };
        let bindings = 1 + 2 * MAX_CAMERAS as u32;
        let k = nc / SGM_SUBGROUP_LANES as u32;
        let sgm = |name, mode: u32| {
            let l = SGM_SUBGROUP_LANES as u32;
            sp(name, shaders::SGM_PATH, 6, SGM_PUSH, l, &[k, mode], 0b0101)
        };
        Ok(Self {
            lookup: Kernel::new(d, "lookup_ocam", shaders::LOOKUP_OCAM, 2, 11, 64)?,
            stats: Kernel::new(d, "image_stats", shaders::IMAGE_STATS, 3, 3, 256)?,
            normalize: Kernel::new(d, "normalize", shaders::NORMALIZE, 4, 2, 64)?,
            nbox_x: sp("nbox_x", shaders::VBOX_X, 2, 2, 64, &[1, rn], 1)?,
            // The vertical pass writes the normalised image (NORMALIZE = 1).
            nbox_y: sp("nbox_y", shaders::VBOX_Y, 4, 3, 64, &[1, rn, 1], 0b101)?,
            pack_taps: sp(
                "pack_taps",
                shaders::PACK_TAPS,
                2,
                2,
                64,
                &[],
                scalar_texel_bit(0),
            )?,
            warp_cost: sp(
                "warp_cost",
                shaders::WARP_COST,
                bindings,
                21,
                64,
                &[nc, cams],
                ((1 << bindings) - 1) & !1,
            )?,
            vbox_x: sp("vbox_x", shaders::VBOX_X, 2, 2, 64, &[nc, rc], 1)?,
            vbox_y: sp("vbox_y", shaders::VBOX_Y, 4, 3, 64, &[nc, rc, 0], 0b101)?,
            // Reads the cost through a texel view, writes it back through
            // a storage view.
            confidence: sp("confidence", shaders::CONFIDENCE, 2, 7, 64, &[nc], 1)?,
            sgm_first: sgm("sgm_path_first", 1)?,
            sgm: sgm("sgm_path", 0)?,
            sgm_last: sgm("sgm_path_regress", 2)?,
            edge_guide: sp(
                "edge_guide",
                shaders::EDGE_GUIDE,
                bindings + 1,
                19,
                64,
                &[nc, cams],
                ((1 << (bindings + 1)) - 1) & !1,
            )?,
            regress: sp("regress", shaders::REGRESS, 3, 5, 64, &[nc], 1)?,
            blur: sp(
                "blur121",
                shaders::BLUR121,
                2,
                2,
                64,
                &[],
                scalar_texel_bit(0),
            )?,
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
    /// The masks as uploaded (the host writes the normalisation's planes).
    host_masks: Vec<Vec<u8>>,
    norm: Vec<Buffer>,
    taps: Vec<Buffer>,
    dummy: Buffer,
    stats: Buffer,
    planes: Vec<Buffer>,
    planes_tmp: Buffer,
    cost: Buffer,
    tmp: Buffer,
    agg: Buffer,
    guide: Buffer,
    index: Buffer,
    conf: Buffer,
    kernels: Kernels,
    cmds: Commands,
    ctx: Context,
    dims: VolumeDims,
    params: SweepParams,
    sizes: Vec<(usize, usize)>,
    /// Padded hypotheses per ray (a multiple of 32).
    n4: usize,
    /// Rays per lookup-table chunk.
    chunk_rays: usize,
}

fn f(v: f32) -> u32 {
    v.to_bits()
}

/// `Err` for invalid parameters, and `Unsupported` for options the kernels
/// do not compute yet (the census cost, `CostParams::census_radius > 0`), so
/// that callers fall back to the CPU reference instead of getting another
/// cost.
fn check_params(params: &SweepParams) -> Result<(), VkError> {
    params
        .check()
        .map_err(|e| VkError::BadInput(e.to_string()))?;
    if params.cost.census_radius != 0 {
        return Err(VkError::Unsupported(
            "the census cost (census_radius > 0) has no Vulkan kernel yet".into(),
        ));
    }
    Ok(())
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
        check_params(&params)?;
        let d = ctx.device();
        let sg = d.subgroups();
        if !sg.compute_ops || (sg.size as usize) < SGM_SUBGROUP_LANES {
            return Err(VkError::Unsupported(format!(
                "the SGM kernel needs subgroups of at least {SGM_SUBGROUP_LANES} invocations with \
                 arithmetic and relative-shuffle operations in compute shaders \
                 (the device has {} invocations{})",
                sg.size,
                if sg.compute_ops {
                    ""
                } else {
                    ", without those operations"
                }
            )));
        }
        let hw = dims.slice_len();
        let cams = sizes.len();
        let n4 = dims.count.div_ceil(4 * SGM_SUBGROUP_LANES) * 4 * SGM_SUBGROUP_LANES;
        if n4 > 4 * SGM_SUBGROUP_LANES * SGM_MAX_K {
            return Err(VkError::Unsupported(format!(
                "{} hypotheses (the SGM kernel keeps at most {} per line)",
                dims.count,
                4 * SGM_SUBGROUP_LANES * SGM_MAX_K
            )));
        }
        let range_words = d.limits().max_storage_buffer_range as usize / 4;
        let max_rays = range_words / (2 * n4);
        if max_rays == 0 || hw * n4 > range_words {
            return Err(VkError::Unsupported(format!(
                "a {}x{}x{} volume exceeds the device's buffer range",
                dims.width, dims.height, dims.count
            )));
        }
        let chunks = hw.div_ceil(max_rays);
        let chunk_rays = hw.div_ceil(chunks);
        let mut luts = Vec::with_capacity(cams);
        for _ in 0..cams {
            let mut per = Vec::with_capacity(chunks);
            for c in 0..chunks {
                let rays = chunk_rays.min(hw - c * chunk_rays);
                per.push(Buffer::new(d, 2 * n4 * rays)?);
            }
            luts.push(per);
        }
        let max_pixels = sizes.iter().map(|&(w, h)| w * h).max().unwrap_or(1);
        let mut images = Vec::new();
        let mut masks = Vec::new();
        let mut planes = Vec::new();
        let mut norm = Vec::new();
        let mut taps = Vec::new();
        for &(w, h) in sizes {
            images.push(Buffer::new(d, (w * h).div_ceil(4))?);
            masks.push(Buffer::new(d, (w * h).div_ceil(4))?);
            planes.push(Buffer::new(d, 4 * w * h)?);
            norm.push(Buffer::new(d, w * h)?);
            taps.push(Buffer::new(d, 4 * (w + 1) * (h + 1))?);
        }
        let nc = n4 / 4;
        Ok(Self {
            luts,
            images,
            masks,
            host_masks: sizes.iter().map(|&(w, h)| vec![0; w * h]).collect(),
            norm,
            taps,
            dummy: Buffer::new(d, 4)?,
            stats: Buffer::new(d, 4 * cams)?,
            planes,
            planes_tmp: Buffer::new(d, 4 * max_pixels)?,
            cost: Buffer::new(d, hw * n4)?,
            tmp: Buffer::new(d, hw * n4)?,
            agg: Buffer::new(d, hw * n4)?,
            guide: Buffer::new(d, hw)?,
            index: Buffer::new(d, hw)?,
            conf: Buffer::new(d, hw)?,
            kernels: Kernels::new(ctx, nc as u32, cams as u32, &params)?,
            cmds: Commands::new(d)?,
            ctx: ctx.clone(),
            dims,
            params,
            sizes: sizes.to_vec(),
            n4,
            chunk_rays,
        })
    }

    /// The device's name.
    pub fn device_name(&self) -> &str {
        self.ctx.name()
    }

    /// Number of lookup-table chunks (of rays) per camera.
    pub fn lut_chunks(&self) -> usize {
        self.dims.slice_len().div_ceil(self.chunk_rays)
    }

    /// The volume shape.
    pub fn dims(&self) -> VolumeDims {
        self.dims
    }

    /// Replaces the parameters (rebuilding the kernels when a window
    /// radius changes).
    pub fn set_params(&mut self, params: SweepParams) -> Result<(), VkError> {
        check_params(&params)?;
        if params.cost.radius != self.params.cost.radius
            || params.normalize.local_radius != self.params.normalize.local_radius
        {
            let (nc, cams) = ((self.n4 / 4) as u32, self.sizes.len() as u32);
            self.kernels = Kernels::new(&self.ctx, nc, cams, &params)?;
        }
        self.params = params;
        Ok(())
    }

    /// `(first ray, rays)` of each lookup-table chunk.
    fn chunks(&self) -> impl Iterator<Item = (usize, usize)> + '_ {
        let hw = self.dims.slice_len();
        (0..self.lut_chunks()).map(move |c| {
            let r0 = c * self.chunk_rays;
            (r0, self.chunk_rays.min(hw - r0))
        })
    }

    /// A hypothesis-major `N × H × W` volume in the GPU's ray-major layout
    /// (`H × W × n4`, padding `pad`).
    fn ray_major(&self, vol: &[f32], pad: f32) -> Vec<f32> {
        let (hw, n, n4) = (self.dims.slice_len(), self.dims.count, self.n4);
        let mut out = vec![pad; hw * n4];
        for (d, slice) in vol.chunks_exact(hw).enumerate().take(n) {
            for (p, &v) in slice.iter().enumerate() {
                out[p * n4 + d] = v;
            }
        }
        out
    }

    /// The inverse of [`Self::ray_major`].
    fn hypothesis_major(&self, vol: &[f32]) -> Vec<f32> {
        let (hw, n, n4) = (self.dims.slice_len(), self.dims.count, self.n4);
        let mut out = vec![0f32; hw * n];
        for (p, ray) in vol.chunks_exact(n4).enumerate().take(hw) {
            for (d, &v) in ray.iter().enumerate().take(n) {
                out[d * hw + p] = v;
            }
        }
        out
    }

    /// Uploads CPU lookup tables (one `N × H × W × 2` table per camera, the
    /// layout of `core::sweep::lookup`).
    pub fn upload_luts(&mut self, luts: &[&[f32]]) -> Result<(), VkError> {
        let (hw, n, n4) = (self.dims.slice_len(), self.dims.count, self.n4);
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
            for (c, &(r0, rays)) in chunks.iter().enumerate() {
                let mut buf = vec![f32::NAN; 2 * n4 * rays];
                for r in 0..rays {
                    for d in 0..n {
                        let src = 2 * (d * hw + r0 + r);
                        let dst = 2 * (r * n4 + d);
                        buf[dst] = lut[src];
                        buf[dst + 1] = lut[src + 1];
                    }
                }
                self.luts[k][c].write_f32(0, &buf)?;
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
            for (c, &(r0, rays)) in chunks.iter().enumerate() {
                let push = [
                    grid.width as u32,
                    grid.height as u32,
                    r0 as u32,
                    rays as u32,
                    hyps.count as u32,
                    self.n4 as u32,
                    f(hyps.inv_min as f32),
                    f(hyps.step() as f32),
                    f(grid.max_latitude as f32),
                    *np,
                    *ni,
                ];
                self.cmds.dispatch(
                    &self.kernels.lookup,
                    &[pbuf, &self.luts[k][c]],
                    &push,
                    (rays * self.n4) as u64,
                )?;
            }
        }
        self.cmds.submit()
    }

    /// Reads camera `k`'s lookup table back in `core::sweep::lookup`'s
    /// layout (`N × H × W × 2` floats).
    pub fn read_lut(&self, k: usize) -> Result<Vec<f32>, VkError> {
        let per = self
            .luts
            .get(k)
            .ok_or_else(|| VkError::BadInput(format!("no camera {k}")))?;
        let (hw, n, n4) = (self.dims.slice_len(), self.dims.count, self.n4);
        let mut out = vec![0f32; 2 * self.dims.len()];
        for ((r0, rays), b) in self.chunks().zip(per) {
            let buf = b.read_f32(0, 2 * n4 * rays)?;
            for r in 0..rays {
                for d in 0..n {
                    let dst = 2 * (d * hw + r0 + r);
                    let src = 2 * (r * n4 + d);
                    out[dst] = buf[src];
                    out[dst + 1] = buf[src + 1];
                }
            }
        }
        Ok(out)
    }

    /// Uploads the cameras' valid masks (`w·h` bytes each, non-zero = valid).
    pub fn upload_masks(&mut self, masks: &[&[u8]]) -> Result<(), VkError> {
        self.check_images(masks, "mask")?;
        for ((hm, b), m) in self.host_masks.iter_mut().zip(&mut self.masks).zip(masks) {
            hm.copy_from_slice(m);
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

    /// Stage 1: uploads the grey images (packed `w·h` bytes each),
    /// normalises them, blurs them `prefilter` times and packs their
    /// bilinear taps.
    pub fn normalize(&mut self, images: &[&[u8]]) -> Result<(), VkError> {
        self.check_images(images, "image")?;
        for (b, img) in self.images.iter_mut().zip(images) {
            b.write_bytes(img)?;
        }
        let r = self.params.normalize.local_radius;
        let passes = self.params.normalize.prefilter;
        for (k, image) in images.iter().enumerate() {
            let (w, h) = self.sizes[k];
            let pixels = (w * h) as u32;
            if r > 0 {
                self.local_normalize(k, r, image)?;
            } else {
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
            // The blur passes ping-pong between the image and the
            // temporary; after an odd number the result is copied back.
            for pass in 0..passes {
                let (src, dst) = if pass % 2 == 0 {
                    (&self.norm[k], &self.planes_tmp)
                } else {
                    (&self.planes_tmp, &self.norm[k])
                };
                self.cmds.dispatch(
                    &self.kernels.blur,
                    &[src, dst],
                    &[w as u32, h as u32],
                    w as u64,
                )?;
            }
            if passes % 2 == 1 {
                self.cmds
                    .copy_words(&self.planes_tmp, &self.norm[k], w * h)?;
            }
            self.cmds.dispatch(
                &self.kernels.pack_taps,
                &[&self.norm[k], &self.taps[k]],
                &[w as u32, h as u32],
                (h + 1) as u64,
            )?;
        }
        self.cmds.submit()
    }

    /// Records the local normalisation of camera `k` (window radius `r`)
    /// into its normalised image: the planes (m·I, m·I², m, I) of `image`
    /// (one vec4 per pixel, written here on the host, in the arithmetic of
    /// `core::sweep::normalize::local_normalize`); their horizontal box
    /// means; the vertical box means and from them the normalised image
    /// (one kernel).
    fn local_normalize(&mut self, k: usize, r: usize, image: &[u8]) -> Result<(), VkError> {
        let (w, h) = self.sizes[k];
        if 2 * r + 1 > w {
            return Err(VkError::BadInput(
                "normalisation window wider than the image".into(),
            ));
        }
        // Straight into the mapped buffer (no temporary of 16 bytes a pixel).
        let mask = &self.host_masks[k];
        let dst = self.planes[k].words_mut();
        for ((o, &px), &m) in dst.chunks_exact_mut(4).zip(image).zip(mask) {
            let [v, v2, m] = normalize::local_planes(px, m != 0);
            o[0] = v.to_bits();
            o[1] = v2.to_bits();
            o[2] = m.to_bits();
            o[3] = f32::from(px).to_bits();
        }
        self.cmds.dispatch(
            &self.kernels.nbox_x,
            &[&self.planes[k], &self.planes_tmp],
            &[w as u32, h as u32],
            h as u64,
        )?;
        self.cmds.dispatch(
            &self.kernels.nbox_y,
            &[
                &self.planes_tmp,
                &self.dummy,
                &self.planes[k],
                &self.norm[k],
            ],
            &[w as u32, h as u32, f(self.params.normalize.local_min_std)],
            w as u64,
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

    /// Stages 2 and 3a: warps every camera and computes the pointwise cost
    /// into the cost volume (one fused kernel per lookup-table chunk).
    pub fn pointwise_cost(&mut self) -> Result<(), VkError> {
        let p = self.params.cost;
        let nc = self.n4 / 4;
        let chunks: Vec<(usize, usize)> = self.chunks().collect();
        for (c, &(r0, rays)) in chunks.iter().enumerate() {
            let entries = rays * nc;
            let mut push = [0u32; 21];
            for (k, &(w, h)) in self.sizes.iter().enumerate() {
                push[2 * k] = w as u32;
                push[2 * k + 1] = h as u32;
            }
            push[16] = entries as u32;
            push[17] = (r0 * nc) as u32;
            push[18] = self.dims.count as u32;
            push[19] = f(p.truncation);
            push[20] = f(p.invalid_cost);
            let mut bufs: Vec<&Buffer> = vec![&self.cost];
            for k in 0..MAX_CAMERAS {
                bufs.push(self.luts.get(k).map_or(&self.dummy, |l| &l[c]));
            }
            for k in 0..MAX_CAMERAS {
                bufs.push(self.taps.get(k).unwrap_or(&self.dummy));
            }
            self.cmds
                .dispatch(&self.kernels.warp_cost, &bufs, &push, entries as u64)?;
        }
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
        let nc = (self.n4 / 4) as u64;
        let (w, h) = (self.dims.width as u32, self.dims.height as u32);
        self.cmds.dispatch(
            &self.kernels.vbox_x,
            &[&self.cost, &self.tmp],
            &[w, h],
            u64::from(h) * nc,
        )?;
        self.cmds.dispatch(
            &self.kernels.vbox_y,
            &[&self.tmp, &self.cost, &self.dummy, &self.dummy],
            &[w, h, 0],
            u64::from(w) * nc,
        )?;
        self.cmds.submit()
    }

    /// Stage 3c: scales each ray of the (filtered) cost volume by its
    /// confidence factor (`core::sweep::confidence`: `ConfidenceParams::factor`,
    /// the same arithmetic; padding stays +inf). Nothing when
    /// `params.confidence.enabled` is false.
    pub fn scale_confidence(&mut self) -> Result<(), VkError> {
        let p = self.params.confidence;
        if !p.enabled {
            return Ok(());
        }
        let rays = self.dims.slice_len() as u32;
        self.cmds.dispatch(
            &self.kernels.confidence,
            &[&self.cost, &self.cost],
            &[
                rays,
                self.dims.count as u32,
                f(p.good),
                f(p.poor),
                f(p.floor),
                f(p.peak_boost),
                p.exclusion.min(u32::MAX as usize) as u32,
            ],
            u64::from(rays),
        )?;
        self.cmds.submit()
    }

    /// Replaces the cost volume (`N × H × W`, hypothesis-major as in
    /// `core::sweep`), e.g. to test SGM alone.
    pub fn upload_cost(&mut self, cost: &[f32]) -> Result<(), VkError> {
        if cost.len() != self.dims.len() {
            return Err(VkError::BadInput("cost volume size".into()));
        }
        let v = self.ray_major(cost, f32::INFINITY);
        self.cost.write_f32(0, &v)
    }

    /// The cost volume (`N × H × W`, hypothesis-major).
    pub fn read_cost(&self) -> Result<Vec<f32>, VkError> {
        let v = self.cost.read_f32(0, self.dims.slice_len() * self.n4)?;
        Ok(self.hypothesis_major(&v))
    }

    /// Stage 4: 8-path SGM of the cost volume into the aggregated volume.
    pub fn aggregate(&mut self) -> Result<(), VkError> {
        self.aggregate_paths(&SGM_PATHS)
    }

    /// Edge-aware SGM's guide image from the (filtered) cost volume, the
    /// lookup tables and the packed taps ([`Self::normalize`]): per ray, the
    /// mean warped value at the cost's arg-min (`core::sweep::sgm::edge_guide`).
    pub fn compute_guide(&mut self) -> Result<(), VkError> {
        let chunks: Vec<(usize, usize)> = self.chunks().collect();
        for (c, &(r0, rays)) in chunks.iter().enumerate() {
            let mut push = [0u32; 19];
            for (k, &(w, h)) in self.sizes.iter().enumerate() {
                push[2 * k] = w as u32;
                push[2 * k + 1] = h as u32;
            }
            push[16] = rays as u32;
            push[17] = r0 as u32;
            push[18] = self.dims.count as u32;
            let mut bufs: Vec<&Buffer> = vec![&self.guide, &self.cost];
            for k in 0..MAX_CAMERAS {
                bufs.push(self.luts.get(k).map_or(&self.dummy, |l| &l[c]));
            }
            for k in 0..MAX_CAMERAS {
                bufs.push(self.taps.get(k).unwrap_or(&self.dummy));
            }
            self.cmds
                .dispatch(&self.kernels.edge_guide, &bufs, &push, rays as u64)?;
        }
        self.cmds.submit()
    }

    /// The guide image (`H × W`).
    pub fn read_guide(&self) -> Result<Vec<f32>, VkError> {
        self.guide.read_f32(0, self.dims.slice_len())
    }

    /// Replaces the guide image (`H × W`), e.g. to test SGM alone.
    pub fn upload_guide(&mut self, guide: &[f32]) -> Result<(), VkError> {
        if guide.len() != self.dims.slice_len() {
            return Err(VkError::BadInput("guide image size".into()));
        }
        self.guide.write_f32(0, guide)
    }

    /// SGM of the cost volume along `paths` only, their sum into the
    /// aggregated volume (for tests of single paths). The first path stores
    /// its `L_r`, the others add theirs. With `edge_alpha > 0` the guide
    /// image must be computed ([`Self::compute_guide`]) or uploaded first.
    pub fn aggregate_paths(&mut self, paths: &[SgmPath]) -> Result<(), VkError> {
        self.record_sgm(paths, false)?;
        self.cmds.submit()
    }

    /// Stages 4 and 5 fused, as a frame runs them: 8-path SGM, the last
    /// path computing the regression ([`Self::regress`]'s arithmetic) from
    /// the aggregate in registers; returns `(index, confidence)`. The
    /// aggregated volume then holds the sum of the first 7 paths only. With
    /// `edge_alpha > 0` the guide image must be computed
    /// ([`Self::compute_guide`]) or uploaded first.
    pub fn aggregate_and_regress(&mut self) -> Result<(Vec<f32>, Vec<f32>), VkError> {
        self.check_temperature()?;
        self.record_sgm(&SGM_PATHS, true)?;
        self.cmds.submit()?;
        self.read_maps()
    }

    /// Records SGM along `paths`: one dispatch per path, one 8-lane
    /// workgroup per line running all its steps (the dispatches add into
    /// the same aggregate and are separated by barriers). With `regress`
    /// the last path (of two or more) computes the regression into the
    /// index and confidence maps instead of writing the aggregate.
    fn record_sgm(&mut self, paths: &[SgmPath], regress: bool) -> Result<(), VkError> {
        let p = self.params.sgm;
        if paths.is_empty() {
            self.cmds.fill_zero(&self.agg)?;
        }
        let t = self.params.regression.temperature;
        for (i, &path) in paths.iter().enumerate() {
            let lines = path.lines(&self.dims) as u64;
            let kernel = if i == 0 {
                &self.kernels.sgm_first
            } else if regress && i + 1 == paths.len() {
                &self.kernels.sgm_last
            } else {
                &self.kernels.sgm
            };
            let push: [u32; SGM_PUSH as usize] = [
                self.dims.width as u32,
                self.dims.height as u32,
                path.dx as u32,
                path.dy as u32,
                p.warmup as u32,
                f(p.p1),
                f(p.p2),
                f(p.edge_alpha),
                self.dims.count as u32,
                f(1.0 / t),
                f((self.dims.count as f32).ln()),
                self.params.regression.window as u32,
            ];
            self.cmds.dispatch(
                kernel,
                &[
                    &self.cost,
                    &self.agg,
                    &self.agg,
                    &self.guide,
                    &self.index,
                    &self.conf,
                ],
                &push,
                lines * SGM_SUBGROUP_LANES as u64,
            )?;
        }
        Ok(())
    }

    /// Replaces the aggregated volume (`N × H × W`, hypothesis-major), e.g.
    /// to test the regression alone.
    pub fn upload_aggregated(&mut self, agg: &[f32]) -> Result<(), VkError> {
        if agg.len() != self.dims.len() {
            return Err(VkError::BadInput("aggregated volume size".into()));
        }
        let v = self.ray_major(agg, f32::INFINITY);
        self.agg.write_f32(0, &v)
    }

    /// The aggregated volume (`N × H × W`, hypothesis-major).
    pub fn read_aggregated(&self) -> Result<Vec<f32>, VkError> {
        let v = self.agg.read_f32(0, self.dims.slice_len() * self.n4)?;
        Ok(self.hypothesis_major(&v))
    }

    fn check_temperature(&self) -> Result<(), VkError> {
        let t = self.params.regression.temperature;
        if !(t > 0.0 && t.is_finite()) {
            return Err(VkError::BadInput("temperature".into()));
        }
        Ok(())
    }

    /// The index and confidence maps; NaN in the index is an error.
    fn read_maps(&self) -> Result<(Vec<f32>, Vec<f32>), VkError> {
        let rays = self.dims.slice_len();
        let index = self.index.read_f32(0, rays)?;
        if index.iter().any(|v| !v.is_finite()) {
            return Err(VkError::BadInput(
                "the aggregated cost holds NaN or infinity".into(),
            ));
        }
        Ok((index, self.conf.read_f32(0, rays)?))
    }

    /// Stage 5: regression; returns `(index, confidence)` (`H × W` each).
    /// NaN in the aggregated cost is an error.
    pub fn regress(&mut self) -> Result<(Vec<f32>, Vec<f32>), VkError> {
        self.check_temperature()?;
        self.record_regress()?;
        self.cmds.submit()?;
        self.read_maps()
    }

    /// Records the regression of the aggregated volume into the maps.
    fn record_regress(&mut self) -> Result<(), VkError> {
        let t = self.params.regression.temperature;
        let rays = self.dims.slice_len() as u32;
        self.cmds.dispatch(
            &self.kernels.regress,
            &[&self.agg, &self.index, &self.conf],
            &[
                rays,
                self.dims.count as u32,
                f(1.0 / t),
                f((self.dims.count as f32).ln()),
                self.params.regression.window as u32,
            ],
            u64::from(rays),
        )
    }

    /// The whole frame: normalise, warp + pointwise cost, filter,
    /// confidence scaling, SGM with
    /// the regression fused into its last path. Returns `(index,
    /// confidence, times)`.
    pub fn run(
        &mut self,
        images: &[&[u8]],
    ) -> Result<(Vec<f32>, Vec<f32>, GpuStageTimes), VkError> {
        let mut t = GpuStageTimes::default();
        let t0 = Instant::now();
        self.normalize(images)?;
        t.normalize = t0.elapsed().as_secs_f64();
        let t0 = Instant::now();
        self.pointwise_cost()?;
        t.warp = t0.elapsed().as_secs_f64();
        let t0 = Instant::now();
        self.filter_cost()?;
        self.scale_confidence()?;
        t.cost = t0.elapsed().as_secs_f64();
        let t0 = Instant::now();
        self.check_temperature()?;
        if self.params.sgm.edge_alpha > 0.0 {
            self.compute_guide()?;
        }
        self.record_sgm(&SGM_PATHS, true)?;
        self.cmds.submit()?;
        t.sgm = t0.elapsed().as_secs_f64();
        let t0 = Instant::now();
        let (index, conf) = self.read_maps()?;
        t.regression = t0.elapsed().as_secs_f64();
        Ok((index, conf, t))
    }
}
