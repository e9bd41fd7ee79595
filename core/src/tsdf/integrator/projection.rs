//! Voxels projected into the depth map (Voxblox's "projective"
//! integrator idea), the machinery of the hybrid strategy's descent: the
//! pixels' summary ([`ProjectivePixel`]), the min/max pyramid, and the
//! classification, bulk (lazy) carving and per-voxel projection of cubes
//! of voxels ([`Fuser`]).

use super::{dot3, fan_out, pixel_spread, round_count, wrap_column, IntegrationStats};
use crate::math::{floor_f32, Se3};
use crate::tsdf::block::{split_global, Block};
use crate::tsdf::block_store::BlockStore;
use crate::tsdf::config::{FullPolicy, IntegratorConfig, Weighting};
use crate::tsdf::error::TsdfError;
use crate::tsdf::frame::RayTable;
use crate::tsdf::weight::dropoff_weight;

/// What one pixel tells the voxels that project into it (rig frame,
/// metres): caller storage of [`HybridIntegrator`](super::HybridIntegrator), one per pixel
/// (fill a slice with [`ProjectivePixel::EMPTY`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ProjectivePixel {
    /// Range of the surface point (metres); `+∞` for a clearing pixel,
    /// `−∞` for a pixel that updates nothing.
    pub(super) range: f32,
    /// Distance from the rig (metres) beyond which the pixel carves nothing
    /// (the silhouette guard `guard − δ`, for clearing pixels also the
    /// maximum ray length).
    pub(super) carve_limit: f32,
    /// The silhouette guard (metres): the nearest range among the
    /// neighbouring pixels, `∞` when none (the hybrid strategy's rays).
    pub(super) guard: f32,
    /// The tangent plane's distance is used while `range − t < band`
    /// (metres; `−∞`: never).
    pub(super) band: f32,
    /// `range · (n·ray)`: the plane distance is `n·(X−O) − q`.
    pub(super) q: f32,
    /// Unit surface normal (rig frame, facing the rig).
    pub(super) n: [f32; 3],
    /// The pixel's weight ρ.
    pub(super) rho: f32,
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

    /// Along-ray distance (metres, `range − t`) in front of the surface
    /// beyond which the pixel's voxels are certainly carving updates, the
    /// truncation band `max(band, δ)` for truncation `delta` (what the
    /// pyramid's carve limit allows for): with bulk carving the hybrid
    /// strategy's rays walk only nearer the surface than this.
    #[inline(always)]
    pub(super) fn carve_from(&self, delta: f32) -> f32 {
        if self.band > delta {
            self.band
        } else {
            delta
        }
    }
}

/// Most pyramid levels (a 2³²-pixel side).
pub(super) const MAX_LEVELS: usize = 33;

/// Levels of the octree descent: the top cubes are `2^TOP_LEVEL` blocks a side.
pub(super) const TOP_LEVEL: u32 = 3;

/// Side (voxels) of the smallest cubes of the descent, which
/// [`Fuser::project_cell`] updates voxel by voxel.
pub(super) const LEAF: usize = 4;

/// Side (voxels) of the smallest cubes of the hybrid strategy's descent
/// (mixed ones are projected or left to the rays). 2 carves closer to the
/// surfaces (25 % fewer ray steps on `bench tsdf`) but classifying the many
/// more cubes costs more than it saves (with the split: 18 % more
/// instructions in all, cachegrind `--frames 3`; before it ~10 % slower).
pub(super) const HYBRID_LEAF: usize = LEAF;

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
pub(super) const HYBRID_SPLIT_PITCHES: f32 = 2.0;

/// Most halvings from a top cube down to a leaf (blocks of up to 64 voxels a side).
pub(super) const MAX_DEPTH: usize = TOP_LEVEL as usize + 6;

