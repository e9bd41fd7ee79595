//! The projective strategy: voxels look up their pixel instead of rays
//! walking through voxels (Voxblox's "projective" integrator idea).

use super::fast::with_fast_stop;
use super::{
    check_sizes, dot3, fan_out, normal_from, pixel_spread, round_count, wrap_column, FrameGeometry,
    IntegrationStats, Integrator, RayCaster, GUARD_RADIUS, STRIP_WIDTH,
};
use crate::math::{floor_f32, Se3};
use crate::tsdf::block::{split_global, Block};
use crate::tsdf::block_store::BlockStore;
use crate::tsdf::config::{FullPolicy, IntegratorConfig, Weighting, MIN_INCIDENCE_COS};
use crate::tsdf::error::TsdfError;
use crate::tsdf::frame::{DepthFrame, RayTable};
use crate::tsdf::weight::dropoff_weight;

/// What one pixel tells the voxels that project into it (rig frame,
/// metres): caller storage of [`ProjectiveIntegrator`], one per pixel
/// (fill a slice with [`ProjectivePixel::EMPTY`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ProjectivePixel {
    /// Range of the surface point (metres); `+∞` for a clearing pixel,
    /// `−∞` for a pixel that updates nothing.
    range: f32,
    /// Distance from the rig (metres) beyond which the pixel carves nothing
    /// (the silhouette guard `guard − δ`, for clearing pixels also the
    /// maximum ray length).
    carve_limit: f32,
    /// The silhouette guard (metres): the nearest range among the
    /// neighbouring pixels, `∞` when none (the hybrid strategy's rays).
    guard: f32,
    /// The tangent plane's distance is used while `range − t < band`
    /// (metres; `−∞`: never).
    band: f32,
    /// `range · (n·ray)`: the plane distance is `n·(X−O) − q`.
    q: f32,
    /// Unit surface normal (rig frame, facing the rig).
    n: [f32; 3],
    /// The pixel's weight ρ.
    rho: f32,
}

impl ProjectivePixel {
    /// A pixel that updates nothing.
    pub const EMPTY: ProjectivePixel = ProjectivePixel {
        range: f32::NEG_INFINITY,
        carve_limit: f32::NEG_INFINITY,
        guard: f32::INFINITY,
        band: f32::NEG_INFINITY,
        q: 0.0,
        n: [0.0; 3],
        rho: 0.0,
    };
}

/// Fuses a frame by projecting voxels into the depth map instead of casting
/// rays (world frame, metres; pixels on the frame's equirectangular grid):
/// per frame,
///
/// 1. every pixel is decoded once (range, silhouette guard, tangent plane,
///    weight ρ: what the simple strategy's ray of that pixel uses) and a
///    min/max pyramid of the pixels' reach is built (per pixel: up to what
///    distance from the rig it carves for certain, up to what distance it
///    may update anything);
/// 2. the voxels within reach of the rig are visited by an octree descent
///    over world-aligned cubes (from 8 blocks a side down to 4³ voxels):
///    each cube's bounding sphere (of its voxel centres) is projected to a
///    conservative pixel rectangle, and the pyramid says whether no voxel
///    of it can be updated (skipped, its blocks never allocated), whether
///    every voxel of it is carved (all get `+δ` without looking at a
///    pixel), or that its voxels need their pixels;
/// 3. such a voxel's centre `X` is projected (rig frame: `λ = atan2(x, z)`,
///    `φ = atan2(y, √(x²+z²))`, polynomial approximations within ~10⁻⁵ rad,
///    ~0.001 pixel), and each of the four pixels around that direction
///    whose cone (half-angle `s`, half a pixel diagonal) holds `X` updates
///    it exactly as its ray does in the simple strategy: the paper's
///    `d = |P−O| − r̂·(X−O)` (`r̂` the pixel's ray) or the tangent-plane
///    distance near the surface ([`IntegratorConfig::normal_correction`]),
///    nothing beyond `r + δ` (+ one voxel, where the simple strategy's walk
///    ends), the drop-off weight, the truncation clamp (carving: `d ≥ δ`
///    updates with `δ`), no carving beyond the silhouette guard, the
///    `max(1, v²/(π s² t²))` weight factor near the rig; the pixels'
///    updates are combined into one (weighted mean distance, summed weight
///    and observations).
///
/// Cubes carved in bulk give each voxel the expected sum of those updates
/// instead: weight `max(π s²/α², v²/(α² t²))` (`α` the pixel pitch of
/// [`RayTable::pixel_angle`], `t = |X−O|`: π/2 far from the rig, the number
/// of pixels in the voxel's solid angle near it) and its rounding as
/// observations. With [`Weighting::InverseSquare`] nothing is carved in
/// bulk. Where the simple strategy's rays miss voxels (far away a pixel
/// cone is wider than a voxel and the walk visits only the voxels its
/// centre line crosses) this strategy does not: it observes distant
/// surfaces more often and meshes more of them.
///
/// Cost: about the number of voxels within reach of the frame (∝ 1/v³),
/// not the number of ray steps (∝ 1/v); on the `bench tsdf` street canyon
/// it is *slower* than [`FastIntegrator`](super::FastIntegrator) (about
/// 1.5× at v = 0.15 m, 3× at v = 0.05 m).
///
/// Deterministic (fixed visiting order). Blocks that cannot be allocated
/// are counted in [`IntegrationStats::blocks_hit_full`] and their voxels in
/// [`IntegrationStats::voxels_dropped`] ([`FullPolicy::SkipAndCount`]), or
/// stop the frame ([`FullPolicy::Error`]). No rays are cast: `rays_cast`
/// stays 0; [`IntegrationStats::cells_carved`] and
/// [`IntegrationStats::cells_projected`] count the cubes.
pub struct ProjectiveIntegrator<'m> {
    cfg: IntegratorConfig,
    pixels: &'m mut [ProjectivePixel],
    pyramid: &'m mut [[f32; 2]],
}

/// Most pyramid levels (a 2³²-pixel side).
const MAX_LEVELS: usize = 33;

/// Levels of the octree descent: the top cubes are `2^TOP_LEVEL` blocks a side.
const TOP_LEVEL: u32 = 3;

/// Side (voxels) of the smallest cubes of the descent, which
/// [`Fuser::project_cell`] updates voxel by voxel.
const LEAF: usize = 4;

/// Side (voxels) of the smallest cubes of the hybrid strategy's descent
/// (mixed ones are projected or left to the rays). 2 carves closer to the
/// surfaces (25 % fewer ray steps on `bench tsdf`) but classifying the many
/// more cubes costs more than it saves (with the split: 18 % more
/// instructions in all, cachegrind `--frames 3`; before it ~10 % slower).
const HYBRID_LEAF: usize = LEAF;

