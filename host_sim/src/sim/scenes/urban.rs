//! `urban`: a street canyon around a city block. The road's centreline is a
//! rounded rectangle (default loop 320 m); buildings with windowed facades
//! line both sides (rounded plazas with corner buildings outside the
//! corners), taller towers behind; poles, trees, bins and parked cars on the
//! straight sides; sky with clouds. The rig drives 2 m above the ground in
//! the outer lane.

use super::builder::{scene_noise, Builder};
use super::{Scene, SceneParams};
use crate::sim::rng::SplitMix64;
use crate::sim::texture::{Material, Pattern, StreetLayout};
use crate::sim::trajectory::LoopRoute;
use crate::sim::world::Lighting;
use glam::Vec3;

/// Rig height above the ground (metres): a vehicle-roof rig.
pub const RIG_HEIGHT: f32 = 2.0;
/// Half width of the carriageway (metres).
const ROAD_HALF: f32 = 7.0;
/// Sidewalk width (metres).
const SIDEWALK: f32 = 3.5;
/// Corner radius of the centreline (metres).
const CORNER: f32 = 10.0;
/// Shortest loop the layout supports (metres).
pub const MIN_LOOP: f64 = 200.0;

fn facade(rng: &mut SplitMix64, ground: f32) -> Material {
    let seed = rng.next_u64() as u32;
    let base = rng.range(0.45, 0.85) as f32;
    let m = Material::noise(
        base,
        rng.range(0.12, 0.35) as f32,
        rng.range(6.0, 20.0) as f32,
        seed,
    );
    if rng.chance(0.15) {
        // Some plain walls: large weakly textured areas.
        return Material {
            contrast: 0.06,
            ..m
        };
    }
    if rng.chance(0.2) {
        return m.with(Pattern::Bricks { w: 0.25, h: 0.08 });
    }
    m.with(Pattern::Facade {
        bay: rng.range(2.2, 4.0) as f32,
        floor: rng.range(3.0, 3.8) as f32,
        win_w: rng.range(0.4, 0.75) as f32,
        win_h: rng.range(0.4, 0.7) as f32,
        ground_y: ground,
    })
}

fn height(rng: &mut SplitMix64) -> f32 {
    if rng.chance(0.2) {
        rng.range(35.0, 80.0) as f32
    } else {
        rng.range(8.0, 35.0) as f32
    }
}

/// A row of buildings along `axis` (0: x, 2: z) from `from` to `to`, the
/// facade at `front` on the other axis, extending away from the street
/// (`away` = ±1).
#[allow(clippy::too_many_arguments)]
fn row(
    b: &mut Builder,
    rng: &mut SplitMix64,
    axis: usize,
    from: f32,
    to: f32,
    front: f32,
    away: f32,
    ground: f32,
) {
    let mut pos = from;
    while pos < to - 1.0 {
        let w = rng.range(8.0, 24.0) as f32;
        let end = (pos + w).min(to);
        let setback = if rng.chance(0.3) {
            rng.range(0.3, 2.0) as f32
        } else {
            0.0
        };
        let depth = rng.range(10.0, 18.0) as f32;
        let across = [front + away * setback, front + away * (setback + depth)];
        let m = facade(rng, ground);
        let mat = b.material(m);
        let h = height(rng);
        if axis == 0 {
            b.block([pos, end], across, ground, [0.0, h], mat);
        } else {
            b.block(across, [pos, end], ground, [0.0, h], mat);
        }
        pos = end
            + if rng.chance(0.15) {
                rng.range(2.0, 5.0) as f32
            } else {
                0.0
            };
    }
}

