//! Analytic primitives: axis-aligned boxes, capped cylinders along a
//! coordinate axis, spheres, infinite axis-aligned planes and finite
//! axis-aligned rectangles.
//!
//! Every shape offers a ray intersection in `f32` (the renderer's hot path),
//! its outward normal and surface coordinates `(u, v)` in metres for the
//! textures, and an exact `f64` signed distance, which the ground-truth code
//! uses to refine hits and the tests use to check them independently.
//! World frame: metres, y down (the ground is at `y = +h`).

use glam::Vec3;

/// A ray `origin + t·dir`, `dir` of unit length, with its precomputed
/// reciprocal direction.
#[derive(Clone, Copy, Debug)]
pub struct Ray {
    /// Origin, world frame (metres).
    pub origin: Vec3,
    /// Unit direction, world frame.
    pub dir: Vec3,
    /// `1 / dir`, component-wise (±∞ where a component is 0).
    pub inv_dir: Vec3,
}

impl Ray {
    /// A ray from `origin` along the unit vector `dir`.
    #[inline]
    pub fn new(origin: Vec3, dir: Vec3) -> Self {
        Self {
            origin,
            dir,
            inv_dir: dir.recip(),
        }
    }

    /// The point at parameter `t` (metres along the ray).
    #[inline]
    pub fn at(&self, t: f32) -> Vec3 {
        self.origin + self.dir * t
    }
}

/// `min(a, b)` as one `minss` (`f32::min` also orders NaNs, which costs
/// several instructions in the hot loops; rays here carry no NaNs).
#[inline(always)]
pub(crate) fn fmin(a: f32, b: f32) -> f32 {
    if a < b {
        a
    } else {
        b
    }
}

/// `max(a, b)` as one `maxss` (see [`fmin`]).
#[inline(always)]
pub(crate) fn fmax(a: f32, b: f32) -> f32 {
    if a > b {
        a
    } else {
        b
    }
}

/// Component-wise [`fmin`].
#[inline(always)]
pub(crate) fn vmin(a: Vec3, b: Vec3) -> Vec3 {
    Vec3::new(fmin(a.x, b.x), fmin(a.y, b.y), fmin(a.z, b.z))
}

/// Component-wise [`fmax`].
#[inline(always)]
pub(crate) fn vmax(a: Vec3, b: Vec3) -> Vec3 {
    Vec3::new(fmax(a.x, b.x), fmax(a.y, b.y), fmax(a.z, b.z))
}

/// One primitive. Hits from inside a box or sphere return its far side
/// (rooms and enclosing domes are boxes and spheres seen from inside).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Shape {
    /// Axis-aligned box `[min, max]`.
    Box {
        /// Lower corner (metres).
        min: Vec3,
        /// Upper corner (metres).
        max: Vec3,
    },
    /// Capped cylinder whose axis is parallel to coordinate `axis` (0 = x,
    /// 1 = y, 2 = z), through `center` (the other two coordinates in the
    /// cyclic order `axis+1, axis+2`), from `lo` to `hi` along the axis.
    Cylinder {
        /// 0, 1 or 2.
        axis: usize,
        /// Axis position in the two other coordinates.
        center: [f32; 2],
        /// Radius (metres).
        radius: f32,
        /// Start along the axis.
        lo: f32,
        /// End along the axis.
        hi: f32,
    },
    /// Sphere.
    Sphere {
        /// Centre (metres).
        center: Vec3,
        /// Radius (metres).
        radius: f32,
    },
    /// Infinite plane `p[axis] = value`.
    Plane {
        /// 0, 1 or 2.
        axis: usize,
        /// Position along the axis (metres).
        value: f32,
    },
    /// Two-sided rectangle in the plane `p[axis] = value`, spanning
    /// `lo[i] ..= hi[i]` in the two other coordinates (in the cyclic order
    /// `axis+1, axis+2`, as a cylinder's `center`): a wall or floor with
    /// nothing behind it (the test worlds' floors and facades).
    Rect {
        /// 0, 1 or 2.
        axis: usize,
        /// Position along the axis (metres).
        value: f32,
        /// Lower bounds in the two other coordinates (metres).
        lo: [f32; 2],
        /// Upper bounds in the two other coordinates (metres).
        hi: [f32; 2],
    },
}

