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

/// The TSDF benchmark's street canyon around a rig at the origin (y
/// down): a 16 m wide street with a ground 1.6 m below the rig, 13.6 m
/// high facades at x = ±8 m, a cross facade 25 m ahead, parked cars
/// (boxes) and trees (spheres). The street runs on to 65 m behind the rig
/// and the sky is open, so ranges span about 2 m … ∞. Textures from `seed`.
pub fn street_canyon(seed: u64) -> World {
    let mut shapes = vec![
        // The ground, the left and right facades, the cross facade.
        Shape::rect(Vec3::new(-8.0, 1.6, -65.0), Vec3::new(8.0, 1.6, 25.0)),
        Shape::rect(Vec3::new(-8.0, -12.0, -65.0), Vec3::new(-8.0, 1.6, 25.0)),
        Shape::rect(Vec3::new(8.0, -12.0, -65.0), Vec3::new(8.0, 1.6, 25.0)),
        Shape::rect(Vec3::new(-8.0, -12.0, 25.0), Vec3::new(8.0, 1.6, 25.0)),
    ];
    for (i, z) in [-14.0, -6.0, 3.0, 12.0, 19.0].into_iter().enumerate() {
        let x = if i % 2 == 0 { -5.5 } else { 5.5 };
        shapes.push(Shape::Box {
            min: Vec3::new(x - 0.9, 0.1, z - 2.0),
            max: Vec3::new(x + 0.9, 1.6, z + 2.0),
        });
    }
    for z in [-20.0, -8.0, 8.0, 20.0] {
        for x in [-6.8, 6.8] {
            shapes.push(Shape::Sphere {
                center: Vec3::new(x, -3.0, z),
                radius: 1.1,
            });
        }
    }
    shapes_world(&shapes, 4.0, seed)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::ground_truth::omnidepth;
    use omnislam_core::math::Se3;
    use omnislam_core::sweep::EquirectGrid;

    /// The range (metres) along each ray of a 64 × 16, ±45° grid from the
    /// origin, row after row, `None` where it meets nothing; each hit is
    /// checked to lie on a surface of `world`.
    fn ranges_on_surfaces(world: &World) -> Vec<Option<f64>> {
        let grid = EquirectGrid::new(64, 16, std::f64::consts::FRAC_PI_4);
        let inv = omnidepth(world, &grid, &Se3::identity());
        let pixels = (0..grid.height).flat_map(|y| (0..grid.width).map(move |x| (x, y)));
        pixels
            .zip(inv)
            .map(|((x, y), v)| {
                let v = f64::from(v);
                (v > 0.0).then(|| {
                    let p = grid.ray(x as f64, y as f64) / v;
                    let d = world.surface_distance([p.x, p.y, p.z]);
                    assert!(d < 1e-6 * (1.0 + p.norm()), "({x}, {y}): {d} m off");
                    1.0 / v
                })
            })
            .collect()
    }

    #[test]
    fn the_room_encloses_the_origin_and_its_depth_lies_on_its_surfaces() {
        let ranges = ranges_on_surfaces(&box_room(3));
        let (mut near, mut far) = (f64::INFINITY, 0.0f64);
        for (i, r) in ranges.into_iter().enumerate() {
            let r = r.unwrap_or_else(|| panic!("ray {i} meets nothing"));
            near = near.min(r);
            far = far.max(r);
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

    #[test]
    fn the_street_canyon_is_its_shapes_and_its_depth_lies_on_them() {
        let world = street_canyon(1);
        // The ground's rectangle, the first car's box, the last tree.
        assert_eq!(
            world.objects[0].shape,
            Shape::Rect {
                axis: 1,
                value: 1.6,
                lo: [-65.0, -8.0],
                hi: [25.0, 8.0],
            }
        );
        assert_eq!(
            world.objects[4].shape,
            Shape::Box {
                min: Vec3::new(-6.4, 0.1, -16.0),
                max: Vec3::new(-4.6, 1.6, -12.0),
            }
        );
        assert_eq!(world.objects.len(), 4 + 5 + 8);
        assert_eq!(
            world.objects[16].shape,
            Shape::Sphere {
                center: Vec3::new(6.8, -3.0, 20.0),
                radius: 1.1,
            }
        );
        // Open sky above the facades: not every ray meets a surface.
        let hits = ranges_on_surfaces(&world).iter().flatten().count();
        assert!(hits > 500 && hits < 64 * 16, "{hits} hits");
    }
}
