//! A uniform 2-D grid over the ground plane (x, z) that lists, per cell, the
//! bounded objects whose footprint overlaps it. Street and room scenes are
//! 2.5-D, so walking cells along a ray's footprint (Amanatides–Woo) finds
//! the first hit after testing a handful of objects.

use super::noise::floor_i32;
use super::shape::{fmax, fmin, vmax, vmin, Ray};
use glam::{Vec3, Vec4};

/// Cells over `[min.x, min.x + nx·cell] × [min.z, min.z + nz·cell]`, with
/// the objects' vertical extent `[min.y, max.y]`.
#[derive(Clone, Debug)]
pub struct Grid {
    min: Vec3,
    max: Vec3,
    cell: f32,
    nx: usize,
    nz: usize,
    /// `starts[c]..starts[c + 1]` indexes `items` for cell `c = iz·nx + ix`.
    starts: Vec<u32>,
    /// Per cell, the smallest `y` (the highest point, y down) of its objects;
    /// a ray segment that stays above it skips the cell.
    tops: Vec<f32>,
    items: Vec<u32>,
}

impl Grid {
    /// Builds the grid of cell size `cell` (metres) over the given bounds,
    /// one `(min, max)` per object (`None`: not in the grid).
    pub fn build(bounds: &[Option<(Vec3, Vec3)>], cell: f32) -> Self {
        let mut min = Vec3::splat(f32::INFINITY);
        let mut max = Vec3::splat(f32::NEG_INFINITY);
        for (lo, hi) in bounds.iter().flatten() {
            min = min.min(*lo);
            max = max.max(*hi);
        }
        if !(min.x <= max.x) {
            return Self {
                min: Vec3::ZERO,
                max: Vec3::ZERO,
                cell,
                nx: 0,
                nz: 0,
                starts: vec![0],
                items: Vec::new(),
                tops: Vec::new(),
            };
        }
        // A small margin keeps surfaces off the grid boundary.
        min -= Vec3::splat(0.01);
        max += Vec3::splat(0.01);
        let nx = (((max.x - min.x) / cell).ceil() as usize).max(1);
        let nz = (((max.z - min.z) / cell).ceil() as usize).max(1);
        max.x = min.x + nx as f32 * cell;
        max.z = min.z + nz as f32 * cell;
        let cell_range = |lo: f32, hi: f32, origin: f32, n: usize| {
            let a = (((lo - origin) / cell).floor().max(0.0) as usize).min(n - 1);
            let b = (((hi - origin) / cell).floor().max(0.0) as usize).min(n - 1);
            a..=b
        };
        let mut lists: Vec<Vec<u32>> = vec![Vec::new(); nx * nz];
        let mut tops = vec![f32::INFINITY; nx * nz];
        for (i, b) in bounds.iter().enumerate() {
            if let Some((lo, hi)) = b {
                for iz in cell_range(lo.z, hi.z, min.z, nz) {
                    for ix in cell_range(lo.x, hi.x, min.x, nx) {
                        lists[iz * nx + ix].push(i as u32);
                        tops[iz * nx + ix] = tops[iz * nx + ix].min(lo.y - 0.01);
                    }
                }
            }
        }
        let mut starts = Vec::with_capacity(nx * nz + 1);
        let mut items = Vec::new();
        starts.push(0);
        for l in &lists {
            items.extend_from_slice(l);
            starts.push(items.len() as u32);
        }
        Self {
            min,
            max,
            cell,
            nx,
            nz,
            starts,
            items,
            tops,
        }
    }

