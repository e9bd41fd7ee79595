//! A small analytic world for testing the sweep against exact ground truth:
//! a textured box room with textured spheres, rendered through a rig by ray
//! casting (2×2 supersampling), and its ground-truth inverse depth on the
//! equirectangular grid (distance from the rig centre along each ray).
//!
//! The texture is 3D value-noise fBm of the hit point (albedo only, no
//! shading), so every camera sees the same radiance: a pure geometry test.

use super::CAMERAS;
use nalgebra::{Vector2, Vector3};
use omnislam_core::camera::{Camera, CameraModel, ImageSize, KannalaBrandt, Rig};
use omnislam_core::math::Se3;
use omnislam_core::sweep::EquirectGrid;
use rayon::prelude::*;

/// A sphere of the world (rig frame, metres).
#[derive(Clone, Copy, Debug)]
pub struct Ball {
    /// Centre.
    pub centre: Vector3<f64>,
    /// Radius.
    pub radius: f64,
}

/// The world: an axis-aligned box room (the rig inside) and spheres.
#[derive(Clone, Debug)]
pub struct SyntheticWorld {
    /// Room corner with the smallest coordinates (metres, rig frame, y down).
    pub room_min: Vector3<f64>,
    /// Room corner with the largest coordinates.
    pub room_max: Vector3<f64>,
    /// Spheres inside the room.
    pub balls: Vec<Ball>,
    /// Texture frequency, cycles per metre of the finest octave.
    pub frequency: f64,
    /// Seed of the noise.
    pub seed: u32,
}

impl SyntheticWorld {
    /// A room of 16 × 4.5 × 20 m with five spheres 1.5–6 m from the centre.
    pub fn demo(seed: u32) -> Self {
        let b = |x, y, z, r| Ball {
            centre: Vector3::new(x, y, z),
            radius: r,
        };
        Self {
            room_min: Vector3::new(-7.0, -3.0, -9.0),
            room_max: Vector3::new(9.0, 1.5, 11.0),
            balls: vec![
                b(2.5, 0.0, 3.0, 1.0),
                b(-3.0, -0.5, 1.0, 0.8),
                b(0.5, 0.3, -2.5, 0.7),
                b(-2.0, 0.2, -5.0, 1.5),
                b(5.0, -1.0, -1.0, 1.2),
            ],
            frequency: 2.0,
            seed,
        }
    }

    /// Distance along the unit ray `(origin, dir)` to the first surface and
    /// the hit point, `None` if the origin is outside the room.
    pub fn cast(&self, origin: &Vector3<f64>, dir: &Vector3<f64>) -> Option<(f64, Vector3<f64>)> {
        let mut t_best = f64::INFINITY;
        for a in 0..3 {
            if dir[a].abs() > 1e-12 {
                let bound = if dir[a] > 0.0 {
                    self.room_max[a]
                } else {
                    self.room_min[a]
                };
                let t = (bound - origin[a]) / dir[a];
                if t > 0.0 {
                    t_best = t_best.min(t);
                }
            }
        }
        for b in &self.balls {
            let oc = origin - b.centre;
            let bq = oc.dot(dir);
            let c = oc.norm_squared() - b.radius * b.radius;
            let disc = bq * bq - c;
            if disc >= 0.0 {
                let t = -bq - disc.sqrt();
                if t > 1e-9 && t < t_best {
                    t_best = t;
                }
            }
        }
        t_best.is_finite().then(|| (t_best, origin + dir * t_best))
    }

    /// Grey albedo (0…255) at a world point.
    pub fn albedo(&self, p: &Vector3<f64>) -> f64 {
        let mut v = 0.0;
        let mut amp = 0.5;
        let mut f = self.frequency / 4.0;
        for o in 0..3 {
            v += amp * value_noise(&(p * f), self.seed.wrapping_add(o));
            amp *= 0.6;
            f *= 2.0;
        }
        (128.0 + 160.0 * v).clamp(0.0, 255.0)
    }

    /// Renders every camera of `rig` ([`SyntheticWorld::render`]) as grey images, in
    /// camera order.
    pub fn render_images(&self, rig: &Rig<CAMERAS>) -> Vec<crate::dataset::GreyImage> {
        (0..CAMERAS)
            .map(|k| {
                let (width, height, data) = self.render(rig, k);
                crate::dataset::GreyImage {
                    width,
                    height,
                    data,
                }
            })
            .collect()
    }

