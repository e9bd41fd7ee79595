//! Landmarks from a 360° depth map: the "+" of ROVO+.
//!
//! The sweep's depth map is centred on the rig, not on a camera: it gives the
//! distance `D(u)` from the rig origin to the scene along a unit direction
//! `u` of the rig frame. A feature seen by camera `c` along the bearing `b`
//! lies on the ray `X(s) = C + s·d` (`C` the camera centre, `d = R_rig_cam·b`,
//! both in the rig frame), so its point is the `s` at which the ray meets the
//! surface: `|X(s)| = D(X(s)/|X(s)|)`. [`point_from_rig_depth`] solves that by
//! fixed-point iteration, which converges in a few steps wherever the surface
//! is smooth (the camera centre is 0.6 m from the origin, scene points metres
//! away), and refuses where it does not: at depth edges, where the ray and the
//! map's ray see different surfaces.

use crate::math::Se3;
use crate::sweep::{EquirectGrid, InverseDepthHypotheses};
use nalgebra::Vector3;

/// A depth of the map along one direction, with the map's confidence in it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DepthSample {
    /// Distance from the rig origin to the surface, metres.
    pub depth: f64,
    /// Confidence in `[0, 1]` (1 for ground truth).
    pub confidence: f32,
}

/// The scene's distance from the rig origin along directions of the rig
/// frame: a 360° depth map, estimated or true.
pub trait RigDepth {
    /// Depth along the unit direction `dir_rig` (rig frame), `None` where the
    /// map has none (outside its latitude range, no surface, unreliable).
    fn depth_along(&self, dir_rig: &Vector3<f64>) -> Option<DepthSample>;
}

/// How a map value decodes to inverse depth (1/m).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum MapEncoding {
    /// The value is an inverse depth, 1/m (the datasets' ground truth).
    InverseDepth,
    /// The value is an inverse-depth index of these hypotheses (the sweep's
    /// output).
    Index(InverseDepthHypotheses),
}

/// An equirectangular map of the rig's surroundings (row-major `W × H`
/// values on `grid`) read as [`RigDepth`].
///
/// A direction takes the bilinear interpolation of the inverse depth of its
/// 2 × 2 neighbourhood, and only where the four agree to within `max_spread`
/// (relative inverse depth): interpolating across a depth edge would invent
/// a surface between the foreground and the background. (The nearest pixel
/// alone is not enough: on the ground seen at a grazing angle, depth changes
/// by percents from one map pixel to the next.)
#[derive(Clone, Copy, Debug)]
pub struct EquirectDepth<'a> {
    grid: EquirectGrid,
    values: &'a [f32],
    confidence: Option<&'a [f32]>,
    encoding: MapEncoding,
    max_spread: f64,
    max_depth: f64,
}

/// Why an [`EquirectDepth`] could not be made.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum DepthMapError {
    /// The values (or confidences) do not hold `W·H` entries.
    SizeMismatch {
        /// Entries the grid needs.
        expected: usize,
        /// Entries given.
        got: usize,
    },
}

impl<'a> EquirectDepth<'a> {
    /// A view of `values` (and optionally per-pixel `confidence`) on `grid`;
    /// depths beyond `max_depth` metres are treated as unknown (far points
    /// carry no translation). Neighbourhoods spreading more than 5 % in
    /// inverse depth count as edges.
    pub fn new(
        grid: EquirectGrid,
        values: &'a [f32],
        confidence: Option<&'a [f32]>,
        encoding: MapEncoding,
        max_depth: f64,
    ) -> Result<Self, DepthMapError> {
        let expected = grid.len();
        for got in [Some(values.len()), confidence.map(<[f32]>::len)]
            .into_iter()
            .flatten()
        {
            if got != expected {
                return Err(DepthMapError::SizeMismatch { expected, got });
            }
        }
        Ok(Self {
            grid,
            values,
            confidence,
            encoding,
            max_spread: 0.05,
            max_depth,
        })
    }

