//! `things`: random objects (boxes, spheres, cylinders) of random size and
//! texture scattered around the rig inside a textured dome, in the spirit of
//! the public OmniThings set; every ray meets a surface, so the depth ground
//! truth is dense. The rig moves on a small circle at the centre.

use super::builder::{scene_noise, Builder};
use super::{Scene, SceneParams};
use crate::sim::rng::SplitMix64;
use crate::sim::texture::{Material, Pattern};
use crate::sim::trajectory::LoopRoute;
use crate::sim::world::Lighting;
use glam::Vec3;

/// Radius of the enclosing dome (metres).
pub const DOME_RADIUS: f32 = 30.0;
/// Objects keep this far (metres) from the rig's centre path.
const CLEARANCE: f64 = 1.6;
/// Number of random objects.
const OBJECTS: usize = 60;

fn random_material(rng: &mut SplitMix64) -> Material {
    let seed = rng.next_u64() as u32;
    let base = rng.range(0.2, 0.9) as f32;
    let contrast = rng.range(0.2, 0.7) as f32;
    let m = Material::noise(base, contrast, rng.range(0.5, 4.0) as f32, seed);
    match rng.below(5) {
        0 => m.with(Pattern::Stripes {
            period: rng.range(0.05, 0.5) as f32,
        }),
        1 => m.with(Pattern::Tiles {
            size: rng.range(0.05, 0.4) as f32,
        }),
        2 => m.with(Pattern::Bricks {
            w: rng.range(0.1, 0.4) as f32,
            h: rng.range(0.04, 0.15) as f32,
        }),
        _ => m,
    }
}

pub(super) fn build(params: &SceneParams) -> Scene {
    let mut b = Builder::default();
    let mut rng = SplitMix64::stream(params.seed, "things");
    let dome = b.material(Material::noise(0.55, 0.6, 8.0, 41));
    b.sphere(Vec3::ZERO, DOME_RADIUS, dome);
    let route_radius =
        params.loop_length.unwrap_or(std::f64::consts::TAU * 0.5) / std::f64::consts::TAU;
    let route_radius = route_radius.clamp(0.05, 1.5);
    let mut placed = 0;
    while placed < OBJECTS {
        // Direction: uniform on the sphere, flattened towards the horizon.
        let lon = rng.range(0.0, std::f64::consts::TAU);
        let sin_lat = rng.range(-0.8, 0.8);
        let cos_lat = (1.0 - sin_lat * sin_lat).sqrt();
        let dist = 1.0 / rng.range(1.0 / 18.0, 1.0 / 2.5);
        let size = rng.range(0.3, 2.5) * (0.4 + dist / 15.0).min(1.5);
        let c = Vec3::new(
            (cos_lat * lon.sin() * dist) as f32,
            (sin_lat * dist) as f32,
            (cos_lat * lon.cos() * dist) as f32,
        );
        // Bounding radius of the object must clear the rig's path.
        let bound = size * 0.87;
        if dist - bound < route_radius + CLEARANCE {
            continue;
        }
        let s = size as f32;
        let mat = random_material(&mut rng);
        let mat = b.material(mat);
        match rng.below(3) {
            0 => {
                let half = Vec3::new(
                    rng.range(0.3, 1.0) as f32,
                    rng.range(0.3, 1.0) as f32,
                    rng.range(0.3, 1.0) as f32,
                ) * s
                    * 0.5;
                b.add(
                    crate::sim::shape::Shape::Box {
                        min: c - half,
                        max: c + half,
                    },
                    mat,
                );
            }
            1 => b.sphere(c, s * 0.5, mat),
            _ => {
                let axis = rng.below(3) as usize;
                let r = s * rng.range(0.15, 0.5) as f32;
                let half = s * 0.5;
                let along = c.to_array()[axis];
                b.cylinder(axis, c, r, along - half, along + half, mat);
            }
        }
        placed += 1;
    }
    let lighting = Lighting {
        sun: [0.3, -0.8, 0.5],
        ambient: 0.65,
        diffuse: 0.45,
        sky: false,
    };
    let world = b.finish(lighting, scene_noise(params.seed), 1.5, 20.0);
    let route = LoopRoute {
        half_x: route_radius,
        half_z: route_radius,
        corner_radius: route_radius,
        lane_offset: 0.0,
        pitch_amplitude: 3f64.to_radians(),
        roll_amplitude: 3f64.to_radians(),
        bob_amplitude: 0.05,
    };
    Scene {
        params: *params,
        world,
        route,
        ground_y: None,
        default_step: 0.1,
    }
}
