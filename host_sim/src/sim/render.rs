//! The renderer: for each pixel of each camera, `s × s` cached sub-pixel
//! rays are rotated into the world, cast, shaded (texture × Lambert light)
//! and averaged (box-filter anti-aliasing); then the optional camera
//! effects — per-camera gain, vignetting and sensor noise — and 8-bit
//! quantisation. Pixels outside the field of view are black.
//!
//! By default ([`RenderOptions::shared_noise`]) a pixel whose sub-samples
//! all meet the same face of the same object looks the material's baked
//! noise up once, at the mean of their hit points, while the pattern
//! (windows, bricks, tiles, road lines) and the lighting stay per
//! sub-sample; a pixel of pure sky looks the clouds up once, in the mean
//! direction. Geometry and pattern edges keep their 2×2 anti-aliasing; the
//! noise inside a pixel is point-sampled, for speed (`docs/sim.md`);
//! `sim --full-shading` renders the former images byte for byte.
//!
//! By default ([`RenderOptions::candidates`]) the sub-samples are cast
//! against per-tile candidate lists ([`super::beam`]) instead of walking
//! the acceleration grid per pixel: the same hit distances (tested against
//! the grid walk on every pixel of a small rig in three scenes), another
//! object only at exact distance ties where two surfaces meet (1 ray in
//! 1.26 M in that test, lowest object index wins). `sim --grid-walk`
//! casts through the grid, and with `--full-shading` as well renders the
//! images of before the shared noise lookups byte for byte.
//!
//! Each row is rendered as a short pipeline (`render_row`): a pixel is
//! cast, its shading decided and its noise texels prefetched
//! ([`World::prepare_bundle`]) 8 pixels before it is shaded
//! ([`World::finish_bundle`]), so the texture lookups rarely wait for
//! memory; flat faces get one normal and light factor per pixel. Same
//! images byte for byte, faster (`docs/sim.md`).
//!
//! All effects are deterministic: gain and noise come from stateless hashes
//! of `(seed, frame, camera, pixel)`, so output does not depend on how rayon
//! schedules the rows.

use super::beam::FrameCandidates;
use super::grid::BUNDLE;
use super::rays::{CameraRays, RigRays};
use super::rng::{hash3, hash3_last, hash3_prefix, hash3_unit};
use super::shape::Ray;
use super::world::{BundleShading, Hit, World};
use glam::{Mat3, Vec3, Vec4};
use omnislam_core::math::Se3;
use rayon::prelude::*;
use serde::Serialize;

/// Camera effects and sampling.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct RenderOptions {
    /// Sub-samples per pixel side (≥ 1; 2 gives 2×2 supersampling).
    pub supersample: usize,
    /// Per-camera gain spread: camera `k` multiplies by `1 + g_k` with
    /// `g_k` uniform in `[−gain_spread, gain_spread]`.
    pub gain_spread: f32,
    /// Vignetting: intensity × `1 − vignetting · r²`, `r` the angle from the
    /// axis over half the field of view.
    pub vignetting: f32,
    /// Standard deviation of the additive sensor noise (8-bit levels).
    pub noise_sigma: f32,
    /// Seed of gain and noise.
    pub seed: u64,
    /// Look the material (or cloud) noise up once per pixel where all its
    /// sub-samples meet the same face (or the sky), see
    /// [`World::shade_bundle`]: point-sampled noise, still anti-aliased
    /// geometry and pattern edges. `false` shades every sub-sample in full.
    pub shared_noise: bool,
    /// Cast against per-tile candidate lists ([`super::beam`]) instead of
    /// walking the grid per pixel: the same hits, faster. Not written to
    /// `scene.json` (it does not change the images).
    #[serde(skip)]
    pub candidates: bool,
}

impl Default for RenderOptions {
    /// 2×2 supersampling with shared noise lookups, no camera effects (what
    /// the exactness tests use).
    fn default() -> Self {
        Self {
            supersample: 2,
            gain_spread: 0.0,
            vignetting: 0.0,
            noise_sigma: 0.0,
            seed: 0,
            shared_noise: true,
            candidates: true,
        }
    }
}