    /// The walk's state before its first cell: `None` when the ray misses
    /// the grid within `(tmin, tmax)`.
    #[inline]
    fn start(&self, ray: &Ray, tmin: f32, tmax: f32) -> Option<WalkState> {
        if self.nx == 0 {
            return None;
        }
        let t0 = (self.min - ray.origin) * ray.inv_dir;
        let t1 = (self.max - ray.origin) * ray.inv_dir;
        let tn = vmin(t0, t1);
        let tf = vmax(t0, t1);
        let enter = fmax(fmax(fmax(tn.x, tn.y), tn.z), tmin);
        let exit = fmin(fmin(fmin(tf.x, tf.y), tf.z), tmax);
        if !(enter < exit) {
            return None;
        }
        let p = ray.at(enter);
        let inv_cell = 1.0 / self.cell;
        // `max(0)` then `min(n − 1)`: a point on the far boundary (or a
        // rounding step outside) stays in the grid.
        let ix = floor_i32((p.x - self.min.x) * inv_cell).clamp(0, self.nx as i32 - 1);
        let iz = floor_i32((p.z - self.min.z) * inv_cell).clamp(0, self.nz as i32 - 1);
        let (dx, dz) = (ray.dir.x, ray.dir.z);
        let next_x = if dx != 0.0 {
            let edge = self.min.x + (ix + i32::from(dx > 0.0)) as f32 * self.cell;
            (edge - ray.origin.x) * ray.inv_dir.x
        } else {
            f32::INFINITY
        };
        let next_z = if dz != 0.0 {
            let edge = self.min.z + (iz + i32::from(dz > 0.0)) as f32 * self.cell;
            (edge - ray.origin.z) * ray.inv_dir.z
        } else {
            f32::INFINITY
        };
        Some(WalkState {
            ix,
            iz,
            step_x: if dx > 0.0 { 1 } else { -1 },
            step_z: if dz > 0.0 { 1 } else { -1 },
            next_x,
            next_z,
            delta_x: (self.cell * ray.inv_dir.x).abs(),
            delta_z: (self.cell * ray.inv_dir.z).abs(),
            t_in: enter,
            exit,
        })
    }

    /// The objects of cell `(ix, iz)` (in the grid) and the cell's top.
    #[inline(always)]
    fn cell(&self, ix: i32, iz: i32) -> (&[u32], f32) {
        let c = iz as usize * self.nx + ix as usize;
        debug_assert!(c < self.tops.len());
        // SAFETY: the walks keep 0 ≤ ix < nx and 0 ≤ iz < nz, so
        // c < nx·nz = tops.len() = starts.len() − 1, and `starts` holds
        // non-decreasing offsets into `items` (see `build`).
        unsafe {
            let a = *self.starts.get_unchecked(c) as usize;
            let b = *self.starts.get_unchecked(c + 1) as usize;
            (self.items.get_unchecked(a..b), *self.tops.get_unchecked(c))
        }
    }

    /// Runs the walk of one ray from `st` (see [`Grid::walk`]).
    #[inline]
    fn run(
        &self,
        ray: &Ray,
        mut st: WalkState,
        mut best: f32,
        mut visit: impl FnMut(&[u32]) -> f32,
    ) {
        let (nx, nz) = (self.nx as i32, self.nz as i32);
        loop {
            let (items, top) = self.cell(st.ix, st.iz);
            let cell_exit = fmin(st.next_x, st.next_z);
            if !items.is_empty() {
                // The lowest point (largest y) of the ray within the cell.
                let t_out = fmin(cell_exit, st.exit);
                let low = fmax(
                    ray.origin.y + ray.dir.y * st.t_in,
                    ray.origin.y + ray.dir.y * t_out,
                );
                if low >= top {
                    best = visit(items);
                }
            }
            if best <= cell_exit || cell_exit >= st.exit {
                return;
            }
            st.t_in = cell_exit;
            if st.next_x < st.next_z {
                st.ix += st.step_x;
                if st.ix < 0 || st.ix >= nx {
                    return;
                }
                st.next_x += st.delta_x;
            } else {
                st.iz += st.step_z;
                if st.iz < 0 || st.iz >= nz {
                    return;
                }
                st.next_z += st.delta_z;
            }
        }
    }

    /// Walks the cells the ray crosses within `(tmin, tmax)`, nearest first,
    /// calling `visit(objects_in_cell, t_cell_exit)`; `visit` returns the
    /// current nearest hit distance, and the walk stops once that lies
    /// within the cell just visited.
    #[inline]
    pub fn walk(&self, ray: &Ray, tmin: f32, tmax: f32, visit: impl FnMut(&[u32]) -> f32) {
        if let Some(st) = self.start(ray, tmin, tmax) {
            self.run(ray, st, tmax, visit);
        }
    }