/// Pixel pitches a voxel spans at the hybrid strategy's split distance
/// `v/(HYBRID_SPLIT_PITCHES·α)`: nearer, the voxels of the mixed cubes are
/// projected (one projection per voxel is cheaper than walking the
/// `HYBRID_SPLIT_PITCHES²` or more rays that cross it, most of which miss
/// its centre by more than their cone); farther, they are left to the rays.
/// On `bench tsdf` (v = 0.15 m, split at 7.6 m) this halves the ray steps
/// and the instructions of the rays, and a third of the pixels need no ray
/// at all. Against it (cachegrind, `--frames 3`, the whole process) 1.6
/// (9.5 m) takes 0.1 % fewer instructions, 2.5 (6.1 m) 1.0 % more; the
/// `things` scene, with objects near the rig, prefers a nearer split.
const HYBRID_SPLIT_PITCHES: f32 = 2.0;

/// Most halvings from a top cube down to a leaf (blocks of up to 64 voxels a side).
const MAX_DEPTH: usize = TOP_LEVEL as usize + 6;

/// Pixels added to each side of a cube's projected rectangle: covers the
/// approximation error of the angles (~0.002 pixel).
const RECT_MARGIN: f32 = 0.05;

impl<'m> ProjectiveIntegrator<'m> {
    /// Length of the pixel slice for frames of `width × height` pixels.
    pub const fn pixels_len(width: usize, height: usize) -> usize {
        width * height
    }

    /// Length of the pyramid slice for frames of `width × height` pixels
    /// (levels halving each side, rounding up, down to one cell).
    pub const fn pyramid_len(width: usize, height: usize) -> usize {
        let (mut w, mut h, mut n) = (width, height, 0);
        loop {
            n += w * h;
            if w <= 1 && h <= 1 {
                return n;
            }
            w = w.div_ceil(2);
            h = h.div_ceil(2);
        }
    }

    /// A projective integrator with `cfg` (validated) over caller storage:
    /// `pixels` (at least [`ProjectiveIntegrator::pixels_len`] elements)
    /// and `pyramid` (at least [`ProjectiveIntegrator::pyramid_len`]); both
    /// are checked against the frame by [`Integrator::integrate`].
    pub fn new(
        cfg: IntegratorConfig,
        pixels: &'m mut [ProjectivePixel],
        pyramid: &'m mut [[f32; 2]],
    ) -> Result<Self, TsdfError> {
        cfg.validate()?;
        Ok(Self {
            cfg,
            pixels,
            pyramid,
        })
    }
}

/// `atan(a)` for `a ∈ [0, 1]`, |error| ≤ 1.1·10⁻⁵ rad (Abramowitz & Stegun 4.4.49).
#[inline(always)]
fn atan_unit(a: f32) -> f32 {
    let s = a * a;
    a * (0.999_866 + s * (-0.330_299_5 + s * (0.180_141 + s * (-0.085_133 + s * 0.020_835_1))))
}

/// `atan2(y, x)` in `[−π, π]` from [`atan_unit`] (0 for `x = y = 0`), branch-free.
#[inline(always)]
fn fast_atan2(y: f32, x: f32) -> f32 {
    let (ax, ay) = (x.abs(), y.abs());
    let mx = if ax > ay { ax } else { ay };
    let mn = if ax > ay { ay } else { ax };
    let a = if mx > 0.0 { mn / mx } else { 0.0 };
    let mut r = atan_unit(a);
    r = if ay > ax {
        core::f32::consts::FRAC_PI_2 - r
    } else {
        r
    };
    r = if x < 0.0 {
        core::f32::consts::PI - r
    } else {
        r
    };
    if y < 0.0 {
        -r
    } else {
        r
    }
}

/// The bulk-carving weight `max(fan / max(dx² + ryz, min_t2), f_min)` of a
/// voxel at x offset `dx` from the rig (metres; `ryz` the squared y and z
/// offsets), by comparisons (no NaN can occur: the same values as
/// `f32::max`) so that [`carve_weights4`] compiles to packed arithmetic.
#[inline(always)]
fn carve_weight(dx: f32, ryz: f32, min_t2: f32, fan: f32, f_min: f32) -> f32 {
    let a = dx * dx + ryz;
    let t2 = if a > min_t2 { a } else { min_t2 };
    let f = fan / t2;
    if f > f_min {
        f
    } else {
        f_min
    }
}

/// [`carve_weight`] of four voxels of a row, lane by lane without branches.
#[inline(always)]
fn carve_weights4(dx: [f32; 4], ryz: f32, min_t2: f32, fan: f32, f_min: f32) -> [f32; 4] {
    dx.map(|d| carve_weight(d, ryz, min_t2, fan, f_min))
}

/// What the octree descent decides for a cube of voxels.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Class {
    /// No voxel of it can be updated.
    Skip,
    /// Every voxel of it is carved (`+δ`).
    Carve,
    /// Some voxels may need their own pixels: `[min carve limit, max touch
    /// limit]` (metres) over the cube's pixel rectangle, and whether that
    /// rectangle leaves the latitude band.
    Mixed([f32; 2], bool),
}

/// Per-frame constants of the projection.
struct Projection {
    /// `R_world_rig` rows.
    r: [[f32; 3]; 3],
    origin: [f32; 3],
    width: usize,
    height: usize,
    /// Columns per radian of longitude, `W/2π`.
    kx: f32,
    /// Rows per radian of latitude, `((H−1)/2)/φmax`.
    ky: f32,
    /// Row of latitude 0, `(H−1)/2`.
    y0: f32,
    /// `tan²` of the latitude where the band of rows ends (half a row
    /// beyond the last row's): a direction `(x, y, z)` is inside when
    /// `y² < tan_edge·(x² + z²)`.
    tan_edge: f32,
}

impl Projection {
    /// `R_world_rigᵀ · v`: a world vector in the rig frame.
    #[inline(always)]
    fn to_rig(&self, v: [f32; 3]) -> [f32; 3] {
        let r = &self.r;
        [
            r[0][0] * v[0] + r[1][0] * v[1] + r[2][0] * v[2],
            r[0][1] * v[0] + r[1][1] * v[1] + r[2][1] * v[2],
            r[0][2] * v[0] + r[1][2] * v[1] + r[2][2] * v[2],
        ]
    }

