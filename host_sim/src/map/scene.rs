//! A world described by floors, walls, spheres and boxes in `f64` world
//! coordinates (metres, y down like the rig), for the callers that render
//! ground-truth inverse depth from such a description (the TSDF benchmark's
//! street canyon, the `map` command's tests). It is a simulator world: each
//! shape is one of the simulator's ([`crate::sim::shape::Shape`]), and its
//! depth maps come from the simulator's ray casting and ground truth
//! ([`crate::sim::ground_truth::omnidepth`]).

use crate::io::MapF32;
use crate::sim::ground_truth::omnidepth;
use crate::sim::scenes::analytic::shapes_world;
use crate::sim::shape::Shape;
use crate::sim::World;
use glam::Vec3;
use omnislam_core::math::{Se3, Vector3};
use omnislam_core::sweep::EquirectGrid;

type V3 = Vector3<f64>;

/// One surface of an [`AnalyticScene`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum AnalyticShape {
    /// The rectangle `centre + a·u + b·v`, `a, b ∈ [−1, 1]`, with `u` and
    /// `v` half-extent vectors along two coordinate axes (the simulator's
    /// rectangles are axis-aligned).
    Rect {
        /// Centre, metres.
        centre: V3,
        /// First half-extent vector, metres.
        u: V3,
        /// Second half-extent vector (along another axis than `u`), metres.
        v: V3,
    },
    /// A sphere.
    Sphere {
        /// Centre, metres.
        centre: V3,
        /// Radius, metres.
        radius: f64,
    },
    /// The surface of an axis-aligned box.
    Cuboid {
        /// Lowest corner, metres.
        min: V3,
        /// Highest corner, metres.
        max: V3,
    },
}

/// `v` in the simulator's `f32`.
fn vec3(v: &V3) -> Vec3 {
    Vec3::new(v.x as f32, v.y as f32, v.z as f32)
}

impl AnalyticShape {
    /// The simulator shape.
    pub fn shape(&self) -> Shape {
        match *self {
            AnalyticShape::Rect { centre, u, v } => {
                let half = u.abs() + v.abs();
                Shape::rect(vec3(&(centre - half)), vec3(&(centre + half)))
            }
            AnalyticShape::Sphere { centre, radius } => Shape::Sphere {
                center: vec3(&centre),
                radius: radius as f32,
            },
            AnalyticShape::Cuboid { min, max } => Shape::Box {
                min: vec3(&min),
                max: vec3(&max),
            },
        }
    }
}

/// A world of analytic shapes.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct AnalyticScene {
    /// The shapes.
    pub shapes: Vec<AnalyticShape>,
}

impl AnalyticScene {
    /// The simulator world of the shapes ([`shapes_world`], object `i` is
    /// `shapes[i]`).
    pub fn world(&self) -> World {
        let shapes: Vec<Shape> = self.shapes.iter().map(AnalyticShape::shape).collect();
        shapes_world(&shapes, 4.0, 1)
    }

    /// Ground-truth inverse depth (1/m, 0 where no surface is hit) on `grid`
    /// seen from `T_world_rig`, as the public datasets store it.
    pub fn render_inverse_depth(&self, grid: &EquirectGrid, T_world_rig: &Se3) -> MapF32 {
        MapF32 {
            width: grid.width,
            height: grid.height,
            data: omnidepth(&self.world(), grid, T_world_rig),
        }
    }

    /// A street canyon around the rig at the origin (y down): a 16 m wide
    /// street with a ground plane 1.6 m below the rig, 13.6 m high facades
    /// at x = ±8 m, a cross facade 25 m ahead, parked cars (boxes) and trees
    /// (spheres); the street runs on beyond 30 m behind the rig and the sky
    /// is open, so ranges span about 2…∞ m (the benchmark's scene).
    pub fn street_canyon() -> Self {
        let mut shapes = vec![
            AnalyticShape::Rect {
                centre: V3::new(0.0, 1.6, -20.0),
                u: V3::new(8.0, 0.0, 0.0),
                v: V3::new(0.0, 0.0, 45.0),
            },
            AnalyticShape::Rect {
                centre: V3::new(-8.0, -5.2, -20.0),
                u: V3::new(0.0, 6.8, 0.0),
                v: V3::new(0.0, 0.0, 45.0),
            },
            AnalyticShape::Rect {
                centre: V3::new(8.0, -5.2, -20.0),
                u: V3::new(0.0, 6.8, 0.0),
                v: V3::new(0.0, 0.0, 45.0),
            },
            AnalyticShape::Rect {
                centre: V3::new(0.0, -5.2, 25.0),
                u: V3::new(8.0, 0.0, 0.0),
                v: V3::new(0.0, 6.8, 0.0),
            },
        ];
        for (i, z) in [-14.0, -6.0, 3.0, 12.0, 19.0].into_iter().enumerate() {
            let x = if i % 2 == 0 { -5.5 } else { 5.5 };
            shapes.push(AnalyticShape::Cuboid {
                min: V3::new(x - 0.9, 0.1, z - 2.0),
                max: V3::new(x + 0.9, 1.6, z + 2.0),
            });
        }
        for z in [-20.0, -8.0, 8.0, 20.0] {
            for x in [-6.8, 6.8] {
                shapes.push(AnalyticShape::Sphere {
                    centre: V3::new(x, -3.0, z),
                    radius: 1.1,
                });
            }
        }
        Self { shapes }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_street_canyon_is_its_shapes_and_its_depth_lies_on_them() {
        let s = AnalyticScene::street_canyon();
        let world = s.world();
        // Each described shape is its simulator shape: the ground's
        // rectangle, a car's box, a tree's sphere.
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
        let g = EquirectGrid::new(64, 16, std::f64::consts::FRAC_PI_4);
        let pose = Se3::identity();
        let m = s.render_inverse_depth(&g, &pose);
        let mut hits = 0;
        for y in 0..16 {
            for x in 0..64 {
                let inv = m.data[y * 64 + x] as f64;
                if inv > 0.0 {
                    hits += 1;
                    let p = g.ray(x as f64, y as f64) / inv;
                    let d = world.surface_distance([p.x, p.y, p.z]);
                    assert!(d < 1e-6 * p.norm().max(1.0), "{p:?}: {d} m off");
                }
            }
        }
        // Open sky above the facades: not every ray meets a surface.
        assert!(hits > 500 && hits < 64 * 16, "{hits} hits");
    }
}
