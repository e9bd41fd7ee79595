//! Ground truth: the omnidirectional inverse depth around the rig centre.
//!
//! For each ray of the equirectangular grid (`omnislam_core::sweep::
//! EquirectGrid`, rig frame; default 640 × 160, ±45°) the value is
//! `1 / ρ` in 1/m, where `ρ` is the Euclidean distance from the rig centre
//! (the rig frame's origin) to the first surface along the ray — the
//! inverse depth of a spherical sweep. Rays that meet nothing (sky) get 0
//! (infinitely far). Hits are found in `f32` and then refined in `f64` on
//! the hit shape's exact signed distance, so the point `centre + ray/value`
//! lies on the surface to ~1e-9 relative.

use super::shape::Ray;
use super::world::World;
use omnislam_core::math::Se3;
use omnislam_core::sweep::EquirectGrid;
use rayon::prelude::*;

/// The distance (metres) from `origin` along the unit `dir` (world frame,
/// `f64`) to the first surface; `None` when the ray meets nothing.
pub fn distance_along(world: &World, origin: [f64; 3], dir: [f64; 3]) -> Option<f64> {
    let o = glam::Vec3::new(origin[0] as f32, origin[1] as f32, origin[2] as f32);
    let d = glam::Vec3::new(dir[0] as f32, dir[1] as f32, dir[2] as f32).normalize();
    let hit = world.cast(&Ray::new(o, d), f32::INFINITY)?;
    Some(world.refine_hit(origin, dir, &hit))
}

/// The inverse-depth map (1/m, row-major `W × H`) of the rig at
/// `T_world_rig` on `grid`.
pub fn omnidepth(world: &World, grid: &EquirectGrid, T_world_rig: &Se3) -> Vec<f32> {
    let c = T_world_rig.translation;
    let origin = [c.x, c.y, c.z];
    let mut out = vec![0.0f32; grid.width * grid.height];
    out.par_chunks_mut(grid.width)
        .enumerate()
        .for_each(|(y, line)| {
            for (x, v) in line.iter_mut().enumerate() {
                let d = T_world_rig.transform_vector(&grid.ray(x as f64, y as f64));
                *v = match distance_along(world, origin, [d.x, d.y, d.z]) {
                    Some(rho) if rho > 0.0 => (1.0 / rho) as f32,
                    _ => 0.0,
                };
            }
        });
    out
}