    /// Fractional column (`[0, W]`) and row of the rig-frame direction `c`
    /// (`h = √(x² + z²)`).
    #[inline(always)]
    fn pixel_coords(&self, c: [f32; 3], h: f32) -> (f32, f32) {
        let lam = fast_atan2(c[0], c[2]);
        let phi = fast_atan2(c[1], h);
        (
            (lam + core::f32::consts::PI) * self.kx,
            phi * self.ky + self.y0,
        )
    }
}

/// The min/max pyramid: level `l` has `⌈W/2^l⌉ × ⌈H/2^l⌉` cells of
/// `[min carve limit, max touch limit]` over the `2^l × 2^l` pixels below.
struct Pyramid<'p> {
    cells: &'p [[f32; 2]],
    offsets: [usize; MAX_LEVELS],
    widths: [usize; MAX_LEVELS],
    levels: usize,
}

impl Pyramid<'_> {
    /// `[min, max]` over the pixels of columns `c0..=c1` and rows `r0..=r1`
    /// (`c0 ≤ c1 < W`, `r0 ≤ r1 < H`).
    #[inline]
    fn query(&self, c0: usize, c1: usize, r0: usize, r1: usize, acc: &mut [f32; 2]) {
        let span = (c1 - c0).max(r1 - r0);
        let mut l = 0;
        while (span >> l) > 2 && l + 1 < self.levels {
            l += 1;
        }
        let (off, w) = (self.offsets[l], self.widths[l]);
        let (x0, x1) = (c0 >> l, c1 >> l);
        let (mut lo, mut hi) = (acc[0], acc[1]);
        for cy in (r0 >> l)..=(r1 >> l) {
            let start = off + cy * w;
            // The cells are never NaN (see `run`'s pass 3): comparisons
            // give `min`/`max` without their NaN handling.
            for cell in &self.cells[start + x0..=start + x1] {
                lo = if cell[0] < lo { cell[0] } else { lo };
                hi = if cell[1] > hi { cell[1] } else { hi };
            }
        }
        *acc = [lo, hi];
    }

    /// The top cell: `[min, max]` over the whole frame.
    fn all(&self) -> [f32; 2] {
        self.cells[self.offsets[self.levels - 1]]
    }
}

/// The voxels of one frame: classification, carving and per-voxel updates.
struct Fuser<'f, 'a, const S: usize> {
    store: &'f mut BlockStore<'a, S>,
    cfg: IntegratorConfig,
    proj: Projection,
    pixels: &'f [ProjectivePixel],
    /// Per column `(sin λ, cos λ)`, per row `(sin φ, cos φ)` (the ray table).
    columns: &'f [[f32; 2]],
    rows: &'f [[f32; 2]],
    pyramid: Pyramid<'f>,
    /// Squared half-angle `s²` of a pixel's cone ([`pixel_spread`]).
    cone2: f32,
    /// `v²/(π·s²)`: a pixel's update at distance `t` counts for
    /// `max(1, fan/t²)` rays, as in the simple strategy.
    fan: f32,
    /// `v²/α²` and `π·s²/α²`: the weight of a carving update of a whole
    /// cube, `max(bulk_min, bulk_fan/t²)`, the expected sum over the pixel
    /// cones that hold a voxel centre (α the pixel pitch).
    bulk_fan: f32,
    bulk_min: f32,
    /// Smallest `t²` used for the weights (keeps them finite at the rig).
    min_t2: f32,
    /// Smallest `range − t` that updates: `−(δ + v)`, the far end of the
    /// simple strategy's ray walks (to `r + δ`, in whole voxels).
    min_along: f32,
    /// Largest `range − t` that updates (∞ when carving, `δ + v` without).
    max_along: f32,
    /// Whole cubes may be carved without projecting (constant ρ, carving on).
    bulk: bool,
    stamp: u16,
    /// The last block looked up: its index and position (`None`: full).
    cache: Option<([i32; 3], Option<usize>)>,
    /// Squared distance from the rig (metres²) from which
    /// [`Fuser::project_cell`] leaves voxels to the rays (∞: none).
    split2: f32,
}

impl<const S: usize> Fuser<'_, '_, S> {
    /// What the cube of voxel centres with centre `centre` (world, metres)
    /// and half-diagonal `radius` needs; `frame_max` is the largest touch
    /// limit of the frame.
    fn classify(&self, centre: [f32; 3], radius: f32, frame_max: f32) -> Class {
        let p = &self.proj;
        let o = p.origin;
        let c = p.to_rig([centre[0] - o[0], centre[1] - o[1], centre[2] - o[2]]);
        let tc = libm::sqrtf(dot3(c, c));
        let eps = 1e-4 * (tc + self.cfg.voxel_size);
        // A pixel ray within the cone measures `t` down to `|c|·cos s`.
        let t_lo = (tc - radius - eps) * (1.0 - self.cone2);
        let t_hi = tc + radius + eps;
        if t_lo > frame_max {
            return Class::Skip;
        }
        if tc <= radius * 1.001 + eps {
            return Class::Mixed(self.pyramid.all(), true);
        }
        let sin_a = radius / tc;
        let cos_a = libm::sqrtf(1.0 - sin_a * sin_a);
        let alpha = fast_atan2(sin_a, cos_a);
        let h = libm::sqrtf(c[0] * c[0] + c[2] * c[2]);
        let (col, row) = p.pixel_coords(c, h);
        // The pixels a voxel looks at: floor and floor + 1 of its row and column.
        let hs_row = alpha * p.ky + RECT_MARGIN;
        let last_row = (p.height - 1) as f32;
        let r_lo = floor_f32(row - hs_row);
        let r_hi = floor_f32(row + hs_row) + 1.0;
        if r_hi < 0.0 || r_lo > last_row {
            return Class::Skip;
        }
        let partial = r_lo < 0.0 || r_hi > last_row;
        let (r0, r1) = (r_lo.max(0.0) as usize, r_hi.min(last_row) as usize);
        // Longitude half-width of a spherical cap of radius α at latitude φc:
        // asin(sin α / cos(|φc| + α)).
        let cos_edge = (h * cos_a - c[1].abs() * sin_a) / tc;
        let w = p.width;
        let mut acc = [f32::INFINITY, f32::NEG_INFINITY];
        let full = cos_edge <= sin_a * 1.0001 || {
            let dl = fast_atan2(sin_a, libm::sqrtf(cos_edge * cos_edge - sin_a * sin_a));
            let hs_col = dl * p.kx + RECT_MARGIN;
            if 2.0 * hs_col + 3.0 >= w as f32 {
                true
            } else {
                let c_lo = floor_f32(col - hs_col) as i64;
                let c_hi = floor_f32(col + hs_col) as i64 + 1;
                let wi = w as i64;
                let a = c_lo.rem_euclid(wi) as usize;
                let b = c_hi.rem_euclid(wi) as usize;
                if a <= b {
                    self.pyramid.query(a, b, r0, r1, &mut acc);
                } else {
                    self.pyramid.query(a, w - 1, r0, r1, &mut acc);
                    self.pyramid.query(0, b, r0, r1, &mut acc);
                }
                false
            }
        };
        if full {
            self.pyramid.query(0, w - 1, r0, r1, &mut acc);
        }
        if t_lo > acc[1] {
            Class::Skip
        } else if self.bulk && !partial && t_hi <= acc[0] {
            Class::Carve
        } else {
            Class::Mixed(acc, partial)
        }
    }