impl RenderOptions {
    /// The `sim` command's defaults: 2×2 supersampling with shared noise
    /// lookups, ±6 % camera gains,
    /// 20 % vignetting at the edge of the field of view, σ = 1.5 levels of
    /// noise.
    pub fn realistic(seed: u64) -> Self {
        Self {
            supersample: 2,
            gain_spread: 0.06,
            vignetting: 0.2,
            noise_sigma: 1.5,
            seed,
            shared_noise: true,
            candidates: true,
        }
    }

    /// Gain of camera `k`.
    pub fn gain(&self, k: usize) -> f32 {
        1.0 + self.gain_spread * (2.0 * hash3_unit(self.seed, 0x6761_696e, k as u64) - 1.0)
    }
}

/// An approximately standard-normal value from a hash: the sum of four
/// 16-bit uniforms, centred and scaled (Irwin–Hall).
#[inline]
fn gaussian(h: u64) -> f32 {
    let s = (h & 0xffff) + ((h >> 16) & 0xffff) + ((h >> 32) & 0xffff) + (h >> 48);
    (s as f32 / 65536.0 - 2.0) * 1.732_050_8
}

/// `T_world_rig` as an `f32` rotation and translation.
pub fn pose_f32(pose: &Se3) -> (Mat3, Vec3) {
    let m = pose.rotation.matrix();
    let r = Mat3::from_cols(
        Vec3::new(m[(0, 0)] as f32, m[(1, 0)] as f32, m[(2, 0)] as f32),
        Vec3::new(m[(0, 1)] as f32, m[(1, 1)] as f32, m[(2, 1)] as f32),
        Vec3::new(m[(0, 2)] as f32, m[(1, 2)] as f32, m[(2, 2)] as f32),
    );
    let t = pose.translation;
    (r, Vec3::new(t.x as f32, t.y as f32, t.z as f32))
}

/// The unquantised intensity (`[0, 1]`, before camera effects) of pixel
/// `index` of `cam`, averaged over its valid sub-samples; `None` outside
/// the field of view. With `candidates` (the pixel's tile list of
/// [`FrameCandidates`]) the sub-samples are cast against that list
/// ([`World::cast_candidates`]), otherwise through the grid
/// ([`World::cast_bundle`]); the hits are the same.
#[inline]
pub fn pixel_radiance(
    world: &World,
    cam: &CameraRays,
    r: &Mat3,
    origin: Vec3,
    index: usize,
    shared_noise: bool,
    candidates: Option<&[(f32, u32)]>,
) -> Option<f32> {
    if cam.valid[index] == 0 {
        return None;
    }
    let n = cam.supersample * cam.supersample;
    let mut sum = 0.0f32;
    let mut count = 0u32;
    // The valid sub-samples, cast in bundles of up to `BUNDLE` rays (the
    // same hits as one `World::radiance` each, in the same order).
    let mut rays = [Ray::new(origin, Vec3::X); BUNDLE];
    let mut hits = [None; BUNDLE];
    let mut m = 0;
    let mut flush = |rays: &[Ray], sum: &mut f32| {
        match candidates {
            Some(list) => world.cast_candidates(rays, list, &mut hits),
            None => world.cast_bundle(rays, &mut hits),
        }
        *sum = world.shade_bundle(*sum, rays, &hits[..rays.len()], shared_noise);
    };
    for d in &cam.dirs[index * n..(index + 1) * n] {
        if d.x.is_nan() {
            continue;
        }
        rays[m] = Ray::new(origin, *r * *d);
        m += 1;
        count += 1;
        if m == BUNDLE {
            flush(&rays, &mut sum);
            m = 0;
        }
    }
    if m > 0 {
        flush(&rays[..m], &mut sum);
    }
    (count > 0).then(|| sum / count as f32)
}