pub(super) fn build(params: &SceneParams) -> Scene {
    let g = RIG_HEIGHT;
    let length = params.loop_length.unwrap_or(320.0).max(MIN_LOOP);
    // Centreline half extents a = 5k, b = 3k with corner radius r:
    // L = 4(a − r) + 4(b − r) + 2πr.
    let r = f64::from(CORNER);
    let k = (length + 8.0 * r - std::f64::consts::TAU * r) / 32.0;
    let (a, bz) = ((5.0 * k) as f32, (3.0 * k) as f32);
    let layout = StreetLayout {
        half_x: a,
        half_z: bz,
        corner_radius: CORNER,
        road_half_width: ROAD_HALF,
        sidewalk_width: SIDEWALK,
    };
    let e = ROAD_HALF + SIDEWALK; // building line offset from the centreline
    let mut b = Builder::default();
    let mut rng = SplitMix64::stream(params.seed, "urban");

    // Ground.
    let ground_mat =
        b.material(Material::noise(0.5, 0.25, 12.0, 11).with(Pattern::StreetGround(layout)));
    b.add(
        crate::sim::shape::Shape::Plane { axis: 1, value: g },
        ground_mat,
    );

    // Inner block: four rows facing outwards.
    let (ia, ib) = (a - e, bz - e);
    row(&mut b, &mut rng, 2, -ib, ib, ia, -1.0, g);
    row(&mut b, &mut rng, 2, -ib, ib, -ia, 1.0, g);
    row(&mut b, &mut rng, 0, -ia, ia, ib, -1.0, g);
    row(&mut b, &mut rng, 0, -ia, ia, -ib, 1.0, g);
    // Outer rows along the straight sides, up to the corner buildings.
    let reach = (CORNER + e) * std::f32::consts::FRAC_1_SQRT_2;
    let (sx, sz) = (a - CORNER + reach, bz - CORNER + reach);
    row(&mut b, &mut rng, 2, -sz, sz, a + e, 1.0, g);
    row(&mut b, &mut rng, 2, -sz, sz, -(a + e), -1.0, g);
    row(&mut b, &mut rng, 0, -sx, sx, bz + e, 1.0, g);
    row(&mut b, &mut rng, 0, -sx, sx, -(bz + e), -1.0, g);
    // Corner buildings outside the rounded plazas.
    for (cx, cz) in [(1.0f32, 1.0f32), (-1.0, 1.0), (-1.0, -1.0), (1.0, -1.0)] {
        let px = cx * sx;
        let pz = cz * sz;
        let m = facade(&mut rng, g);
        let mat = b.material(m);
        let h = height(&mut rng);
        b.block([px, px + cx * 20.0], [pz, pz + cz * 20.0], g, [0.0, h], mat);
    }
    // Towers behind the outer rows (skyline).
    for _ in 0..16 {
        let ang = rng.range(0.0, std::f64::consts::TAU) as f32;
        let dist = rng.range(25.0, 70.0) as f32;
        let (dx, dz) = (ang.cos(), ang.sin());
        // Out beyond the outer building rows, in the direction (dx, dz).
        let s = ((a + e + 20.0) / dx.abs().max(1e-3)).min((bz + e + 20.0) / dz.abs().max(1e-3));
        let (px, pz) = (dx * (s + dist), dz * (s + dist));
        let w = rng.range(15.0, 35.0) as f32;
        let m = facade(&mut rng, g);
        let mat = b.material(m);
        let h = rng.range(50.0, 120.0) as f32;
        b.block(
            [px - w / 2.0, px + w / 2.0],
            [pz - w / 2.0, pz + w / 2.0],
            g,
            [0.0, h],
            mat,
        );
    }

    // Street furniture on the straight sides; `d` is the distance from the
    // centreline (positive outwards).
    let pole_mat = b.material(Material::noise(0.55, 0.15, 4.0, 21));
    let lamp_mat = b.material(Material::noise(0.8, 0.1, 4.0, 22));
    let trunk_mat =
        b.material(Material::noise(0.3, 0.4, 2.0, 23).with(Pattern::Stripes { period: 0.12 }));
    let crown_mat = b.material(Material::noise(0.35, 0.9, 3.0, 24));
    let bin_mat =
        b.material(Material::noise(0.4, 0.3, 2.0, 25).with(Pattern::Stripes { period: 0.2 }));
    let wheel_mat = b.material(Material::noise(0.1, 0.2, 2.0, 26));
    let glass_mat = b.material(Material::noise(0.2, 0.5, 3.0, 27));
    // (along axis, along half-length, position of the centreline on the
    // other axis, outward sign)
    let sides = [
        (2usize, bz - CORNER, a, 1.0f32),
        (2, bz - CORNER, -a, -1.0),
        (0, a - CORNER, bz, 1.0),
        (0, a - CORNER, -bz, -1.0),
    ];
    for (axis, half, line, out) in sides {
        let place = |along: f32, d: f32| -> (f32, f32) {
            let across = line + out * d;
            if axis == 2 {
                (across, along)
            } else {
                (along, across)
            }
        };
        for side in [1.0f32, -1.0] {
            // Poles with a lamp arm over the road.
            let mut s = -half + rng.range(2.0, 10.0) as f32;
            while s < half {
                let d = side * (ROAD_HALF + 0.5);
                let (x, z) = place(s, d);
                b.cylinder(1, Vec3::new(x, 0.0, z), 0.1, g - 7.0, g, pole_mat);
                let (x2, z2) = place(s, d - side * 1.6);
                b.block(
                    [x.min(x2) - 0.06, x.max(x2) + 0.06],
                    [z.min(z2) - 0.06, z.max(z2) + 0.06],
                    g,
                    [6.85, 7.0],
                    pole_mat,
                );
                b.block(
                    [x2 - 0.25, x2 + 0.25],
                    [z2 - 0.25, z2 + 0.25],
                    g,
                    [6.7, 6.9],
                    lamp_mat,
                );
                s += rng.range(20.0, 30.0) as f32;
            }
            // Trees and bins on the sidewalk.
            let mut s = -half + rng.range(1.0, 8.0) as f32;
            while s < half {
                let (x, z) = place(s, side * (ROAD_HALF + 2.0));
                if rng.chance(0.45) {
                    b.cylinder(1, Vec3::new(x, 0.0, z), 0.18, g - 3.2, g, trunk_mat);
                    let rc = rng.range(1.4, 2.2) as f32;
                    b.sphere(Vec3::new(x, g - 3.0 - rc, z), rc, crown_mat);
                } else if rng.chance(0.3) {
                    b.cylinder(1, Vec3::new(x, 0.0, z), 0.3, g - 0.9, g, bin_mat);
                }
                s += rng.range(10.0, 18.0) as f32;
            }
            // Parked cars along the kerb.
            let mut s = -half + 3.0;
            while s < half - 3.0 {
                if rng.chance(0.35) {
                    let d = side * (ROAD_HALF - 1.2);
                    let paint = Material::noise(
                        rng.range(0.2, 0.85) as f32,
                        0.08,
                        3.0,
                        rng.next_u64() as u32,
                    );
                    let body = b.material(paint);
                    let c0 = place(s - 2.15, d - 0.9);
                    let c1 = place(s + 2.15, d + 0.9);
                    b.block([c0.0, c1.0], [c0.1, c1.1], g, [0.35, 1.25], body);
                    let k0 = place(s - 1.2, d - 0.8);
                    let k1 = place(s + 1.1, d + 0.8);
                    b.block([k0.0, k1.0], [k0.1, k1.1], g, [1.25, 1.8], glass_mat);
                    for w in [-1.35f32, 1.35] {
                        let (x, z) = place(s + w, d);
                        let across = if axis == 2 { 0 } else { 2 };
                        let (lo, hi) = if axis == 2 {
                            (x - 0.95, x + 0.95)
                        } else {
                            (z - 0.95, z + 0.95)
                        };
                        b.cylinder(across, Vec3::new(x, g - 0.35, z), 0.35, lo, hi, wheel_mat);
                    }
                }
                s += 6.5;
            }
        }
    }

    let lighting = Lighting {
        sun: [0.45, -0.75, 0.35],
        ambient: 0.5,
        diffuse: 0.7,
        sky: true,
    };
    let world = b.finish(lighting, scene_noise(params.seed), 4.0, 1.0e4);
    let route = LoopRoute {
        half_x: f64::from(a),
        half_z: f64::from(bz),
        corner_radius: f64::from(CORNER),
        lane_offset: 2.5,
        pitch_amplitude: 0.8f64.to_radians(),
        roll_amplitude: 0.6f64.to_radians(),
        bob_amplitude: 0.02,
    };
    Scene {
        params: *params,
        world,
        route,
        ground_y: Some(f64::from(g)),
        default_step: 1.0,
    }
}