    /// [`Fuser::classify`] from the limits `lim` of an enclosing cube (and
    /// whether its rectangle left the latitude band): `None` when they do
    /// not decide.
    #[inline]
    fn triage(&self, centre: [f32; 3], radius: f32, lim: [f32; 2], partial: bool) -> Option<Class> {
        let o = self.proj.origin;
        let c = [centre[0] - o[0], centre[1] - o[1], centre[2] - o[2]];
        let tc = libm::sqrtf(dot3(c, c));
        let eps = 1e-4 * (tc + self.cfg.voxel_size);
        if (tc - radius - eps) * (1.0 - self.cone2) > lim[1] {
            Some(Class::Skip)
        } else if self.bulk && !partial && tc + radius + eps <= lim[0] {
            Some(Class::Carve)
        } else {
            None
        }
    }

    /// Position of block `b` in the store, allocating it (through a
    /// one-block cache); `None` when the store is full
    /// ([`FullPolicy::SkipAndCount`], counted once per block).
    #[inline]
    fn block_pos(
        &mut self,
        b: [i32; 3],
        stats: &mut IntegrationStats,
    ) -> Result<Option<usize>, TsdfError> {
        if let Some((cb, p)) = self.cache {
            if cb == b {
                return Ok(p);
            }
        }
        let p = match self.store.find_or_insert(b) {
            Ok(p) => Some(p),
            Err(e) => {
                if self.cfg.full_policy == FullPolicy::Error {
                    return Err(e);
                }
                stats.blocks_hit_full += 1;
                None
            }
        };
        self.cache = Some((b, p));
        Ok(p)
    }

    /// Carves every voxel of the cube of `size` voxels a side at global
    /// voxel index `g0` (aligned: whole blocks, or inside one block):
    /// `+δ` with weight `max(bulk_min, bulk_fan/t²)`.
    fn carve_cell(
        &mut self,
        g0: [i32; 3],
        size: i32,
        stats: &mut IntegrationStats,
    ) -> Result<(), TsdfError> {
        let s = S as i32;
        let nb = (size + s - 1) / s;
        let m = size.min(s) as usize;
        let o = self.proj.origin;
        let (v, delta, cap, stamp) = (
            self.cfg.voxel_size,
            self.cfg.truncation,
            self.cfg.max_weight,
            self.stamp,
        );
        let (fan, f_min, min_t2) = (self.bulk_fan, self.bulk_min, self.min_t2);
        for bz in 0..nb {
            for by in 0..nb {
                for bx in 0..nb {
                    let g = [g0[0] + bx * s, g0[1] + by * s, g0[2] + bz * s];
                    let (b, l) = split_global::<S>(g);
                    let Some(pos) = self.block_pos(b, stats)? else {
                        stats.voxels_dropped += (m * m * m) as u64;
                        continue;
                    };
                    let epoch = self.store.epoch();
                    let Some(block) = self.store.block_mut(pos) else {
                        continue;
                    };
                    block.changed = epoch;
                    let x0 = [0, 1, 2].map(|k| (g[k] as f32 + 0.5) * v - o[k]);
                    // Far from the rig every voxel of the cube gets the floor
                    // weight `f_min`: `fan/t2 ≤ fan/t2_lo ≤ f_min` for every
                    // voxel (`t2_lo` a lower bound of their `t2`, division
                    // monotonic), the same values as the general loop
                    // without a division and a rounding per voxel.
                    let t2_lo: f32 = (0..3)
                        .map(|k| {
                            let (a, b) = (x0[k], x0[k] + (m - 1) as f32 * v);
                            if a <= 0.0 && b >= 0.0 {
                                0.0
                            } else {
                                let c = a.abs().min(b.abs());
                                c * c
                            }
                        })
                        .sum::<f32>()
                        .max(min_t2)
                        // Below every voxel's own (differently rounded) t2.
                        * (1.0 - 1e-5);
                    // Whole blocks and octants: one carve held for all
                    // their voxels (lazy free space), with the weight of
                    // the cube's centre (`f_min` for all of them far away).
                    if m == S || 2 * m == S {
                        let f = if fan / t2_lo <= f_min {
                            f_min
                        } else {
                            let h = 0.5 * (m - 1) as f32 * v;
                            let c = x0.map(|x| x + h);
                            carve_weight(c[0], c[1] * c[1] + c[2] * c[2], min_t2, fan, f_min)
                        };
                        let obs = round_count(f);
                        if m == S {
                            block.carve_all(delta, f, cap, obs, stamp);
                        } else {
                            block.carve_octant(Block::<S>::octant(l), delta, f, cap, obs, stamp);
                        }
                        stats.voxel_updates += (m * m * m) as u64;
                        stats.cells_carved += 1;
                        stats.blocks_carved_whole += 1;
                        continue;
                    }
                    if fan / t2_lo <= f_min {
                        let obs = round_count(f_min);
                        block.materialise();
                        for plane in &mut block.voxels[l[2]..l[2] + m] {
                            for row in &mut plane[l[1]..l[1] + m] {
                                for voxel in &mut row[l[0]..l[0] + m] {
                                    voxel.update(delta, f_min, cap, obs, stamp);
                                }
                            }
                        }
                        stats.voxel_updates += (m * m * m) as u64;
                        stats.cells_carved += 1;
                        continue;
                    }
                    block.materialise();
                    for (k, plane) in block.voxels[l[2]..l[2] + m].iter_mut().enumerate() {
                        let dz = x0[2] + k as f32 * v;
                        for (j, row) in plane[l[1]..l[1] + m].iter_mut().enumerate() {
                            let dy = x0[1] + j as f32 * v;
                            let ryz = dy * dy + dz * dz;
                            let row = &mut row[l[0]..l[0] + m];
                            let mut quads = row.chunks_exact_mut(4);
                            let mut i0 = 0usize;
                            for quad in &mut quads {
                                let f = carve_weights4(
                                    [0, 1, 2, 3].map(|q| x0[0] + (i0 + q) as f32 * v),
                                    ryz,
                                    min_t2,
                                    fan,
                                    f_min,
                                );
                                for (voxel, f) in quad.iter_mut().zip(f) {
                                    voxel.update(delta, f, cap, round_count(f), stamp);
                                }
                                i0 += 4;
                            }
                            for (k, voxel) in quads.into_remainder().iter_mut().enumerate() {
                                let dx = x0[0] + (i0 + k) as f32 * v;
                                let f = carve_weight(dx, ryz, min_t2, fan, f_min);
                                voxel.update(delta, f, cap, round_count(f), stamp);
                            }
                        }
                    }
                    stats.voxel_updates += (m * m * m) as u64;
                    stats.cells_carved += 1;
                }
            }
        }
        Ok(())
    }

