//! Small worlds of a few analytic shapes, beside the procedural scenes of
//! `omnislam sim`: the worlds of the depth and map tests and of the depth
//! and TSDF benchmarks. They are simulator worlds like any scene — the same
//! shapes, materials, renderer ([`crate::sim::render`]) and ground truth
//! ([`crate::sim::ground_truth`]) — so the tests check the pipeline against
//! the ray casting `omnislam sim` writes its datasets with.

use super::builder::{scene_noise, Builder};
use crate::sim::shape::Shape;
use crate::sim::texture::Material;
use crate::sim::world::{Lighting, World};
use glam::Vec3;

/// The light of these worlds: the `things` scene's sun and ambient light,
/// no sky (a ray that meets nothing is black, its inverse depth 0).
pub const LIGHTING: Lighting = Lighting {
    sun: [0.3, -0.8, 0.5],
    ambient: 0.65,
    diffuse: 0.45,
    sky: false,
};

/// A world of `shapes` (object `i` is `shapes[i]`), each with a plain
/// noise material of its own, strong contrast, one noise tile per
/// `noise_period` metres; the textures follow from `seed`.
pub fn shapes_world(shapes: &[Shape], noise_period: f32, seed: u64) -> World {
    let mut b = Builder::default();
    for (i, &shape) in shapes.iter().enumerate() {
        let material_seed = (seed as u32).wrapping_add((i as u32).wrapping_mul(0x9e37_79b9));
        let m = b.material(Material::noise(0.5, 0.9, noise_period, material_seed));
        b.add(shape, m);
    }
    b.finish(LIGHTING, scene_noise(seed), 1.5, 20.0)
}

/// How far (metres) [`box_walls`] extends each wall beyond the box's
/// edges, so that the walls cross there: a ray from inside at an edge
/// meets one of the two walls, where in `f32` it can slip between walls
/// that end exactly at the edge (it does along the diagonals of the room
/// on the default grid).
pub const WALL_OVERLAP: f32 = 0.01;

/// The six walls of the box `min ..= max` as rectangles (x, y, z; low
/// side first), so that each gets a material of its own; each reaches
/// [`WALL_OVERLAP`] beyond the box's edges, outside the box.
pub fn box_walls(min: Vec3, max: Vec3) -> [Shape; 6] {
    std::array::from_fn(|k| {
        let axis = k / 2;
        let side = if k % 2 == 0 { min } else { max };
        let (mut lo, mut hi) = (
            (min - WALL_OVERLAP).to_array(),
            (max + WALL_OVERLAP).to_array(),
        );
        lo[axis] = side.to_array()[axis];
        hi[axis] = lo[axis];
        Shape::rect(Vec3::from_array(lo), Vec3::from_array(hi))
    })
}

/// The depth tests' room around a rig at the origin: walls of a
/// 16 × 4.5 × 20 m box (x −7…9, y −3…1.5, z −9…11, y down) and five
/// spheres of radius 0.7–1.5 m whose centres lie 2.6–5.4 m from the
/// origin; every ray from inside meets a surface. Textures from `seed`.
pub fn box_room(seed: u64) -> World {
    let mut shapes = box_walls(Vec3::new(-7.0, -3.0, -9.0), Vec3::new(9.0, 1.5, 11.0)).to_vec();
    for (x, y, z, radius) in [
        (2.5, 0.0, 3.0, 1.0),
        (-3.0, -0.5, 1.0, 0.8),
        (0.5, 0.3, -2.5, 0.7),
        (-2.0, 0.2, -5.0, 1.5),
        (5.0, -1.0, -1.0, 1.2),
    ] {
        shapes.push(Shape::Sphere {
            center: Vec3::new(x, y, z),
            radius,
        });
    }
    shapes_world(&shapes, 4.0, seed)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::ground_truth::omnidepth;
    use omnislam_core::math::Se3;
    use omnislam_core::sweep::EquirectGrid;

    #[test]
    fn the_room_encloses_the_origin_and_its_depth_lies_on_its_surfaces() {
        let world = box_room(3);
        let grid = EquirectGrid::new(64, 16, std::f64::consts::FRAC_PI_4);
        let inv = omnidepth(&world, &grid, &Se3::identity());
        let (mut near, mut far) = (f64::INFINITY, 0.0f64);
        for y in 0..grid.height {
            for x in 0..grid.width {
                let v = f64::from(inv[y * grid.width + x]);
                assert!(v > 0.0, "ray ({x}, {y}) meets nothing");
                let p = grid.ray(x as f64, y as f64) / v;
                let d = world.surface_distance([p.x, p.y, p.z]);
                assert!(d < 1e-6 * (1.0 + p.norm()), "({x}, {y}): {d} m off");
                near = near.min(1.0 / v);
                far = far.max(1.0 / v);
            }
        }
        // The nearest sphere (1.87 m; no wall within the ±45° band is
        // nearer than 1.5 / sin 45° = 2.12 m) and the far corners are seen.
        assert!(near < 1.9 && far > 10.0, "{near} … {far} m");
        let walls = box_walls(Vec3::ZERO, Vec3::new(1.0, 2.0, 3.0));
        let e = WALL_OVERLAP;
        assert_eq!(
            walls[3],
            Shape::rect(Vec3::new(-e, 2.0, -e), Vec3::new(1.0 + e, 2.0, 3.0 + e))
        );
    }
}