#[inline]
fn comp(v: Vec3, i: usize) -> f32 {
    match i {
        0 => v.x,
        1 => v.y,
        _ => v.z,
    }
}

#[inline]
fn unit_axis(i: usize, s: f32) -> Vec3 {
    match i {
        0 => Vec3::new(s, 0.0, 0.0),
        1 => Vec3::new(0.0, s, 0.0),
        _ => Vec3::new(0.0, 0.0, s),
    }
}

/// Stable roots of `t² + 2bt + c = 0`, sorted (`None` without real roots).
#[inline]
fn roots(b: f32, c: f32) -> Option<(f32, f32)> {
    let disc = b * b - c;
    if disc < 0.0 {
        return None;
    }
    let sq = disc.sqrt();
    let q = -(b + sq.copysign(b));
    if q == 0.0 {
        return Some((0.0, 0.0));
    }
    let (t0, t1) = (q, c / q);
    Some(if t0 <= t1 { (t0, t1) } else { (t1, t0) })
}

/// [`Shape::sdf`] of the rectangle `p[axis] = value`, `lo ..= hi` in the
/// two other coordinates: the distance to its nearest point, signed by the
/// side of its plane.
fn rect_sdf(p: [f64; 3], axis: usize, value: f32, lo: [f32; 2], hi: [f32; 2]) -> f64 {
    let off = p[axis] - f64::from(value);
    let beyond = |x: f64, lo: f32, hi: f32| (f64::from(lo) - x).max(x - f64::from(hi)).max(0.0);
    let db = beyond(p[(axis + 1) % 3], lo[0], hi[0]);
    let dc = beyond(p[(axis + 2) % 3], lo[1], hi[1]);
    let d = (off * off + db * db + dc * dc).sqrt();
    if off < 0.0 {
        -d
    } else {
        d
    }
}

/// [`Shape::bounds`] of that rectangle: flat along `axis`.
fn rect_bounds(axis: usize, value: f32, lo: [f32; 2], hi: [f32; 2]) -> (Vec3, Vec3) {
    let (b, c) = ((axis + 1) % 3, (axis + 2) % 3);
    let (mut mn, mut mx) = ([value; 3], [value; 3]);
    (mn[b], mn[c], mx[b], mx[c]) = (lo[0], lo[1], hi[0], hi[1]);
    (Vec3::from_array(mn), Vec3::from_array(mx))
}

impl Shape {
    /// The [`Shape::Rect`] with the corners `min` and `max`: the box
    /// `min ..= max` flattened along its thinnest axis (for a rectangle
    /// given by its corners, the axis along which they agree).
    pub fn rect(min: Vec3, max: Vec3) -> Self {
        let extent = (max - min).abs().to_array();
        let axis = (1..3).fold(0, |a, k| if extent[k] < extent[a] { k } else { a });
        let (lo, hi) = (min.min(max).to_array(), min.max(max).to_array());
        let (b, c) = ((axis + 1) % 3, (axis + 2) % 3);
        Shape::Rect {
            axis,
            value: 0.5 * (lo[axis] + hi[axis]),
            lo: [lo[b], lo[c]],
            hi: [hi[b], hi[c]],
        }
    }