    /// Updates the voxels of the cube of `size ≤ LEAF` voxels at `g0`
    /// (inside one block) from their pixels; `lim` is its `[min carve
    /// limit, max touch limit]` (metres) over its pixel rectangle
    /// ([`Fuser::classify`]): voxels beyond the touch limit are skipped and
    /// voxels (in the latitude band) within the carve limit carved as by
    /// [`Fuser::carve_cell`].
    ///
    /// Every other voxel is updated as the simple strategy's rays update it:
    /// by each pixel whose cone (half-angle `s`) holds its centre, among the
    /// four around its direction, with that pixel's distance
    /// (`t = ray·(X−O)`), drop-off weight, silhouette guard and `max(1,
    /// fan/t²)` weight factor; the updates are combined into one (the
    /// weighted mean of the distances, the sum of weights and observations).
    fn project_cell(
        &mut self,
        g0: [i32; 3],
        size: usize,
        lim: [f32; 2],
        stats: &mut IntegrationStats,
    ) -> Result<(), TsdfError> {
        if !(lim[1] >= 0.0) {
            return Ok(());
        }
        let cfg = self.cfg;
        let (v, delta) = (cfg.voxel_size, cfg.truncation);
        let touch = lim[1] * (1.0 + self.cone2) + 1e-4 * v;
        let touch2 = touch * touch;
        let carve2 = if self.bulk && lim[0] > 0.0 {
            lim[0] * lim[0]
        } else {
            -1.0
        };
        let p = &self.proj;
        let o = p.origin;
        let (w, h) = (p.width, p.height);
        let m = size.min(LEAF);
        let mut upd = [(0.0f32, 0.0f32, 0u16); LEAF * LEAF * LEAF];
        let mut n = 0u64;
        let mut negative = false;
        for k in 0..m {
            for j in 0..m {
                for i in 0..m {
                    let u = &mut upd[(k * m + j) * m + i];
                    u.1 = 0.0;
                    let g = [g0[0] + i as i32, g0[1] + j as i32, g0[2] + k as i32];
                    let cw = [0, 1, 2].map(|a| (g[a] as f32 + 0.5) * v - o[a]);
                    // The split by the world-frame distance, in the rays'
                    // operations (`(x² + y²) + z²`): each voxel goes to
                    // exactly one side.
                    if dot3(cw, cw) >= self.split2 {
                        continue;
                    }
                    let c = p.to_rig(cw);
                    let t2 = dot3(c, c);
                    if t2 > touch2 {
                        continue;
                    }
                    let hz2 = c[0] * c[0] + c[2] * c[2];
                    if t2 <= carve2 && c[1] * c[1] < p.tan_edge * hz2 {
                        let f = (self.bulk_fan / t2.max(self.min_t2)).max(self.bulk_min);
                        *u = (delta, f, round_count(f));
                        n += 1;
                        continue;
                    }
                    let (col, row) = p.pixel_coords(c, libm::sqrtf(hz2));
                    let (cf, rf) = (col as usize, floor_f32(row));
                    let cols = [wrap_column(cf, w), wrap_column(cf + 1, w)];
                    let (mut sw, mut swd, mut so) = (0.0f32, 0.0f32, 0u32);
                    for dr in 0..2 {
                        let rr = rf + dr as f32;
                        if !(rr >= 0.0 && rr < h as f32) {
                            continue;
                        }
                        let ri = rr as usize;
                        let [sp, cp] = self.rows[ri];
                        for &ci in &cols {
                            let [sl, cl] = self.columns[ci];
                            let ray = [cp * sl, sp, cp * cl];
                            let t = dot3(ray, c);
                            let tt = t * t;
                            if !(t > 0.0) || t2 - tt > self.cone2 * tt {
                                continue;
                            }
                            let px = &self.pixels[ri * w + ci];
                            let along = px.range - t;
                            let d = if along < px.band {
                                dot3(px.n, c) - px.q
                            } else {
                                along
                            };
                            if !(along >= self.min_along && along <= self.max_along)
                                || (d >= delta && t > px.carve_limit)
                            {
                                continue;
                            }
                            let f = (self.fan / tt.max(self.min_t2)).max(1.0);
                            let wt = dropoff_weight(d, px.rho * f, v, delta);
                            if wt > 0.0 {
                                sw += wt;
                                swd += wt * d.min(delta);
                                so += round_count(f) as u32;
                            }
                        }
                    }
                    if sw > 0.0 {
                        let d = swd / sw;
                        negative |= d < 0.0;
                        *u = (d, sw, so.min(u16::MAX as u32) as u16);
                        n += 1;
                    }
                }
            }
        }
        if n == 0 {
            return Ok(());
        }
        let (b, l) = split_global::<S>(g0);
        let Some(pos) = self.block_pos(b, stats)? else {
            stats.voxels_dropped += n;
            return Ok(());
        };
        let epoch = self.store.epoch();
        let Some(block) = self.store.block_mut(pos) else {
            return Ok(());
        };
        block.changed = epoch;
        block.materialise();
        block.surface |= negative;
        for (k, plane) in block.voxels[l[2]..l[2] + m].iter_mut().enumerate() {
            for (j, row) in plane[l[1]..l[1] + m].iter_mut().enumerate() {
                for (i, voxel) in row[l[0]..l[0] + m].iter_mut().enumerate() {
                    let (d, wt, obs) = upd[(k * m + j) * m + i];
                    if wt > 0.0 {
                        voxel.update(d, wt, cfg.max_weight, obs, self.stamp);
                    }
                }
            }
        }
        stats.voxel_updates += n;
        stats.cells_projected += 1;
        Ok(())
    }
}