/// The per-frame state of camera `k` (whose cached rays are `cam`) of the
/// rig at `T_world_rig`: its pose in the world, gain, noise stream and
/// candidate lists.
struct CameraFrame<'a> {
    cam: &'a CameraRays,
    r: Mat3,
    origin: Vec3,
    gain: f32,
    stream: u64,
    candidates: Option<FrameCandidates>,
}

impl<'a> CameraFrame<'a> {
    fn new(
        world: &World,
        cam: &'a CameraRays,
        k: usize,
        T_world_rig: &Se3,
        opts: &RenderOptions,
        frame: u64,
    ) -> Self {
        let (r, t) = pose_f32(T_world_rig);
        let origin = r * cam.origin + t;
        Self {
            cam,
            r,
            origin,
            gain: opts.gain(k) * 255.0,
            stream: hash3(opts.seed, frame, k as u64),
            candidates: opts
                .candidates
                .then(|| FrameCandidates::build(world, &cam.cones, &r, origin)),
        }
    }

    /// Row `row` of this camera as a job.
    #[inline]
    fn row<'b>(&'b self, world: &'b World, opts: &'b RenderOptions, row: usize) -> Row<'b> {
        Row {
            world,
            cam: self.cam,
            candidates: self.candidates.as_ref(),
            r: &self.r,
            origin: self.origin,
            gain: self.gain,
            row_hash: hash3_prefix(self.stream, row as u64),
            opts,
            row,
        }
    }
}

/// One image row to render.
struct Row<'a> {
    world: &'a World,
    cam: &'a CameraRays,
    candidates: Option<&'a FrameCandidates>,
    r: &'a Mat3,
    origin: Vec3,
    gain: f32,
    /// [`hash3_prefix`] of the camera's noise stream and the row.
    row_hash: u64,
    opts: &'a RenderOptions,
    row: usize,
}

/// How many pixels [`render_row`] casts ahead of the one it shades: a
/// pixel's noise texels are prefetched ([`World::prepare_bundle`]) when it
/// is cast and read when it is shaded, `AHEAD` casts later.
const AHEAD: usize = 8;

/// A pixel cast but not yet shaded (see [`render_row`]).
#[derive(Clone, Copy)]
struct Cast {
    /// The valid sub-sample rays (the first `m`).
    rays: [Ray; BUNDLE],
    /// Their nearest hits.
    hits: [Option<Hit>; BUNDLE],
    /// Valid sub-samples; 0 outside the field of view.
    m: usize,
    /// How the bundle is shaded.
    how: BundleShading,
}

impl Cast {
    const EMPTY: Self = Self {
        rays: [Ray {
            origin: Vec3::ZERO,
            dir: Vec3::X,
            inv_dir: Vec3::X,
        }; BUNDLE],
        hits: [None; BUNDLE],
        m: 0,
        how: BundleShading::Each,
    };
}

/// Casts pixel `col` of the row into `slot` (`m = 0` outside the field of
/// view): the casting half of [`pixel_radiance`], for `s² ≤ BUNDLE`.
#[inline(always)]
fn cast_pixel(job: &Row<'_>, col: usize, slot: &mut Cast) {
    let cam = job.cam;
    let index = job.row * cam.width + col;
    slot.m = 0;
    if cam.valid[index] == 0 {
        return;
    }
    let n = cam.supersample * cam.supersample;
    let ds = &cam.dirs[index * n..(index + 1) * n];
    let mut m = 0;
    if n == 4 && ds.iter().all(|d| !d.x.is_nan()) {
        rotate4(job, ds, &mut slot.rays);
        m = 4;
    } else {
        for d in ds {
            if d.x.is_nan() {
                continue;
            }
            slot.rays[m] = Ray::new(job.origin, *job.r * *d);
            m += 1;
        }
    }
    if m == 0 {
        return;
    }
    let rays = &slot.rays[..m];
    match job.candidates {
        Some(c) => {
            let list = c.tile(cam.cones.tile_of(col, job.row));
            job.world.cast_candidates(rays, list, &mut slot.hits);
        }
        None => job.world.cast_bundle(rays, &mut slot.hits),
    }
    slot.how = job
        .world
        .prepare_bundle(rays, &slot.hits[..m], job.opts.shared_noise);
    slot.m = m;
}