    fn inverse_depth(&self, x: usize, y: usize) -> Option<f64> {
        let v = f64::from(*self.values.get(y * self.grid.width + x)?);
        let inv = match self.encoding {
            MapEncoding::InverseDepth => v,
            MapEncoding::Index(h) => {
                if !(v >= 0.0 && v <= (h.count - 1) as f64) {
                    return None;
                }
                h.inverse_depth(v)
            }
        };
        (inv > 0.0 && inv.is_finite()).then_some(inv)
    }
}

impl RigDepth for EquirectDepth<'_> {
    fn depth_along(&self, dir_rig: &Vector3<f64>) -> Option<DepthSample> {
        let (fx, fy) = self.grid.pixel_of(dir_rig)?;
        let (w, h) = (self.grid.width, self.grid.height);
        let (gx, gy) = (libm::floor(fx), libm::floor(fy).max(0.0));
        let (ax, ay) = (fx - gx, (fy - gy).clamp(0.0, 1.0));
        let x0 = gx as usize % w;
        let y0 = (gy as usize).min(h - 1);
        let (x1, y1) = ((x0 + 1) % w, (y0 + 1).min(h - 1));
        let corners = [
            self.inverse_depth(x0, y0)?,
            self.inverse_depth(x1, y0)?,
            self.inverse_depth(x0, y1)?,
            self.inverse_depth(x1, y1)?,
        ];
        let lo = corners.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = corners.iter().copied().fold(0.0, f64::max);
        if hi - lo > self.max_spread * lo {
            return None;
        }
        // One surface under the four samples: bilinear in inverse depth.
        let top = corners[0] + (corners[1] - corners[0]) * ax;
        let bottom = corners[2] + (corners[3] - corners[2]) * ax;
        let inv = top + (bottom - top) * ay;
        let (near_x, near_y) = (
            if ax < 0.5 { x0 } else { x1 },
            if ay < 0.5 { y0 } else { y1 },
        );
        let depth = 1.0 / inv;
        if depth > self.max_depth {
            return None;
        }
        let confidence = match self.confidence {
            Some(c) => *c.get(near_y * w + near_x)?,
            None => 1.0,
        };
        Some(DepthSample { depth, confidence })
    }
}