impl<const S: usize> Integrator<S> for ProjectiveIntegrator<'_> {
    fn config(&self) -> &IntegratorConfig {
        &self.cfg
    }

    fn integrate(
        &mut self,
        store: &mut BlockStore<'_, S>,
        frame: &DepthFrame<'_>,
        rays: &RayTable<'_>,
        T_world_rig: &Se3,
    ) -> Result<IntegrationStats, TsdfError> {
        self.run(store, frame, rays, T_world_rig, false)
    }
}

impl ProjectiveIntegrator<'_> {
    /// One frame; `hybrid`: mixed leaf cubes are left to per-pixel rays
    /// (see [`HybridIntegrator`]) instead of being projected.
    fn run<const S: usize>(
        &mut self,
        store: &mut BlockStore<'_, S>,
        frame: &DepthFrame<'_>,
        rays: &RayTable<'_>,
        T_world_rig: &Se3,
        hybrid: bool,
    ) -> Result<IntegrationStats, TsdfError> {
        check_sizes(frame, rays)?;
        let (w, h) = (rays.width(), rays.height());
        let n = w * h;
        if self.pixels.len() < n {
            return Err(TsdfError::ScratchTooSmall {
                needed: n,
                provided: self.pixels.len(),
            });
        }
        let needed = Self::pyramid_len(w, h);
        if self.pyramid.len() < needed {
            return Err(TsdfError::ScratchTooSmall {
                needed,
                provided: self.pyramid.len(),
            });
        }
        let mut stats = IntegrationStats::default();
        if n == 0 {
            return Ok(stats);
        }
        let cfg = self.cfg;
        let geo = FrameGeometry::new(T_world_rig, frame);
        let (v, delta) = (cfg.voxel_size, cfg.truncation);
        let clearing = cfg.carve && cfg.clear_beyond_max;
        // Pass 1: every pixel's range if it is a valid surface point (the
        // neighbours of the normal estimate and of the silhouette guard), ∞
        // otherwise, in the pyramid's first level (its scratch until pass 3).
        let (level0, _) = self.pyramid.split_at_mut(n);
        for (i, (cell, &value)) in level0.iter_mut().zip(frame.values).enumerate() {
            let inv = geo.inv_a + geo.inv_b * value;
            let conf_ok = match frame.confidence {
                Some(c) => c.get(i).is_some_and(|&c| c >= cfg.min_confidence),
                None => true,
            };
            cell[0] = if inv.is_finite() && inv > 0.0 && conf_ok {
                let range = 1.0 / inv;
                if range >= cfg.min_ray_length && range <= cfg.max_ray_length {
                    range
                } else {
                    f32::INFINITY
                }
            } else {
                f32::INFINITY
            };
        }
        // Pass 2: what each pixel's ray would do, as the simple strategy
        // classifies it.
        let level0 = &*level0;
        for y in 0..h {
            let [sp, cp] = rays.rows()[y];
            for x in 0..w {
                let i = y * w + x;
                let px = &mut self.pixels[i];
                *px = ProjectivePixel::EMPTY;
                stats.pixels += 1;
                let inv = geo.inv_a + geo.inv_b * frame.values[i];
                if !inv.is_finite() || inv < 0.0 {
                    stats.skipped_invalid += 1;
                    continue;
                }
                if let Some(c) = frame.confidence {
                    if !(c[i] >= cfg.min_confidence) {
                        stats.skipped_confidence += 1;
                        continue;
                    }
                }
                let range = if inv > 0.0 { 1.0 / inv } else { f32::INFINITY };
                let guard = if cfg.carve {
                    let mut best = f32::INFINITY;
                    // Columns `x − R ..= x + R` (wrapping), in that order,
                    // without a division per neighbour.
                    let first = wrap_column(x + w - GUARD_RADIUS, w);
                    for yy in y.saturating_sub(GUARD_RADIUS)..(y + GUARD_RADIUS + 1).min(h) {
                        let row = &level0[yy * w..yy * w + w];
                        let mut xx = first;
                        for _ in 0..2 * GUARD_RADIUS + 1 {
                            if xx != x || yy != y {
                                best = best.min(row[xx][0]);
                            }
                            xx += 1;
                            if xx == w {
                                xx = 0;
                            }
                        }
                    }
                    best
                } else {
                    f32::INFINITY
                };
                if range > cfg.max_ray_length {
                    if clearing {
                        stats.clearing_rays += 1;
                        px.range = f32::INFINITY;
                        px.carve_limit = (guard - delta).min(cfg.max_ray_length);
                        px.guard = guard;
                        px.rho = cfg.weighting.rho(cfg.max_ray_length);
                    } else {
                        stats.skipped_far += 1;
                    }
                    continue;
                }
                if range < cfg.min_ray_length {
                    stats.skipped_short += 1;
                    continue;
                }
                stats.surface_rays += 1;
                let [sl, cl] = rays.columns()[x];
                let ray = [cp * sl, sp, cp * cl];
                px.range = range;
                px.carve_limit = guard - delta;
                px.guard = guard;
                px.rho = cfg.weighting.rho(range);
                if cfg.normal_correction {
                    let normal = normal_from(rays, (x, y), ray, range, |k| {
                        level0.get(k).map(|c| c[0]).filter(|r| r.is_finite())
                    });
                    if let Some(nv) = normal {
                        let nd = dot3(nv, ray);
                        if nd <= -MIN_INCIDENCE_COS {
                            px.n = nv;
                            px.q = range * nd;
                            px.band = (delta / -nd).min(4.0 * delta) + v;
                        }
                    }
                }
            }
        }
        // Pass 3: the pyramid. Per pixel: up to where it certainly carves
        // every voxel projecting into it (the band where `d < δ` may begin
        // at `range − max(band, δ)`), and up to where it may update anything.
        let max_along = if cfg.carve { f32::INFINITY } else { delta + v };
        let min_along = -(delta + v);
        let mut offsets = [0usize; MAX_LEVELS];
        let mut widths = [0usize; MAX_LEVELS];
        let mut heights = [0usize; MAX_LEVELS];
        let mut levels = 0;
        {
            let (mut lw, mut lh, mut off) = (w, h, 0);
            while levels < MAX_LEVELS {
                offsets[levels] = off;
                widths[levels] = lw;
                heights[levels] = lh;
                levels += 1;
                off += lw * lh;
                if lw <= 1 && lh <= 1 {
                    break;
                }
                lw = lw.div_ceil(2);
                lh = lh.div_ceil(2);
            }
        }
        for (cell, px) in self.pyramid[..n].iter_mut().zip(&self.pixels[..n]) {
            let carve = if cfg.carve {
                px.carve_limit
                    .min(px.range - if px.band > delta { px.band } else { delta })
            } else {
                f32::NEG_INFINITY
            };
            let touch = if px.range.is_finite() {
                px.range - min_along
            } else {
                px.carve_limit
            };
            *cell = [carve, touch];
        }
        for l in 1..levels {
            let (pw, ph, po) = (widths[l - 1], heights[l - 1], offsets[l - 1]);
            let (lw, lh, lo) = (widths[l], heights[l], offsets[l]);
            let (done, cur) = self.pyramid.split_at_mut(lo);
            for cy in 0..lh {
                for cx in 0..lw {
                    let mut acc = [f32::INFINITY, f32::NEG_INFINITY];
                    for py in (2 * cy)..(2 * cy + 2).min(ph) {
                        for pxx in (2 * cx)..(2 * cx + 2).min(pw) {
                            let c = done[po + py * pw + pxx];
                            acc[0] = acc[0].min(c[0]);
                            acc[1] = acc[1].max(c[1]);
                        }
                    }
                    cur[cy * lw + cx] = acc;
                }
            }
        }
        let stamp = store.next_stamp();
        let m = T_world_rig.rotation.matrix();
        let half = (h as f32 - 1.0) / 2.0;
        let max_lat = {
            // φmax from the last row's (sin φ, cos φ).
            let [s, c] = rays.rows()[h - 1];
            libm::atan2f(s, c)
        };
        let proj = Projection {
            r: [0, 1, 2].map(|i| [0, 1, 2].map(|j| m[(i, j)] as f32)),
            origin: geo.origin,
            width: w,
            height: h,
            kx: w as f32 / core::f32::consts::TAU,
            ky: if max_lat > 0.0 { half / max_lat } else { 0.0 },
            y0: half,
            tan_edge: {
                let edge = (half + 0.5) / (half / max_lat);
                if max_lat > 0.0 && edge < core::f32::consts::FRAC_PI_2 {
                    let t = libm::tanf(edge);
                    t * t
                } else {
                    f32::INFINITY
                }
            },
        };
        let alpha = rays.pixel_angle();
        let spread = pixel_spread(rays);
        let split = if hybrid {
            v / (HYBRID_SPLIT_PITCHES * alpha)
        } else {
            0.0
        };
        let mut fuser = Fuser::<S> {
            store,
            cfg,
            proj,
            pixels: &self.pixels[..n],
            columns: rays.columns(),
            rows: rays.rows(),
            pyramid: Pyramid {
                cells: &self.pyramid[..offsets[levels - 1] + 1],
                offsets,
                widths,
                levels,
            },
            cone2: spread * spread,
            fan: fan_out(v, spread),
            bulk_fan: v * v / (alpha * alpha).max(f32::MIN_POSITIVE),
            bulk_min: core::f32::consts::PI * spread * spread
                / (alpha * alpha).max(f32::MIN_POSITIVE),
            min_t2: 0.25 * v * v,
            min_along,
            max_along,
            bulk: cfg.carve && cfg.weighting == Weighting::Constant,
            stamp,
            cache: None,
            split2: if hybrid { split * split } else { f32::INFINITY },
        };
        let frame_max = fuser.pyramid.all()[1];
        if !(frame_max >= 0.0) {
            return Ok(stats);
        }
        // Pass 4: the octree descent over the cubes of voxels within reach.
        let top = (S as i32) << TOP_LEVEL;
        let reach = frame_max * (1.0 + fuser.cone2) + top as f32 * v;
        let o = geo.origin;
        let lo = o.map(|c| libm::floorf((c - reach) / (top as f32 * v)) as i32 * top);
        let hi = o.map(|c| libm::floorf((c + reach) / v) as i32);
        let mut stack = [([0i32; 3], 0i32, [0.0f32; 2], true); 8 * MAX_DEPTH + 1];
        let all = fuser.pyramid.all();
        let mut z = lo[2];
        while z <= hi[2] {
            let mut yb = lo[1];
            while yb <= hi[1] {
                let mut xb = lo[0];
                while xb <= hi[0] {
                    stack[0] = ([xb, yb, z], top, all, true);
                    let mut len = 1;
                    while len > 0 {
                        len -= 1;
                        let (g, size, lim, partial) = stack[len];
                        let centre = [0, 1, 2].map(|k| (g[k] as f32 + 0.5 * size as f32) * v);
                        let radius = 0.5 * 1.732_051 * (size - 1) as f32 * v;
                        // The parent's limits hold for its children (their
                        // rectangles lie inside its own): decide without
                        // projecting when they suffice.
                        let class = match fuser.triage(centre, radius, lim, partial) {
                            Some(c) => c,
                            None => fuser.classify(centre, radius, frame_max),
                        };
                        match class {
                            Class::Skip => {}
                            Class::Carve => fuser.carve_cell(g, size, &mut stats)?,
                            Class::Mixed(lim, _) if hybrid && size as usize <= HYBRID_LEAF => {
                                // A voxel of it may lie nearer than the split
                                // (a voxel's margin for the roundings; the
                                // voxels themselves are split exactly).
                                let d = [0, 1, 2].map(|k| centre[k] - o[k]);
                                if libm::sqrtf(dot3(d, d)) - radius < split + v {
                                    fuser.project_cell(g, size as usize, lim, &mut stats)?
                                }
                            }
                            Class::Mixed(lim, _) if !hybrid && size as usize <= LEAF => {
                                fuser.project_cell(g, size as usize, lim, &mut stats)?
                            }
                            Class::Mixed(lim, partial) => {
                                let hs = size / 2;
                                // Pushed in reverse so that they pop in z, y, x order.
                                for q in (0..8).rev() {
                                    stack[len] = (
                                        [
                                            g[0] + (q & 1) * hs,
                                            g[1] + ((q >> 1) & 1) * hs,
                                            g[2] + ((q >> 2) & 1) * hs,
                                        ],
                                        hs,
                                        lim,
                                        partial,
                                    );
                                    len += 1;
                                }
                            }
                        }
                    }
                    xb += top;
                }
                yb += top;
            }
            z += top;
        }
        if hybrid {
            // Pass 5: a ray per pixel (the fast strategy's update and fast
            // carving) for what the descent left: the voxels of the
            // truncation bands and the mixed cubes from the split distance
            // on. A ray stops after `carving_stop_after`
            // carving updates in a row meeting voxels already updated in
            // this frame, in particular soon after it enters a cube carved
            // whole.
            let rcfg = with_fast_stop(cfg);
            let store = fuser.store;
            let mut caster = RayCaster::new(store, &rcfg, stamp, spread);
            let ray_floor = caster.leave_near(split);
            for x0 in (0..w).step_by(STRIP_WIDTH) {
                let x1 = (x0 + STRIP_WIDTH).min(w);
                for (y, &[sp, cp]) in rays.rows().iter().enumerate() {
                    for x in x0..x1 {
                        let px = &self.pixels[y * w + x];
                        // No ray for a pixel that updates nothing, or whose
                        // walk (to `range + δ`) would end before the rays'
                        // floor: its voxels were all projected.
                        if px.range == f32::NEG_INFINITY || px.range + delta < ray_floor {
                            continue;
                        }
                        let [sl, cl] = rays.columns()[x];
                        let dir = geo.rotate([cp * sl, sp, cp * cl]);
                        if px.range == f32::INFINITY {
                            caster.cast(
                                geo.origin,
                                dir,
                                cfg.max_ray_length,
                                None,
                                spread,
                                px.guard,
                                true,
                                1,
                                &mut stats,
                            )?;
                        } else {
                            let normal = (px.band > f32::NEG_INFINITY).then(|| geo.rotate(px.n));
                            caster.cast(
                                geo.origin, dir, px.range, normal, spread, px.guard, false, 1,
                                &mut stats,
                            )?;
                        }
                    }
                }
            }
        }
        Ok(stats)
    }
}