    /// Nearest hit with `tmin < t < tmax`: `(t, face)`. Faces: a box's
    /// `2·axis + (0 for the min side, 1 for the max side)`; a cylinder's 0
    /// (side), 1 (cap at `lo`), 2 (cap at `hi`); 0 otherwise.
    #[inline]
    pub fn intersect(&self, ray: &Ray, tmin: f32, tmax: f32) -> Option<(f32, u8)> {
        match *self {
            Shape::Box { min, max } => {
                let t0 = (min - ray.origin) * ray.inv_dir;
                let t1 = (max - ray.origin) * ray.inv_dir;
                let tn = vmin(t0, t1);
                let tf = vmax(t0, t1);
                // argmax of tn and argmin of tf.
                let (mut near, mut na) = (tn.x, 0usize);
                if tn.y > near {
                    near = tn.y;
                    na = 1;
                }
                if tn.z > near {
                    near = tn.z;
                    na = 2;
                }
                let (mut far, mut fa) = (tf.x, 0usize);
                if tf.y < far {
                    far = tf.y;
                    fa = 1;
                }
                if tf.z < far {
                    far = tf.z;
                    fa = 2;
                }
                if !(near <= far) {
                    return None;
                }
                if near > tmin && near < tmax {
                    let side = u8::from(comp(ray.inv_dir, na) < 0.0);
                    Some((near, 2 * na as u8 + side))
                } else if near <= tmin && far > tmin && far < tmax {
                    let side = u8::from(comp(ray.inv_dir, fa) >= 0.0);
                    Some((far, 2 * fa as u8 + side))
                } else {
                    None
                }
            }
            Shape::Sphere { center, radius } => {
                let oc = ray.origin - center;
                let (t0, t1) = roots(oc.dot(ray.dir), oc.length_squared() - radius * radius)?;
                if t0 > tmin && t0 < tmax {
                    Some((t0, 0))
                } else if t1 > tmin && t1 < tmax {
                    Some((t1, 0))
                } else {
                    None
                }
            }
            Shape::Plane { axis, value } => {
                let t = (value - comp(ray.origin, axis)) * comp(ray.inv_dir, axis);
                (t > tmin && t < tmax).then_some((t, 0))
            }
            Shape::Rect {
                axis,
                value,
                lo,
                hi,
            } => {
                let t = (value - comp(ray.origin, axis)) * comp(ray.inv_dir, axis);
                if !(t > tmin && t < tmax) {
                    return None;
                }
                let p = ray.at(t);
                let (b, c) = (comp(p, (axis + 1) % 3), comp(p, (axis + 2) % 3));
                (b >= lo[0] && b <= hi[0] && c >= lo[1] && c <= hi[1]).then_some((t, 0))
            }
            Shape::Cylinder {
                axis,
                center,
                radius,
                lo,
                hi,
            } => {
                let (b, c) = ((axis + 1) % 3, (axis + 2) % 3);
                let ob = comp(ray.origin, b) - center[0];
                let oc = comp(ray.origin, c) - center[1];
                let db = comp(ray.dir, b);
                let dc = comp(ray.dir, c);
                let oa = comp(ray.origin, axis);
                let da = comp(ray.dir, axis);
                let mut best: Option<(f32, u8)> = None;
                let mut limit = tmax;
                let a2 = db * db + dc * dc;
                if a2 > 1e-12 {
                    let inv = 1.0 / a2;
                    if let Some((t0, t1)) = roots(
                        (ob * db + oc * dc) * inv,
                        (ob * ob + oc * oc - radius * radius) * inv,
                    ) {
                        for t in [t0, t1] {
                            if t > tmin && t < limit {
                                let h = oa + da * t;
                                if h >= lo && h <= hi {
                                    best = Some((t, 0));
                                    limit = t;
                                    break;
                                }
                            }
                        }
                    }
                }
                let inv_da = comp(ray.inv_dir, axis);
                for (face, cap) in [(1u8, lo), (2u8, hi)] {
                    let t = (cap - oa) * inv_da;
                    if t > tmin && t < limit {
                        let (pb, pc) = (ob + db * t, oc + dc * t);
                        if pb * pb + pc * pc <= radius * radius {
                            best = Some((t, face));
                            limit = t;
                        }
                    }
                }
                best
            }
        }
    }

