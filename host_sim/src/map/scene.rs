//! Analytic test worlds for mapping: rectangles, spheres and boxes in the
//! world frame (metres, y down like the rig), with exact ray casting (to
//! render ground-truth inverse-depth maps) and exact surface distances and
//! samples (to score meshes).

use crate::io::MapF32;
use omnislam_core::math::{Se3, Vector3};
use omnislam_core::sweep::EquirectGrid;

type V3 = Vector3<f64>;

/// One analytic surface.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum AnalyticShape {
    /// The rectangle `centre + a·u + b·v`, `a, b ∈ [−1, 1]` (`u ⟂ v` are
    /// half-extent vectors).
    Rect {
        /// Centre, metres.
        centre: V3,
        /// First half-extent vector, metres.
        u: V3,
        /// Second half-extent vector (orthogonal to `u`), metres.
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

impl AnalyticShape {
    /// Smallest `t > 0` with `o + t·d` on the surface (`d` unit).
    pub fn intersect(&self, o: &V3, d: &V3) -> Option<f64> {
        const EPS: f64 = 1e-9;
        match *self {
            AnalyticShape::Rect { centre, u, v } => {
                let n = u.cross(&v);
                let den = n.dot(d);
                if den.abs() < 1e-12 {
                    return None;
                }
                let t = n.dot(&(centre - o)) / den;
                if t <= EPS {
                    return None;
                }
                let r = o + d * t - centre;
                let (a, b) = (r.dot(&u) / u.norm_squared(), r.dot(&v) / v.norm_squared());
                (a.abs() <= 1.0 && b.abs() <= 1.0).then_some(t)
            }
            AnalyticShape::Sphere { centre, radius } => {
                let oc = o - centre;
                let b = oc.dot(d);
                let c = oc.norm_squared() - radius * radius;
                let disc = b * b - c;
                if disc < 0.0 {
                    return None;
                }
                let s = disc.sqrt();
                [-b - s, -b + s].into_iter().find(|&t| t > EPS)
            }
            AnalyticShape::Cuboid { min, max } => {
                let (mut t0, mut t1) = (f64::NEG_INFINITY, f64::INFINITY);
                for k in 0..3 {
                    if d[k].abs() < 1e-15 {
                        if o[k] < min[k] || o[k] > max[k] {
                            return None;
                        }
                    } else {
                        let a = (min[k] - o[k]) / d[k];
                        let b = (max[k] - o[k]) / d[k];
                        t0 = t0.max(a.min(b));
                        t1 = t1.min(a.max(b));
                    }
                }
                if t0 > t1 {
                    return None;
                }
                [t0, t1].into_iter().find(|&t| t > EPS)
            }
        }
    }

    /// Unsigned distance from `p` to the surface, metres.
    pub fn distance(&self, p: &V3) -> f64 {
        match *self {
            AnalyticShape::Rect { centre, u, v } => {
                let r = p - centre;
                let a = (r.dot(&u) / u.norm_squared()).clamp(-1.0, 1.0);
                let b = (r.dot(&v) / v.norm_squared()).clamp(-1.0, 1.0);
                (r - u * a - v * b).norm()
            }
            AnalyticShape::Sphere { centre, radius } => ((p - centre).norm() - radius).abs(),
            AnalyticShape::Cuboid { min, max } => {
                let c = (min + max) * 0.5;
                let h = (max - min) * 0.5;
                let q = (p - c).abs() - h;
                let outside = q.map(|x| x.max(0.0)).norm();
                let inside = q.x.max(q.y).max(q.z).min(0.0);
                (outside + inside).abs()
            }
        }
    }

    /// Points on the surface about `spacing` metres apart.
    pub fn sample(&self, spacing: f64) -> Vec<V3> {
        let mut out = Vec::new();
        let grid = |centre: V3, u: V3, v: V3, out: &mut Vec<V3>| {
            let nu = ((2.0 * u.norm() / spacing).ceil() as usize).max(1);
            let nv = ((2.0 * v.norm() / spacing).ceil() as usize).max(1);
            for i in 0..=nu {
                for j in 0..=nv {
                    let a = -1.0 + 2.0 * i as f64 / nu as f64;
                    let b = -1.0 + 2.0 * j as f64 / nv as f64;
                    out.push(centre + u * a + v * b);
                }
            }
        };
        match *self {
            AnalyticShape::Rect { centre, u, v } => grid(centre, u, v, &mut out),
            AnalyticShape::Sphere { centre, radius } => {
                let n = ((4.0 * std::f64::consts::PI * radius * radius) / (spacing * spacing))
                    .ceil() as usize;
                let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
                for i in 0..n.max(1) {
                    let y = 1.0 - 2.0 * (i as f64 + 0.5) / n as f64;
                    let r = (1.0 - y * y).sqrt();
                    let th = golden * i as f64;
                    out.push(centre + V3::new(r * th.cos(), y, r * th.sin()) * radius);
                }
            }
            AnalyticShape::Cuboid { min, max } => {
                let c = (min + max) * 0.5;
                let h = (max - min) * 0.5;
                for k in 0..3 {
                    let (a, b) = ((k + 1) % 3, (k + 2) % 3);
                    let mut u = V3::zeros();
                    u[a] = h[a];
                    let mut v = V3::zeros();
                    v[b] = h[b];
                    for s in [-1.0, 1.0] {
                        let mut fc = c;
                        fc[k] += s * h[k];
                        grid(fc, u, v, &mut out);
                    }
                }
            }
        }
        out
    }
}

/// A world of analytic shapes.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct AnalyticScene {
    /// The shapes.
    pub shapes: Vec<AnalyticShape>,
}

impl AnalyticScene {
    /// Distance along the unit ray `o + t·d` to the first surface.
    pub fn cast(&self, o: &V3, d: &V3) -> Option<f64> {
        self.shapes
            .iter()
            .filter_map(|s| s.intersect(o, d))
            .min_by(f64::total_cmp)
    }

    /// Unsigned distance from `p` to the nearest surface, metres.
    pub fn distance(&self, p: &V3) -> f64 {
        self.shapes
            .iter()
            .map(|s| s.distance(p))
            .fold(f64::INFINITY, f64::min)
    }

    /// Ground-truth inverse depth (1/m, 0 where no surface is hit) on `grid`
    /// seen from `T_world_rig`, as the public datasets store it.
    pub fn render_inverse_depth(&self, grid: &EquirectGrid, T_world_rig: &Se3) -> MapF32 {
        let o = T_world_rig.translation;
        let mut m = MapF32::filled(grid.width, grid.height, 0.0);
        for y in 0..grid.height {
            for x in 0..grid.width {
                let d = T_world_rig.transform_vector(&grid.ray(x as f64, y as f64));
                if let Some(t) = self.cast(&o, &d) {
                    m.data[y * grid.width + x] = (1.0 / t) as f32;
                }
            }
        }
        m
    }

    /// Points on every surface about `spacing` metres apart.
    pub fn sample_surface(&self, spacing: f64) -> Vec<V3> {
        self.shapes.iter().flat_map(|s| s.sample(spacing)).collect()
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
    fn casts_hit_the_surfaces_they_report() {
        let s = AnalyticScene::street_canyon();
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
                    assert!(s.distance(&p) < 1e-4 * p.norm().max(1.0), "{p:?}");
                }
            }
        }
        assert!(hits > 500);
        for sh in &s.shapes {
            for p in sh.sample(0.5) {
                assert!(sh.distance(&p) < 1e-9);
            }
        }
    }
}