/// The hybrid strategy: the projective strategy's bulk carving of whole
/// cubes, then one ray per pixel for the rest (world frame, metres).
///
/// Per frame: passes 1–4 of [`ProjectiveIntegrator`] (pixel decoding, the
/// min/max pyramid, the octree descent) carve every cube that every pixel
/// covering it certainly carves (`+δ`, weight `max(π s²/α², v²/(α² t²))`
/// per voxel, as there) and skip cubes no pixel reaches. The mixed leaf
/// cubes are split at the distance `T = v/(2α)` from the rig, where a
/// voxel spans two pixel pitches: their voxels nearer than `T` are
/// projected as in the projective strategy (cheaper than the four or more
/// rays that cross each of them there, most missing its centre by more
/// than their cone), the rest are left to the rays. Then every valid pixel
/// casts its ray as in [`FastIntegrator`](super::FastIntegrator) (from
/// `r + δ` back towards the rig, the same distance, drop-off, cones,
/// silhouette guard, tangent plane; the truncation band is never skipped),
/// updating only voxels at `|X−O| ≥ T` and walking no nearer than `T − 2v`,
/// with fast carving ([`IntegratorConfig::carving_stop_after`],
/// [`FAST_STOP_AFTER`](super::FAST_STOP_AFTER) when 0): a ray stops after
/// that many carving updates in a row (voxels in its cone) that meet voxels
/// already updated in this frame, so it ends soon after its cone meets a
/// cube carved whole. No super-rays. (Counting the voxels outside the cone
/// too stops rays sooner but left voxels uncarved: the watertight and
/// carving tests failed. A stop count of 2 left 21 of 8853 sphere edges
/// open.)
///
/// Cost (`omnislam bench tsdf --frames 6 --voxels 0.15`, street canyon,
/// one core, a noisy 2-core Zen 4 VM, interleaved runs): 87–122 ms per
/// frame (median ~98) against 105–159 ms (median ~124) before the split,
/// and about 200 ms for the fast strategy; ~2.0 M ray steps from the ~65 k
/// pixels whose walk reaches the split (4.5 M steps from all 102 k pixels
/// before it, half of them carving steps near the rig whose cone held no
/// voxel centre) and ~2.8 M voxels carved in bulk per frame. Still far from
/// the 25 ms.
///
/// What differs from the fast strategy: voxels in bulk-carved cubes get the
/// projective strategy's expected carving weight (not a single ray's),
/// voxels of the mixed cubes nearer than `T` the projective strategy's
/// combined update of their pixels, and farther ones in the mixed cubes are
/// carved by the first ray reaching them in the frame, as in the fast
/// strategy. With [`Weighting::InverseSquare`] nothing is carved in bulk
/// (every voxel from `T` on is left to the rays). Deterministic (fixed
/// cube, then pixel order). A full store is handled as by both parents
/// (`blocks_hit_full` for the cubes, `rays_hit_full` for the rays,
/// `voxels_dropped` for both).
pub struct HybridIntegrator<'m>(ProjectiveIntegrator<'m>);