    /// Walks the cells of up to [`BUNDLE`] rays from one origin (a pixel's
    /// sub-samples) together: while every ray still searching crosses the
    /// same cells, each cell's objects are listed once, as
    /// `visit(objects, mask, best)` with `mask` bit `j` set for the rays
    /// to test, and `best[j]` their nearest hit distances so far (`visit`
    /// lowers them; they start as each ray's `tmax`). Where the rays part,
    /// each goes on alone (`mask` one bit). Every ray is visited with
    /// every cell its own [`Grid::walk`] would visit before its hit (and
    /// possibly a few more), so the nearest hits are the same.
    pub fn walk_bundle(
        &self,
        rays: &[Ray],
        tmin: f32,
        best: &mut [f32; BUNDLE],
        mut visit: impl FnMut(&[u32], u32, &mut [f32; BUNDLE]),
    ) {
        let m = rays.len().min(BUNDLE);
        if m == 0 || self.nx == 0 {
            return;
        }
        let o = rays[0].origin;
        let inside = rays[..m].iter().all(|r| r.origin == o)
            && o.cmpgt(self.min).all()
            && o.cmplt(self.max).all();
        if !inside {
            // Rays from outside the grid (or from several origins) enter it
            // at different places: each walks alone.
            for (j, ray) in rays.iter().enumerate().take(m) {
                if let Some(st) = self.start(ray, tmin, best[j]) {
                    let bit = 1u32 << j;
                    self.run(ray, st, best[j], |items| {
                        visit(items, bit, best);
                        best[j]
                    });
                }
            }
            return;
        }
        // Every ray starts in the origin's cell (its walk from t = 0; the
        // walk from `tmin` may skip that cell, which only adds a visit).
        let inv_cell = 1.0 / self.cell;
        let mut ix = floor_i32((o.x - self.min.x) * inv_cell).clamp(0, self.nx as i32 - 1);
        let mut iz = floor_i32((o.z - self.min.z) * inv_cell).clamp(0, self.nz as i32 - 1);
        // One 4-wide lane per ray (lanes `m..BUNDLE` repeat ray 0 and are
        // never reported), with the scalar walk's operations in the same
        // operand order (`Vec4::min(a, b)` is `fmin(a, b)`), so each lane
        // computes what its ray's own walk would.
        let lane = |j: usize| &rays[if j < m { j } else { 0 }];
        let (r0, r1, r2, r3) = (lane(0), lane(1), lane(2), lane(3));
        let inv_x = Vec4::new(r0.inv_dir.x, r1.inv_dir.x, r2.inv_dir.x, r3.inv_dir.x);
        let inv_y = Vec4::new(r0.inv_dir.y, r1.inv_dir.y, r2.inv_dir.y, r3.inv_dir.y);
        let inv_z = Vec4::new(r0.inv_dir.z, r1.inv_dir.z, r2.inv_dir.z, r3.inv_dir.z);
        let dir_x = Vec4::new(r0.dir.x, r1.dir.x, r2.dir.x, r3.dir.x);
        let dir_y = Vec4::new(r0.dir.y, r1.dir.y, r2.dir.y, r3.dir.y);
        let dir_z = Vec4::new(r0.dir.z, r1.dir.z, r2.dir.z, r3.dir.z);
        let (sx, sz) = (rays[0].dir.x > 0.0, rays[0].dir.z > 0.0);
        let (step_x, step_z) = (if sx { 1 } else { -1 }, if sz { 1 } else { -1 });
        let edge = |i: i32, positive: bool, min: f32, o: f32| {
            Vec4::splat(min + (i + i32::from(positive)) as f32 * self.cell - o)
        };
        let (lo, hi) = (self.min - o, self.max - o);
        let slab = |a: f32, b: f32, inv: Vec4| (Vec4::splat(a) * inv).max(Vec4::splat(b) * inv);
        let best4 = |best: &[f32; BUNDLE]| Vec4::from_array(*best);
        let exit = slab(lo.x, hi.x, inv_x)
            .min(slab(lo.y, hi.y, inv_y))
            .min(slab(lo.z, hi.z, inv_z))
            .min(best4(best));
        let zero = Vec4::ZERO;
        let inf = Vec4::splat(f32::INFINITY);
        let boundary = |e: Vec4, d: Vec4, inv: Vec4| Vec4::select(d.cmpne(zero), e * inv, inf);
        let mut next_x = boundary(edge(ix, sx, self.min.x, o.x), dir_x, inv_x);
        let mut next_z = boundary(edge(iz, sz, self.min.z, o.z), dir_z, inv_z);
        let delta_x = (Vec4::splat(self.cell) * inv_x).abs();
        let delta_z = (Vec4::splat(self.cell) * inv_z).abs();
        let mut t_in = Vec4::splat(tmin);
        let searching = Vec4::splat(tmin).cmplt(exit).bitmask() & ((1u32 << m) - 1);
        let same = !(dir_x.cmpgt(zero).bitmask() ^ if sx { 15 } else { 0 })
            & !(dir_z.cmpgt(zero).bitmask() ^ if sz { 15 } else { 0 });
        let mut active = searching & same;
        let state = |j: usize, ix: i32, iz: i32, next_x: Vec4, next_z: Vec4, t_in: Vec4| {
            let r = lane(j);
            WalkState {
                ix,
                iz,
                step_x: if r.dir.x > 0.0 { 1 } else { -1 },
                step_z: if r.dir.z > 0.0 { 1 } else { -1 },
                next_x: next_x.to_array()[j],
                next_z: next_z.to_array()[j],
                delta_x: delta_x.to_array()[j],
                delta_z: delta_z.to_array()[j],
                t_in: t_in.to_array()[j],
                exit: exit.to_array()[j],
            }
        };
        // Rays with other step directions part at once: they walk alone
        // from the origin's cell, with their own boundaries.
        let mut alone = searching & !same;
        while alone != 0 {
            let j = alone.trailing_zeros() as usize;
            alone &= alone - 1;
            let r = &rays[j];
            let ex = edge(ix, r.dir.x > 0.0, self.min.x, o.x);
            let ez = edge(iz, r.dir.z > 0.0, self.min.z, o.z);
            let st = state(
                j,
                ix,
                iz,
                boundary(ex, dir_x, inv_x),
                boundary(ez, dir_z, inv_z),
                t_in,
            );
            let bit = 1u32 << j;
            self.run(r, st, best[j], |items| {
                visit(items, bit, best);
                best[j]
            });
        }
        let (nx, nz) = (self.nx as i32, self.nz as i32);
        let oy = Vec4::splat(o.y);
        while active != 0 {
            let (items, top) = self.cell(ix, iz);
            let cell_exit = next_x.min(next_z);
            if !items.is_empty() {
                // Visit if any searching ray gets below the cell's top.
                let t_out = cell_exit.min(exit);
                let low = (oy + dir_y * t_in).max(oy + dir_y * t_out);
                if low.cmpge(Vec4::splat(top)).bitmask() & active != 0 {
                    visit(items, active, best);
                }
            }
            // Rays whose hit lies in this cell, or that leave the grid here,
            // are done; the rest must agree on the next cell.
            let done = (best4(best).cmple(cell_exit) | cell_exit.cmpge(exit)).bitmask();
            active &= !done;
            if active == 0 {
                return;
            }
            t_in = cell_exit;
            let go_x = next_x.cmplt(next_z).bitmask() & active;
            if go_x != 0 && go_x != active {
                // The rays part here: each goes on alone from its next cell.
                let mut rest = active;
                while rest != 0 {
                    let j = rest.trailing_zeros() as usize;
                    rest &= rest - 1;
                    let mut st = state(j, ix, iz, next_x, next_z, t_in);
                    if go_x & (1 << j) != 0 {
                        st.ix += step_x;
                        st.next_x += st.delta_x;
                    } else {
                        st.iz += step_z;
                        st.next_z += st.delta_z;
                    }
                    if st.ix < 0 || st.ix >= nx || st.iz < 0 || st.iz >= nz {
                        continue;
                    }
                    let bit = 1u32 << j;
                    self.run(&rays[j], st, best[j], |items| {
                        visit(items, bit, best);
                        best[j]
                    });
                }
                return;
            }
            if go_x != 0 {
                ix += step_x;
                if ix < 0 || ix >= nx {
                    return;
                }
                next_x += delta_x;
            } else {
                iz += step_z;
                if iz < 0 || iz >= nz {
                    return;
                }
                next_z += delta_z;
            }
        }
    }
}

/// Rays per [`Grid::walk_bundle`].
pub const BUNDLE: usize = 4;
const _: () = assert!(
    BUNDLE == 4,
    "the box pre-test of `World::cast_bundle` is 4 lanes wide"
);

/// A walk between two cells: the current cell, the step directions, the
/// ray distances of the next x and z cell boundaries and between
/// boundaries, where the ray entered the cell and where it leaves the grid.
#[derive(Clone, Copy, Debug)]
struct WalkState {
    ix: i32,
    iz: i32,
    step_x: i32,
    step_z: i32,
    next_x: f32,
    next_z: f32,
    delta_x: f32,
    delta_z: f32,
    t_in: f32,
    exit: f32,
}
