//! A uniform 2-D grid over the ground plane (x, z) that lists, per cell, the
//! bounded objects whose footprint overlaps it. Street and room scenes are
//! 2.5-D, so walking cells along a ray's footprint (Amanatides–Woo) finds
//! the first hit after testing a handful of objects.

use super::noise::floor_fast;
use super::shape::{fmax, fmin, vmax, vmin, Ray};
use glam::Vec3;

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

    /// Walks the cells the ray crosses within `(tmin, tmax)`, nearest first,
    /// calling `visit(objects_in_cell, t_cell_exit)`; `visit` returns the
    /// current nearest hit distance, and the walk stops once that lies
    /// within the cell just visited.
    #[inline]
    pub fn walk(&self, ray: &Ray, tmin: f32, tmax: f32, mut visit: impl FnMut(&[u32]) -> f32) {
        if self.nx == 0 {
            return;
        }
        let t0 = (self.min - ray.origin) * ray.inv_dir;
        let t1 = (self.max - ray.origin) * ray.inv_dir;
        let tn = vmin(t0, t1);
        let tf = vmax(t0, t1);
        let enter = fmax(fmax(fmax(tn.x, tn.y), tn.z), tmin);
        let exit = fmin(fmin(fmin(tf.x, tf.y), tf.z), tmax);
        if !(enter < exit) {
            return;
        }
        let p = ray.at(enter);
        let inv_cell = 1.0 / self.cell;
        let mut ix = (fmax(floor_fast((p.x - self.min.x) * inv_cell), 0.0) as usize)
            .min(self.nx - 1) as isize;
        let mut iz = (fmax(floor_fast((p.z - self.min.z) * inv_cell), 0.0) as usize)
            .min(self.nz - 1) as isize;
        let (dx, dz) = (ray.dir.x, ray.dir.z);
        let step_x: isize = if dx > 0.0 { 1 } else { -1 };
        let step_z: isize = if dz > 0.0 { 1 } else { -1 };
        let delta_x = (self.cell * ray.inv_dir.x).abs();
        let delta_z = (self.cell * ray.inv_dir.z).abs();
        let mut next_x = if dx != 0.0 {
            let edge = self.min.x + (ix + isize::from(dx > 0.0)) as f32 * self.cell;
            (edge - ray.origin.x) * ray.inv_dir.x
        } else {
            f32::INFINITY
        };
        let mut next_z = if dz != 0.0 {
            let edge = self.min.z + (iz + isize::from(dz > 0.0)) as f32 * self.cell;
            (edge - ray.origin.z) * ray.inv_dir.z
        } else {
            f32::INFINITY
        };
        let (nx, nz) = (self.nx as isize, self.nz as isize);
        let mut best = tmax;
        let mut t_in = enter;
        loop {
            let c = iz as usize * self.nx + ix as usize;
            let (a, b) = (self.starts[c] as usize, self.starts[c + 1] as usize);
            let cell_exit = fmin(next_x, next_z);
            if a < b {
                // The lowest point (largest y) of the ray within the cell.
                let t_out = fmin(cell_exit, exit);
                let low = fmax(
                    ray.origin.y + ray.dir.y * t_in,
                    ray.origin.y + ray.dir.y * t_out,
                );
                if low >= self.tops[c] {
                    best = visit(&self.items[a..b]);
                }
            }
            if best <= cell_exit || cell_exit >= exit {
                return;
            }
            t_in = cell_exit;
            if next_x < next_z {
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
