//! `indoor`: a parking garage, 28 m × 18 m × 3.5 m, with large, nearly
//! textureless walls and ceiling, a concrete floor with parking-bay lines,
//! pillars, parked cars and furniture-sized boxes, crates and barrels along
//! the walls. The rig drives a ≈ 40 m loop 1.5 m above the floor.

use super::builder::{scene_noise, Builder};
use super::{Scene, SceneParams};
use crate::sim::rng::SplitMix64;
use crate::sim::shape::Shape;
use crate::sim::texture::{Material, Pattern};
use crate::sim::trajectory::LoopRoute;
use crate::sim::world::Lighting;
use glam::Vec3;

/// Rig height above the floor (metres).
pub const RIG_HEIGHT: f32 = 1.5;

pub(super) fn build(params: &SceneParams) -> Scene {
    let g = RIG_HEIGHT;
    let (hx, hz, ceiling) = (14.0f32, 9.0f32, 3.5f32);
    let mut b = Builder::default();
    let mut rng = SplitMix64::stream(params.seed, "indoor");

    let floor = b.material(
        Material::noise(0.5, 0.12, 10.0, 31).with(Pattern::GarageFloor {
            bay: 2.6,
            lane: 4.3,
        }),
    );
    let ceil = b.material(Material::noise(0.6, 0.04, 12.0, 32));
    let wall = b.material(Material::noise(0.7, 0.03, 14.0, 33));
    let pillar = b.material(Material::noise(0.65, 0.06, 4.0, 34));
    b.add(Shape::Plane { axis: 1, value: g }, floor);
    b.add(
        Shape::Plane {
            axis: 1,
            value: g - ceiling,
        },
        ceil,
    );
    // Walls: 0.3 m thick boxes.
    b.block(
        [-hx - 0.3, hx + 0.3],
        [hz, hz + 0.3],
        g,
        [0.0, ceiling],
        wall,
    );
    b.block(
        [-hx - 0.3, hx + 0.3],
        [-hz - 0.3, -hz],
        g,
        [0.0, ceiling],
        wall,
    );
    b.block([hx, hx + 0.3], [-hz, hz], g, [0.0, ceiling], wall);
    b.block([-hx - 0.3, -hx], [-hz, hz], g, [0.0, ceiling], wall);
    // Pillars between the lane and the bays.
    for x in [-10.5f32, -3.5, 3.5, 10.5] {
        for z in [-5.6f32, 5.6] {
            b.block(
                [x - 0.3, x + 0.3],
                [z - 0.3, z + 0.3],
                g,
                [0.0, ceiling],
                pillar,
            );
        }
    }
    // Parked cars in some bays (|z| in 4.3..9.3, 2.6 m wide bays).
    let glass = b.material(Material::noise(0.2, 0.5, 3.0, 35));
    for side in [1.0f32, -1.0] {
        for i in -5..5 {
            if !rng.chance(0.4) {
                continue;
            }
            let x = (i as f32 + 0.5) * 2.6;
            let paint = b.material(Material::noise(
                rng.range(0.2, 0.85) as f32,
                0.08,
                3.0,
                rng.next_u64() as u32,
            ));
            let (z0, z1) = (side * 4.9, side * 9.0);
            b.block([x - 0.9, x + 0.9], [z0, z1], g, [0.3, 1.2], paint);
            let (k0, k1) = (side * 5.9, side * 8.0);
            b.block([x - 0.8, x + 0.8], [k0, k1], g, [1.2, 1.7], glass);
        }
    }
    // Furniture along the end walls: shelves, crates, barrels.
    for end in [1.0f32, -1.0] {
        let mut z = -hz + 0.5;
        while z < hz - 1.0 {
            let w = rng.range(0.6, 2.2) as f32;
            let depth = rng.range(0.5, 1.2) as f32;
            let h = rng.range(0.5, 2.4) as f32;
            let seed = rng.next_u64() as u32;
            let base = rng.range(0.25, 0.8) as f32;
            let m = match rng.below(4) {
                0 => Material::noise(base, 0.5, 2.0, seed).with(Pattern::Stripes {
                    period: rng.range(0.1, 0.4) as f32,
                }),
                1 => Material::noise(base, 0.3, 2.0, seed).with(Pattern::Tiles {
                    size: rng.range(0.1, 0.3) as f32,
                }),
                2 => Material::noise(base, 0.6, 1.5, seed),
                _ => {
                    Material::noise(base, 0.3, 2.0, seed).with(Pattern::Bricks { w: 0.3, h: 0.12 })
                }
            };
            let mat = b.material(m);
            let x_wall = end * hx;
            let x_in = end * (hx - depth);
            if rng.chance(0.25) {
                let r = (w.min(depth) * 0.5).min(0.45);
                b.cylinder(
                    1,
                    Vec3::new(end * (hx - r - 0.05), 0.0, z + r),
                    r,
                    g - h.min(1.2),
                    g,
                    mat,
                );
            } else {
                b.block([x_in, x_wall], [z, z + w], g, [0.0, h], mat);
            }
            z += w + rng.range(0.1, 1.5) as f32;
        }
    }
    // A few boxes in the bays without cars' lines.
    for _ in 0..6 {
        let x = rng.range(-12.0, 12.0) as f32;
        let z = rng.range(7.5, 8.5) as f32 * if rng.chance(0.5) { 1.0 } else { -1.0 };
        let s = rng.range(0.4, 1.0) as f32;
        let m = b.material(Material::noise(
            rng.range(0.3, 0.8) as f32,
            0.5,
            1.0,
            rng.next_u64() as u32,
        ));
        b.block(
            [x - s / 2.0, x + s / 2.0],
            [z - s / 2.0, z + s / 2.0],
            g,
            [0.0, s],
            m,
        );
    }

    let lighting = Lighting {
        sun: [0.2, -0.95, 0.1],
        ambient: 0.7,
        diffuse: 0.35,
        sky: false,
    };
    let world = b.finish(lighting, scene_noise(params.seed), 1.0, 1.0e4);
    // Route: a rounded rectangle in the driving lane, ≈ 40 m by default.
    let length = params.loop_length.unwrap_or(40.0).clamp(10.0, 50.0);
    let r = 2.5f64;
    // 4(a − r) + 4(b − r) + 2πr = L with b = 2.6 fixed.
    let bz = 2.6f64;
    let a = ((length - std::f64::consts::TAU * r) / 4.0 - (bz - r) + r).clamp(r, 10.0);
    let route = LoopRoute {
        half_x: a,
        half_z: bz,
        corner_radius: r,
        lane_offset: 0.8,
        pitch_amplitude: 0.5f64.to_radians(),
        roll_amplitude: 0.5f64.to_radians(),
        bob_amplitude: 0.01,
    };
    Scene {
        params: *params,
        world,
        route,
        ground_y: Some(f64::from(g)),
        default_step: 0.25,
    }
}