/// The rays of the 4 rig-frame directions `ds` (none NaN) rotated into the
/// world, as 4-wide lanes: per lane the operations of
/// `Ray::new(origin, r * d)` (glam's `Mat3 * Vec3`, then `1 / x` per
/// component), so the same values.
#[inline(always)]
fn rotate4(job: &Row<'_>, ds: &[Vec3], rays: &mut [Ray; BUNDLE]) {
    let (d0, d1, d2, d3) = (ds[0], ds[1], ds[2], ds[3]);
    let dx = Vec4::new(d0.x, d1.x, d2.x, d3.x);
    let dy = Vec4::new(d0.y, d1.y, d2.y, d3.y);
    let dz = Vec4::new(d0.z, d1.z, d2.z, d3.z);
    let r = job.r;
    let row = |a: f32, b: f32, c: f32| {
        let mut res = Vec4::splat(a) * dx;
        res += Vec4::splat(b) * dy;
        res += Vec4::splat(c) * dz;
        res
    };
    let wx = row(r.x_axis.x, r.y_axis.x, r.z_axis.x);
    let wy = row(r.x_axis.y, r.y_axis.y, r.z_axis.y);
    let wz = row(r.x_axis.z, r.y_axis.z, r.z_axis.z);
    let (ix, iy, iz) = (Vec4::ONE / wx, Vec4::ONE / wy, Vec4::ONE / wz);
    let (wx, wy, wz) = (wx.to_array(), wy.to_array(), wz.to_array());
    let (ix, iy, iz) = (ix.to_array(), iy.to_array(), iz.to_array());
    for (j, ray) in rays.iter_mut().enumerate().take(4) {
        *ray = Ray {
            origin: job.origin,
            dir: Vec3::new(wx[j], wy[j], wz[j]),
            inv_dir: Vec3::new(ix[j], iy[j], iz[j]),
        };
    }
}

/// The 8-bit value of pixel `col` of the row whose unquantised intensity
/// is `v` (`None` outside the field of view): gain, vignetting, noise.
#[inline(always)]
fn quantise(job: &Row<'_>, col: usize, v: Option<f32>) -> u8 {
    let (cam, opts, row) = (job.cam, job.opts, job.row);
    match v {
        None => 0,
        Some(v) => {
            let rr = cam.radius[row * cam.width + col];
            let mut dn = v * job.gain * (1.0 - opts.vignetting * rr * rr);
            if opts.noise_sigma > 0.0 {
                dn += opts.noise_sigma * gaussian(hash3_last(job.row_hash, col as u64));
            }
            // Round half up and saturate (`as` clamps to 0…255,
            // NaN to 0) without the libm `roundf` call.
            (dn + 0.5) as u8
        }
    }
}

/// Renders `line` (row `job.row`). With at most [`BUNDLE`] sub-samples
/// per pixel, pixels are cast [`AHEAD`] ahead of their shading so that
/// their noise lookups find the texels in the cache; the values are those
/// of [`pixel_radiance`].
#[inline(always)]
fn render_row(job: &Row<'_>, line: &mut [u8]) {
    let (cam, opts, row) = (job.cam, job.opts, job.row);
    if cam.supersample * cam.supersample <= BUNDLE {
        let mut ring = [Cast::EMPTY; AHEAD];
        let w = line.len();
        for col in 0..w + AHEAD {
            let slot = &mut ring[col % AHEAD];
            if col >= AHEAD {
                let done = col - AHEAD;
                let v = (slot.m > 0).then(|| {
                    let m = slot.m;
                    let sum =
                        job.world
                            .finish_bundle(0.0, &slot.rays[..m], &slot.hits[..m], slot.how);
                    sum / m as f32
                });
                line[done] = quantise(job, done, v);
            }
            if col < w {
                cast_pixel(job, col, slot);
            }
        }
        return;
    }
    for (col, px) in line.iter_mut().enumerate() {
        let index = row * cam.width + col;
        let list = job.candidates.map(|c| c.tile(cam.cones.tile_of(col, row)));
        let v = pixel_radiance(
            job.world,
            cam,
            job.r,
            job.origin,
            index,
            opts.shared_noise,
            list,
        );
        *px = quantise(job, col, v);
    }
}