impl<'m> HybridIntegrator<'m> {
    /// A hybrid integrator with `cfg` (validated) over the same caller
    /// storage as [`ProjectiveIntegrator::new`] (`pixels` of
    /// [`ProjectiveIntegrator::pixels_len`], `pyramid` of
    /// [`ProjectiveIntegrator::pyramid_len`] elements).
    pub fn new(
        cfg: IntegratorConfig,
        pixels: &'m mut [ProjectivePixel],
        pyramid: &'m mut [[f32; 2]],
    ) -> Result<Self, TsdfError> {
        ProjectiveIntegrator::new(cfg, pixels, pyramid).map(Self)
    }
}

impl<const S: usize> Integrator<S> for HybridIntegrator<'_> {
    fn config(&self) -> &IntegratorConfig {
        &self.0.cfg
    }

    fn integrate(
        &mut self,
        store: &mut BlockStore<'_, S>,
        frame: &DepthFrame<'_>,
        rays: &RayTable<'_>,
        T_world_rig: &Se3,
    ) -> Result<IntegrationStats, TsdfError> {
        self.0.run(store, frame, rays, T_world_rig, true)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fast_atan2_is_accurate() {
        let mut worst = 0.0f64;
        for i in 0..2000 {
            let a = i as f64 * core::f64::consts::TAU / 2000.0 - core::f64::consts::PI + 1e-4;
            for r in [1e-3, 1.0, 37.0] {
                let (y, x) = (r * libm::sin(a), r * libm::cos(a));
                let e = (fast_atan2(y as f32, x as f32) as f64 - libm::atan2(y, x)).abs();
                worst = worst.max(e);
            }
        }
        assert!(worst < 2e-5, "{worst}");
        assert_eq!(fast_atan2(0.0, 0.0), 0.0);
    }

    #[test]
    fn pyramid_len_counts_every_level() {
        assert_eq!(ProjectiveIntegrator::pyramid_len(1, 1), 1);
        assert_eq!(ProjectiveIntegrator::pyramid_len(4, 2), 8 + 2 + 1);
        assert_eq!(ProjectiveIntegrator::pyramid_len(5, 3), 15 + 6 + 2 + 1);
    }
}