    /// The outward unit normal of face `face` where it is the same at
    /// every point (box faces, planes, cylinder caps): what
    /// [`Shape::normal`] returns there; `None` on curved faces.
    #[inline]
    pub fn flat_normal(&self, face: u8) -> Option<Vec3> {
        match *self {
            Shape::Box { .. } => {
                let axis = usize::from(face / 2);
                Some(unit_axis(axis, if face % 2 == 1 { 1.0 } else { -1.0 }))
            }
            Shape::Plane { axis, .. } | Shape::Rect { axis, .. } => Some(unit_axis(axis, -1.0)),
            Shape::Cylinder { axis, .. } => match face {
                1 => Some(unit_axis(axis, -1.0)),
                2 => Some(unit_axis(axis, 1.0)),
                _ => None,
            },
            Shape::Sphere { .. } => None,
        }
    }

    /// Outward unit normal at the surface point `p` of face `face`.
    #[inline]
    pub fn normal(&self, p: Vec3, face: u8) -> Vec3 {
        match *self {
            Shape::Box { .. } => {
                let axis = usize::from(face / 2);
                unit_axis(axis, if face % 2 == 1 { 1.0 } else { -1.0 })
            }
            Shape::Sphere { center, .. } => (p - center).normalize_or_zero(),
            Shape::Plane { axis, .. } | Shape::Rect { axis, .. } => unit_axis(axis, -1.0),
            Shape::Cylinder { axis, center, .. } => match face {
                1 => unit_axis(axis, -1.0),
                2 => unit_axis(axis, 1.0),
                _ => {
                    let (b, c) = ((axis + 1) % 3, (axis + 2) % 3);
                    let mut n = [0.0f32; 3];
                    n[b] = comp(p, b) - center[0];
                    n[c] = comp(p, c) - center[1];
                    Vec3::from_array(n).normalize_or_zero()
                }
            },
        }
    }

    /// Surface coordinates `(u, v)` in metres at `p` on face `face`: on a
    /// face normal to x they are `(z, y)`, normal to y `(x, z)`, normal to z
    /// `(x, y)`; around a cylinder (arc length, axial); on a sphere
    /// (longitude·r, latitude·r).
    #[inline]
    pub fn uv(&self, p: Vec3, face: u8) -> (f32, f32) {
        let planar = |axis: usize| match axis {
            0 => (p.z, p.y),
            1 => (p.x, p.z),
            _ => (p.x, p.y),
        };
        match *self {
            Shape::Box { .. } => planar(usize::from(face / 2)),
            Shape::Plane { axis, .. } | Shape::Rect { axis, .. } => planar(axis),
            Shape::Sphere { center, radius } => {
                let d = p - center;
                let lon = d.x.atan2(d.z);
                let lat = (d.y / radius).clamp(-1.0, 1.0).asin();
                (lon * radius, lat * radius)
            }
            Shape::Cylinder {
                axis,
                center,
                radius,
                ..
            } => {
                let (b, c) = ((axis + 1) % 3, (axis + 2) % 3);
                if face == 0 {
                    let ang = (comp(p, c) - center[1]).atan2(comp(p, b) - center[0]);
                    (ang * radius, comp(p, axis))
                } else {
                    (comp(p, b), comp(p, c))
                }
            }
        }
    }