    /// Renders camera `k` of `rig` (2×2 supersampled); pixels the camera
    /// cannot unproject are black.
    pub fn render(&self, rig: &Rig<CAMERAS>, k: usize) -> (usize, usize, Vec<u8>) {
        let cam = &rig.cameras()[k];
        let pose = rig.poses()[k];
        let s = cam.image_size();
        let (w, h) = (s.width as usize, s.height as usize);
        let mut img = vec![0u8; w * h];
        img.par_chunks_mut(w).enumerate().for_each(|(y, row)| {
            for (x, out) in row.iter_mut().enumerate() {
                let mut acc = 0.0;
                let mut n = 0;
                for (dx, dy) in [(-0.25, -0.25), (0.25, -0.25), (-0.25, 0.25), (0.25, 0.25)] {
                    let px = Vector2::new(x as f64 + dx, y as f64 + dy);
                    if let Some(ray) = cam.unproject(&px) {
                        let d = pose.transform_vector(&ray);
                        if let Some((_, p)) = self.cast(&pose.translation, &d) {
                            acc += self.albedo(&p);
                            n += 1;
                        }
                    }
                }
                *out = if n > 0 {
                    (acc / n as f64).round() as u8
                } else {
                    0
                };
            }
        });
        (w, h, img)
    }

    /// Ground-truth inverse depth (1/m) of every ray of `grid` from the rig
    /// centre, row-major; 0 where nothing is hit.
    pub fn inverse_depth(&self, grid: &EquirectGrid) -> Vec<f32> {
        let mut out = vec![0f32; grid.len()];
        out.par_chunks_mut(grid.width)
            .enumerate()
            .for_each(|(y, row)| {
                for (x, o) in row.iter_mut().enumerate() {
                    let r = grid.ray(x as f64, y as f64);
                    *o = self
                        .cast(&Vector3::zeros(), &r)
                        .map_or(0.0, |(t, _)| (1.0 / t) as f32);
                }
            });
        out
    }
}

/// Smooth 3D value noise in `[−1, 1]` (trilinear with smoothstep).
fn value_noise(p: &Vector3<f64>, seed: u32) -> f64 {
    let f = p.map(f64::floor);
    let t = p - f;
    let s = t.map(|v| v * v * (3.0 - 2.0 * v));
    let mut v = 0.0;
    for c in 0..8 {
        let o = Vector3::new((c & 1) as f64, ((c >> 1) & 1) as f64, ((c >> 2) & 1) as f64);
        let g = f + o;
        let wgt: f64 = (0..3)
            .map(|a| if o[a] > 0.0 { s[a] } else { 1.0 - s[a] })
            .product();
        v += wgt * hash(g.x as i64, g.y as i64, g.z as i64, seed);
    }
    v
}

fn hash(x: i64, y: i64, z: i64, seed: u32) -> f64 {
    let mut h = (x as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15)
        ^ (y as u64).wrapping_mul(0xC2B2_AE3D_27D4_EB4F)
        ^ (z as u64).wrapping_mul(0x1656_67B1_9E37_79F9)
        ^ u64::from(seed).wrapping_mul(0x27D4_EB2F_1656_67C5);
    h ^= h >> 33;
    h = h.wrapping_mul(0xFF51_AFD7_ED55_8CCD);
    h ^= h >> 33;
    (h >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
}

/// A rig of four 220° Kannala–Brandt (equidistant) cameras of
/// `width × height` pixels, `radius` metres from the centre, facing +z, +x,
/// −z, −x (camera `k` yawed by `k·90°`).
pub fn test_rig(width: u32, height: u32, radius: f64) -> Rig<CAMERAS> {
    let fov = 220f64.to_radians();
    let f = 0.98 * 0.5 * f64::from(width.min(height)) / (0.5 * fov);
    let cam = Camera::KannalaBrandt(
        KannalaBrandt::new(
            [f, f],
            [0.5 * f64::from(width) - 0.5, 0.5 * f64::from(height) - 0.5],
            [0.0; 4],
            ImageSize { width, height },
            fov,
        )
        .expect("valid test camera"),
    );
    let poses: [Se3; CAMERAS] = core::array::from_fn(|k| {
        let yaw = k as f64 * core::f64::consts::FRAC_PI_2;
        Se3::from_axis_angle_translation(
            &Vector3::new(0.0, yaw, 0.0),
            &(Vector3::new(yaw.sin(), 0.0, yaw.cos()) * radius),
        )
    });
    Rig::new(core::array::from_fn(|_| cam.clone()), poses)
}