/// The point (rig frame, metres) where the bearing `bearing` of the camera
/// at `T_rig_cam` meets the surface of `map`, and the map's confidence;
/// `None` where the map has no depth or the iteration does not settle (an
/// edge, a ray that leaves the map's latitude range).
pub fn point_from_rig_depth(
    map: &dyn RigDepth,
    T_rig_cam: &Se3,
    bearing: &Vector3<f64>,
) -> Option<(Vector3<f64>, f32)> {
    const STEPS: usize = 8;
    let c = T_rig_cam.transform_point(&Vector3::zeros());
    let d = T_rig_cam.transform_vector(bearing).normalize();
    let cd = c.dot(&d);
    let cc = c.norm_squared();
    // Start from the map's depth along the camera's own ray direction.
    let mut s = map.depth_along(&d)?.depth;
    for _ in 0..STEPS {
        let x = c + d * s;
        let sample = map.depth_along(&x)?;
        // |C + s·d| = D  ⇔  s = −C·d + √((C·d)² − |C|² + D²), the far root.
        let disc = cd * cd - cc + sample.depth * sample.depth;
        if !(disc >= 0.0) {
            return None;
        }
        let next = -cd + libm::sqrt(disc);
        if !(next > 0.0) {
            return None;
        }
        let settled = (next - s).abs() <= 1e-6 * next;
        s = next;
        if settled {
            return Some((c + d * s, sample.confidence));
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A sphere of radius `r` around the rig origin, and a plane.
    struct Sphere(f64);
    impl RigDepth for Sphere {
        fn depth_along(&self, _dir: &Vector3<f64>) -> Option<DepthSample> {
            Some(DepthSample {
                depth: self.0,
                confidence: 0.5,
            })
        }
    }

    /// The plane `z = z0` of the rig frame.
    struct Plane(f64);
    impl RigDepth for Plane {
        fn depth_along(&self, dir: &Vector3<f64>) -> Option<DepthSample> {
            let u = dir.normalize();
            (u.z > 0.05).then(|| DepthSample {
                depth: self.0 / u.z,
                confidence: 1.0,
            })
        }
    }

    fn camera_facing_x() -> Se3 {
        Se3::from_axis_angle_translation(
            &Vector3::new(0.0, core::f64::consts::FRAC_PI_2, 0.0),
            &Vector3::new(0.6, 0.0, 0.0),
        )
    }

    #[test]
    fn a_camera_ray_meets_the_sphere_of_the_map() {
        let T = camera_facing_x();
        let b = Vector3::new(0.3, -0.1, 0.5).normalize();
        let (p, conf) = point_from_rig_depth(&Sphere(7.0), &T, &b).unwrap();
        assert!((p.norm() - 7.0).abs() < 1e-9);
        let b_back = T.inverse().transform_point(&p).normalize();
        assert!((b_back - b).norm() < 1e-9);
        assert_eq!(conf, 0.5);
    }

    #[test]
    fn a_camera_ray_meets_a_plane_off_the_rig_centre() {
        let T = camera_facing_x();
        // Camera 1 looks along rig +x; a ray turned 60° towards +z hits z = 4.
        let b = Vector3::new(-libm::sin(1.0), 0.2, libm::cos(1.0)).normalize();
        let (p, _) = point_from_rig_depth(&Plane(4.0), &T, &b).unwrap();
        assert!((p.z - 4.0).abs() < 1e-5, "{p:?}");
        let b_back = T.inverse().transform_point(&p).normalize();
        assert!((b_back - b).norm() < 1e-9);
    }

    #[test]
    fn equirect_map_reads_inverse_depth_and_refuses_edges() {
        let grid = EquirectGrid::new(64, 16, core::f64::consts::FRAC_PI_4);
        let mut values = [0.25f32; 64 * 16];
        // A near object (1 m) in columns 40..48.
        for y in 0..16 {
            for x in 40..48 {
                values[y * 64 + x] = 1.0;
            }
        }
        let map =
            EquirectDepth::new(grid, &values, None, MapEncoding::InverseDepth, 100.0).unwrap();
        let ahead = map.depth_along(&Vector3::z()).unwrap();
        assert!((ahead.depth - 4.0).abs() < 1e-6);
        let mid = grid.ray(44.0, 8.0);
        assert!((map.depth_along(&mid).unwrap().depth - 1.0).abs() < 1e-6);
        let edge = grid.ray(39.5, 8.0);
        assert!(map.depth_along(&edge).is_none());
        assert!(map.depth_along(&Vector3::new(0.0, 1.0, 0.1)).is_none()); // beyond ±45°
        let far = EquirectDepth::new(grid, &values, None, MapEncoding::InverseDepth, 3.0).unwrap();
        assert!(far.depth_along(&Vector3::z()).is_none());
        assert_eq!(
            EquirectDepth::new(grid, &values[1..], None, MapEncoding::InverseDepth, 9.0)
                .unwrap_err(),
            DepthMapError::SizeMismatch {
                expected: 1024,
                got: 1023
            }
        );
    }

    #[test]
    fn index_maps_decode_through_their_hypotheses() {
        let grid = EquirectGrid::new(8, 4, core::f64::consts::FRAC_PI_4);
        let h = InverseDepthHypotheses::from_min_depth(192, 0.5);
        let index = h.index(1.0 / 8.0) as f32;
        let mut values = [index; 32];
        let conf = [0.75f32; 32];
        let map =
            EquirectDepth::new(grid, &values, Some(&conf), MapEncoding::Index(h), 50.0).unwrap();
        let s = map.depth_along(&Vector3::z()).unwrap();
        assert!((s.depth - 8.0).abs() < 1e-4);
        assert_eq!(s.confidence, 0.75);
        values.fill(-1.0);
        let bad = EquirectDepth::new(grid, &values, None, MapEncoding::Index(h), 50.0).unwrap();
        assert!(bad.depth_along(&Vector3::z()).is_none());
    }
}