    /// Exact signed distance (metres, `f64`) from `p` to the surface:
    /// negative inside boxes, cylinders and spheres, the signed offset along
    /// the axis for a plane, and for a rectangle the distance signed by the
    /// side of its plane (so that it is the plane's offset in front of the
    /// rectangle, smooth across it).
    pub fn sdf(&self, p: [f64; 3]) -> f64 {
        let hyp = |a: f64, b: f64| (a * a + b * b).sqrt();
        match *self {
            Shape::Box { min, max } => {
                let mut q = [0.0f64; 3];
                for (i, qi) in q.iter_mut().enumerate() {
                    let lo = f64::from(comp(min, i));
                    let hi = f64::from(comp(max, i));
                    *qi = (p[i] - 0.5 * (lo + hi)).abs() - 0.5 * (hi - lo);
                }
                let outside = q.iter().map(|v| v.max(0.0).powi(2)).sum::<f64>().sqrt();
                let inside = q[0].max(q[1]).max(q[2]).min(0.0);
                outside + inside
            }
            Shape::Sphere { center, radius } => {
                let d = [
                    p[0] - f64::from(center.x),
                    p[1] - f64::from(center.y),
                    p[2] - f64::from(center.z),
                ];
                (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt() - f64::from(radius)
            }
            Shape::Plane { axis, value } => p[axis] - f64::from(value),
            Shape::Rect {
                axis,
                value,
                lo,
                hi,
            } => rect_sdf(p, axis, value, lo, hi),
            Shape::Cylinder {
                axis,
                center,
                radius,
                lo,
                hi,
            } => {
                let (b, c) = ((axis + 1) % 3, (axis + 2) % 3);
                let r = hyp(p[b] - f64::from(center[0]), p[c] - f64::from(center[1]));
                let mid = 0.5 * (f64::from(lo) + f64::from(hi));
                let half = 0.5 * (f64::from(hi) - f64::from(lo));
                let dx = r - f64::from(radius);
                let dy = (p[axis] - mid).abs() - half;
                dx.max(dy).min(0.0) + hyp(dx.max(0.0), dy.max(0.0))
            }
        }
    }

    /// The face (as [`Shape::intersect`] numbers them) whose surface lies
    /// nearest to the point `p` (metres, `f64`): for a point on the surface,
    /// the face it lies on.
    pub fn face_at(&self, p: [f64; 3]) -> u8 {
        match *self {
            Shape::Box { min, max } => {
                let mut best = (f64::INFINITY, 0u8);
                for (i, &pi) in p.iter().enumerate() {
                    for (side, v) in [(0u8, comp(min, i)), (1u8, comp(max, i))] {
                        let d = (pi - f64::from(v)).abs();
                        if d < best.0 {
                            best = (d, 2 * i as u8 + side);
                        }
                    }
                }
                best.1
            }
            Shape::Cylinder {
                axis,
                center,
                radius,
                lo,
                hi,
            } => {
                let (b, c) = ((axis + 1) % 3, (axis + 2) % 3);
                let r = ((p[b] - f64::from(center[0])).powi(2)
                    + (p[c] - f64::from(center[1])).powi(2))
                .sqrt();
                let side = (r - f64::from(radius)).abs();
                let cap_lo = (p[axis] - f64::from(lo)).abs();
                let cap_hi = (p[axis] - f64::from(hi)).abs();
                if side <= cap_lo && side <= cap_hi {
                    0
                } else if cap_lo <= cap_hi {
                    1
                } else {
                    2
                }
            }
            Shape::Sphere { .. } | Shape::Plane { .. } | Shape::Rect { .. } => 0,
        }
    }

    /// The axis-aligned bounds `(min, max)`; `None` for an infinite plane.
    pub fn bounds(&self) -> Option<(Vec3, Vec3)> {
        match *self {
            Shape::Box { min, max } => Some((min, max)),
            Shape::Sphere { center, radius } => Some((center - radius, center + radius)),
            Shape::Plane { .. } => None,
            Shape::Rect {
                axis,
                value,
                lo,
                hi,
            } => Some(rect_bounds(axis, value, lo, hi)),
            Shape::Cylinder {
                axis,
                center,
                radius,
                lo,
                hi,
            } => {
                let (b, c) = ((axis + 1) % 3, (axis + 2) % 3);
                let mut mn = [0.0f32; 3];
                let mut mx = [0.0f32; 3];
                mn[axis] = lo;
                mx[axis] = hi;
                mn[b] = center[0] - radius;
                mx[b] = center[0] + radius;
                mn[c] = center[1] - radius;
                mx[c] = center[1] + radius;
                Some((Vec3::from_array(mn), Vec3::from_array(mx)))
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn check_hit_on_surface(s: &Shape, ray: &Ray) {
        let (t, face) = s.intersect(ray, 1e-4, 1e9).expect("hit");
        let p = ray.at(t);
        let d = s.sdf([p.x as f64, p.y as f64, p.z as f64]);
        assert!(d.abs() < 1e-4 * (1.0 + t as f64), "{s:?}: sdf {d}");
        let n = s.normal(p, face);
        assert!((n.length() - 1.0).abs() < 1e-5);
    }

    #[test]
    fn hits_lie_on_the_surfaces() {
        let o = Vec3::new(0.1, -0.2, 0.05);
        let shapes = [
            Shape::Box {
                min: Vec3::new(2.0, -1.0, -1.0),
                max: Vec3::new(3.0, 1.0, 1.0),
            },
            Shape::Sphere {
                center: Vec3::new(4.0, 0.3, 0.2),
                radius: 1.0,
            },
            Shape::Cylinder {
                axis: 1,
                center: [3.0, 0.0],
                radius: 0.5,
                lo: -2.0,
                hi: 2.0,
            },
            Shape::Plane {
                axis: 0,
                value: 5.0,
            },
            Shape::Rect {
                axis: 0,
                value: 5.0,
                lo: [-1.0, -1.0],
                hi: [1.0, 2.0],
            },
        ];
        for s in &shapes {
            let c = s
                .bounds()
                .map_or(Vec3::new(5.0, 0.0, 0.0), |(a, b)| 0.5 * (a + b));
            for k in 0..20 {
                let jitter = Vec3::new(
                    0.0,
                    (k as f32 * 0.37).sin() * 0.3,
                    (k as f32 * 0.71).cos() * 0.3,
                );
                let dir = (c + jitter - o).normalize();
                check_hit_on_surface(s, &Ray::new(o, dir));
            }
        }
        // Seen from inside, a box returns its far wall.
        let room = Shape::Box {
            min: Vec3::splat(-5.0),
            max: Vec3::splat(5.0),
        };
        let ray = Ray::new(Vec3::ZERO, Vec3::new(1.0, 0.0, 0.0));
        let (t, face) = room.intersect(&ray, 1e-4, 1e9).unwrap();
        assert!((t - 5.0).abs() < 1e-6 && face == 1);
        assert_eq!(room.normal(ray.at(t), face), Vec3::X);
    }

    #[test]
    fn a_rectangle_is_hit_within_its_bounds_from_either_side() {
        // The floor y = 2 over z ∈ [−1, 3], x ∈ [0, 1].
        let rect = Shape::Rect {
            axis: 1,
            value: 2.0,
            lo: [-1.0, 0.0],
            hi: [3.0, 1.0],
        };
        for (oy, dy) in [(0.0f32, 1.0f32), (4.0, -1.0)] {
            let ray = Ray::new(Vec3::new(0.5, oy, 1.0), Vec3::new(0.0, dy, 0.0));
            let (t, _) = rect.intersect(&ray, 1e-4, 1e9).expect("hit");
            assert!((t - 2.0).abs() < 1e-6, "{t}");
        }
        // Beside it (x = 1.5), and beyond its far end along z.
        let beside = Ray::new(Vec3::new(1.5, 0.0, 1.0), Vec3::Y);
        assert!(rect.intersect(&beside, 1e-4, 1e9).is_none());
        let beyond = Ray::new(Vec3::new(0.5, 0.0, 3.2), Vec3::Y);
        assert!(rect.intersect(&beyond, 1e-4, 1e9).is_none());
        // Signed by the side of the plane, the distance to the nearest
        // point of the rectangle.
        assert!((rect.sdf([0.5, 1.5, 1.0]) + 0.5).abs() < 1e-12);
        assert!((rect.sdf([0.5, 3.0, 4.0]) - 2f64.sqrt()).abs() < 1e-12);
        assert!((rect.sdf([2.0, 2.0, 1.0]) - 1.0).abs() < 1e-12);
        let (lo, hi) = rect.bounds().unwrap();
        assert_eq!(
            (lo, hi),
            (Vec3::new(0.0, 2.0, -1.0), Vec3::new(1.0, 2.0, 3.0))
        );
        assert_eq!(Shape::rect(hi, lo), rect);
    }
}