/// [`render_row`] compiled for the x86-64 baseline or, where the CPU has
/// them, with AVX2 (the same IEEE operations, so the same bytes: Rust
/// never contracts a multiply and add into an FMA).
#[derive(Clone, Copy)]
enum RowFn {
    Baseline,
    #[cfg(target_arch = "x86_64")]
    Avx2,
}

impl RowFn {
    fn detect() -> Self {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2")
            && std::arch::is_x86_feature_detected!("bmi2")
            && std::arch::is_x86_feature_detected!("sse4.1")
        {
            return Self::Avx2;
        }
        Self::Baseline
    }

    #[inline]
    fn run(self, job: &Row<'_>, line: &mut [u8]) {
        match self {
            Self::Baseline => render_row(job, line),
            // SAFETY: `detect` chose this only where the CPU has the
            // features `render_row_avx2` is compiled for.
            #[cfg(target_arch = "x86_64")]
            Self::Avx2 => unsafe { render_row_avx2(job, line) },
        }
    }
}

/// [`render_row`] with AVX2, BMI2 and SSE4.1 (no FMA: see [`RowFn`]).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,bmi1,bmi2,lzcnt,popcnt,sse4.1,sse4.2")]
fn render_row_avx2(job: &Row<'_>, line: &mut [u8]) {
    render_row(job, line);
}

/// Renders every camera of the rig at `T_world_rig`: one 8-bit grey image
/// per camera (`width × height`, row-major). The rows of all cameras form one parallel job, so the threads meet
/// once per frame set instead of once per camera.
pub fn render_rig(
    world: &World,
    rays: &RigRays,
    T_world_rig: &Se3,
    opts: &RenderOptions,
    frame: u64,
) -> Vec<Vec<u8>> {
    let mut images: Vec<Vec<u8>> = rays
        .cameras
        .iter()
        .map(|cam| vec![0u8; cam.width * cam.height])
        .collect();
    render_rig_into(world, rays, T_world_rig, opts, frame, &mut images);
    images
}

/// [`render_rig`] into `images` (resized to one `width × height` image per
/// camera; reusing them saves the page faults of fresh buffers).
pub fn render_rig_into(
    world: &World,
    rays: &RigRays,
    T_world_rig: &Se3,
    opts: &RenderOptions,
    frame: u64,
    images: &mut Vec<Vec<u8>>,
) {
    images.resize_with(rays.cameras.len(), Vec::new);
    let frames: Vec<CameraFrame<'_>> = rays
        .cameras
        .par_iter()
        .enumerate()
        .map(|(k, cam)| CameraFrame::new(world, cam, k, T_world_rig, opts, frame))
        .collect();
    let mut jobs: Vec<(&CameraFrame<'_>, usize, &mut [u8])> = Vec::new();
    for (cf, img) in frames.iter().zip(images.iter_mut()) {
        img.resize(cf.cam.width * cf.cam.height, 0);
        if cf.cam.width == 0 {
            continue;
        }
        for (row, line) in img.chunks_mut(cf.cam.width).enumerate() {
            jobs.push((cf, row, line));
        }
    }
    let row_fn = RowFn::detect();
    jobs.into_par_iter()
        .for_each(|(cf, row, line)| row_fn.run(&cf.row(world, opts, row), line));
}