/// Pixels added to each side of a cube's projected rectangle: covers the
/// approximation error of the angles (~0.002 pixel).
const RECT_MARGIN: f32 = 0.05;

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
pub(super) enum Class {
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
pub(super) struct Projection {
    /// `R_world_rig` rows.
    pub(super) r: [[f32; 3]; 3],
    pub(super) origin: [f32; 3],
    pub(super) width: usize,
    pub(super) height: usize,
    /// Columns per radian of longitude, `W/2π`.
    pub(super) kx: f32,
    /// Rows per radian of latitude, `((H−1)/2)/φmax`.
    pub(super) ky: f32,
    /// Row of latitude 0, `(H−1)/2`.
    pub(super) y0: f32,
    /// `tan²` of the latitude where the band of rows ends (half a row
    /// beyond the last row's): a direction `(x, y, z)` is inside when
    /// `y² < tan_edge·(x² + z²)`.
    pub(super) tan_edge: f32,
}

impl Projection {
    /// `R_world_rigᵀ · v`: a world vector in the rig frame.
    #[inline(always)]
    pub(super) fn to_rig(&self, v: [f32; 3]) -> [f32; 3] {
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
    pub(super) fn pixel_coords(&self, c: [f32; 3], h: f32) -> (f32, f32) {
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
pub(super) struct Pyramid<'p> {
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
    pub(super) fn all(&self) -> [f32; 2] {
        self.cells[self.offsets[self.levels - 1]]
    }
}

/// The constants of one frame's four-pixel voxel update ([`pixel_sums`]).
#[derive(Clone, Copy, Debug)]
pub(super) struct VoxelUpdate {
    /// Squared tangent of the cone a pixel's ray must pass a voxel within.
    pub(super) cone2: f32,
    /// Range of the distance along the ray, behind (negative) and in front
    /// of the surface, that a pixel updates (metres).
    pub(super) min_along: f32,
    /// See `min_along`.
    pub(super) max_along: f32,
    /// Fan-out numerator: a voxel at range `t` stands for `fan / t²` rays.
    pub(super) fan: f32,
    /// Smallest `t²` the fan-out divides by.
    pub(super) min_t2: f32,
    /// Voxel edge (metres).
    pub(super) voxel: f32,
    /// Truncation distance δ (metres).
    pub(super) truncation: f32,
}

/// The weighted sums `(Σ w, Σ w · min(d, δ), Σ observations)` that the (up
/// to) four pixels around `(col, row)`, the projection of the voxel centre
/// `c` (rig frame, `t2 = |c|²`), give the voxel: those whose ray passes it
/// within the cone, whose surface band or free space reaches it and that
/// may carve it. One function for the hybrid strategy's near cells and the
/// projective strategy, the Vulkan integration's twin, whose shader repeats
/// these operations in this order (the twin's parity is bit for bit).
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub(super) fn pixel_sums(
    k: &VoxelUpdate,
    c: [f32; 3],
    t2: f32,
    col: f32,
    row: f32,
    pixels: &[ProjectivePixel],
    columns: &[[f32; 2]],
    rows: &[[f32; 2]],
) -> (f32, f32, u32) {
    let (w, h) = (columns.len(), rows.len());
    let delta = k.truncation;
    let (cf, rf) = (col as usize, floor_f32(row));
    let cols = [wrap_column(cf, w), wrap_column(cf + 1, w)];
    let (mut sw, mut swd, mut so) = (0.0f32, 0.0f32, 0u32);
    for dr in 0..2 {
        let rr = rf + dr as f32;
        if !(rr >= 0.0 && rr < h as f32) {
            continue;
        }
        let ri = rr as usize;
        let Some(&[sp, cp]) = rows.get(ri) else {
            continue;
        };
        for &ci in &cols {
            let (Some(&[sl, cl]), Some(px)) = (columns.get(ci), pixels.get(ri * w + ci)) else {
                continue;
            };
            let ray = [cp * sl, sp, cp * cl];
            let t = dot3(ray, c);
            let tt = t * t;
            if !(t > 0.0) || t2 - tt > k.cone2 * tt {
                continue;
            }
            let along = px.range - t;
            let d = if along < px.band {
                dot3(px.n, c) - px.q
            } else {
                along
            };
            if !(along >= k.min_along && along <= k.max_along) || (d >= delta && t > px.carve_limit)
            {
                continue;
            }
            let f = k.fan / if tt > k.min_t2 { tt } else { k.min_t2 };
            let f = if f > 1.0 { f } else { 1.0 };
            let wt = dropoff_weight(d, px.rho * f, k.voxel, delta);
            if wt > 0.0 {
                sw += wt;
                swd += wt * if d < delta { d } else { delta };
                so += round_count(f) as u32;
            }
        }
    }
    (sw, swd, so)
}

/// The voxels of one frame: classification, carving and per-voxel updates.
pub(super) struct Fuser<'f, 'a, const S: usize> {
    pub(super) store: &'f mut BlockStore<'a, S>,
    pub(super) cfg: IntegratorConfig,
    pub(super) proj: Projection,
    pub(super) pixels: &'f [ProjectivePixel],
    /// Per column `(sin λ, cos λ)`, per row `(sin φ, cos φ)` (the ray table).
    pub(super) columns: &'f [[f32; 2]],
    pub(super) rows: &'f [[f32; 2]],
    pub(super) pyramid: Pyramid<'f>,
    /// Squared half-angle `s²` of a pixel's cone ([`pixel_spread`]).
    pub(super) cone2: f32,
    /// `v²/(π·s²)`: a pixel's update at distance `t` counts for
    /// `max(1, fan/t²)` rays, as in the simple strategy.
    pub(super) fan: f32,
    /// `v²/α²` and `π·s²/α²`: the weight of a carving update of a whole
    /// cube, `max(bulk_min, bulk_fan/t²)`, the expected sum over the pixel
    /// cones that hold a voxel centre (α the pixel pitch).
    pub(super) bulk_fan: f32,
    pub(super) bulk_min: f32,
    /// Smallest `t²` used for the weights (keeps them finite at the rig).
    pub(super) min_t2: f32,
    /// Smallest `range − t` that updates: `−(δ + v)`, the far end of the
    /// simple strategy's ray walks (to `r + δ`, in whole voxels).
    pub(super) min_along: f32,
    /// Largest `range − t` that updates (∞ when carving, `δ + v` without).
    pub(super) max_along: f32,
    /// Whole cubes may be carved without projecting (constant ρ, carving on).
    pub(super) bulk: bool,
    pub(super) stamp: u16,
    /// The last block looked up: its index and position (`None`: full).
    pub(super) cache: Option<([i32; 3], Option<usize>)>,
    /// Squared distance from the rig (metres²) from which
    /// [`Fuser::project_cell`] leaves voxels to the rays (∞: none).
    pub(super) split2: f32,
}

impl<const S: usize> Fuser<'_, '_, S> {
    /// What the cube of voxel centres with centre `centre` (world, metres)
    /// and half-diagonal `radius` needs; `frame_max` is the largest touch
    /// limit of the frame.
    pub(super) fn classify(&self, centre: [f32; 3], radius: f32, frame_max: f32) -> Class {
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
    pub(super) fn triage(
        &self,
        centre: [f32; 3],
        radius: f32,
        lim: [f32; 2],
        partial: bool,
    ) -> Option<Class> {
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
    pub(super) fn carve_cell(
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
    pub(super) fn project_cell(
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
        let update = VoxelUpdate {
            cone2: self.cone2,
            min_along: self.min_along,
            max_along: self.max_along,
            fan: self.fan,
            min_t2: self.min_t2,
            voxel: cfg.voxel_size,
            truncation: cfg.truncation,
        };
        let touch = lim[1] * (1.0 + self.cone2) + 1e-4 * v;
        let touch2 = touch * touch;
        let carve2 = if self.bulk && lim[0] > 0.0 {
            lim[0] * lim[0]
        } else {
            -1.0
        };
        let p = &self.proj;
        let o = p.origin;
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
                    let (sw, swd, so) = pixel_sums(
                        &update,
                        c,
                        t2,
                        col,
                        row,
                        self.pixels,
                        self.columns,
                        self.rows,
                    );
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

    /// Carves, voxel by voxel, the voxels of the mixed cube of `size ≤
    /// LEAF` voxels at `g0` (inside one block) that lie beyond the split
    /// (`|X−O|² ≥ split²`) and within its carve limit `lim[0]` (metres, the
    /// smallest over its pixel rectangle, see [`Fuser::classify`]), in the
    /// latitude band: every pixel that can see such a voxel carves it, so
    /// it is carved as by [`Fuser::carve_cell`] (`+δ`, weight
    /// `max(bulk_min, bulk_fan/t²)`). Only with bulk carving (constant ρ,
    /// carving on); the hybrid strategy's rays then walk only their
    /// truncation bands ([`ProjectivePixel::carve_from`]), and the other
    /// voxels of the cube are not carved in this frame.
    pub(super) fn carve_far_cell(
        &mut self,
        g0: [i32; 3],
        size: usize,
        lim: [f32; 2],
        stats: &mut IntegrationStats,
    ) -> Result<(), TsdfError> {
        if !(self.bulk && lim[0] > 0.0) {
            return Ok(());
        }
        let cfg = self.cfg;
        let (v, delta) = (cfg.voxel_size, cfg.truncation);
        let carve2 = lim[0] * lim[0];
        let p = &self.proj;
        let o = p.origin;
        let m = size.min(LEAF);
        let mut upd = [(0.0f32, 0u16); LEAF * LEAF * LEAF];
        let mut n = 0u64;
        for k in 0..m {
            for j in 0..m {
                for i in 0..m {
                    let u = &mut upd[(k * m + j) * m + i];
                    u.0 = 0.0;
                    let g = [g0[0] + i as i32, g0[1] + j as i32, g0[2] + k as i32];
                    let cw = [0, 1, 2].map(|a| (g[a] as f32 + 0.5) * v - o[a]);
                    // The other side of `project_cell`'s split, in the same
                    // operations: each voxel goes to exactly one side.
                    if dot3(cw, cw) < self.split2 {
                        continue;
                    }
                    let c = p.to_rig(cw);
                    let t2 = dot3(c, c);
                    if t2 <= carve2 && c[1] * c[1] < p.tan_edge * (c[0] * c[0] + c[2] * c[2]) {
                        let f = (self.bulk_fan / t2.max(self.min_t2)).max(self.bulk_min);
                        *u = (f, round_count(f));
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
        if 2 * m <= S {
            block.materialise_octant(Block::<S>::octant(l));
        } else {
            block.materialise();
        }
        for (k, plane) in block.voxels[l[2]..l[2] + m].iter_mut().enumerate() {
            for (j, row) in plane[l[1]..l[1] + m].iter_mut().enumerate() {
                for (i, voxel) in row[l[0]..l[0] + m].iter_mut().enumerate() {
                    let (wt, obs) = upd[(k * m + j) * m + i];
                    if wt > 0.0 {
                        voxel.update(delta, wt, cfg.max_weight, obs, self.stamp);
                    }
                }
            }
        }
        stats.voxel_updates += n;
        stats.cells_projected += 1;
        Ok(())
    }
}

/// Where the levels of a [`Pyramid`] lie in its slice, and the along-ray
/// limits its touch limits were built with (see [`Fuser::min_along`]).
pub(super) struct Layout {
    pub(super) offsets: [usize; MAX_LEVELS],
    pub(super) widths: [usize; MAX_LEVELS],
    pub(super) levels: usize,
    pub(super) min_along: f32,
    pub(super) max_along: f32,
}

impl Projection {
    /// The projection of a frame taken at `T_world_rig` (rig at `origin`,
    /// world frame, metres) onto the grid of `rays`.
    pub(super) fn new(T_world_rig: &Se3, origin: [f32; 3], rays: &RayTable<'_>) -> Self {
        let (w, h) = (rays.width(), rays.height());
        let m = T_world_rig.rotation.matrix();
        let half = (h as f32 - 1.0) / 2.0;
        let max_lat = {
            // φmax from the last row's (sin φ, cos φ).
            let [s, c] = rays.rows()[h - 1];
            libm::atan2f(s, c)
        };
        Projection {
            r: [0, 1, 2].map(|i| [0, 1, 2].map(|j| m[(i, j)] as f32)),
            origin,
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
        }
    }
}

impl<'f, 'a, const S: usize> Fuser<'f, 'a, S> {
    /// The fuser of one frame (`stamp`) over `store`, with the frame's
    /// decoded `pixels`, its `pyramid` (laid out as `layout`) and the
    /// distance `split` (metres) from which mixed cubes are left to rays.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn new(
        store: &'f mut BlockStore<'a, S>,
        cfg: IntegratorConfig,
        proj: Projection,
        pixels: &'f [ProjectivePixel],
        rays: &'f RayTable<'_>,
        pyramid: &'f [[f32; 2]],
        layout: Layout,
        stamp: u16,
        split: f32,
    ) -> Self {
        let v = cfg.voxel_size;
        let alpha = rays.pixel_angle();
        let spread = pixel_spread(rays);
        let Layout {
            offsets,
            widths,
            levels,
            min_along,
            max_along,
        } = layout;
        Fuser {
            store,
            cfg,
            proj,
            pixels,
            columns: rays.columns(),
            rows: rays.rows(),
            pyramid: Pyramid {
                cells: &pyramid[..offsets[levels - 1] + 1],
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
            split2: split * split,
        }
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
}
