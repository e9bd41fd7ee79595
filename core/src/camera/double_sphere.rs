//! The double-sphere model (Usenko, Demmel, Cremers 2018), with Kalibr's /
//! basalt's parameters `fx, fy, cx, cy, ξ, α`.

use super::error::{check_finite, check_fov, CameraError};
use super::model::{angle_from_axis, CameraModel, ImageSize};
use nalgebra::{Matrix2x3, Vector2, Vector3};

/// A double-sphere camera: `d₁ = |p|`, `k = ξd₁ + z`, `d₂ = |(x, y, k)|`,
/// `u = fx·x/(αd₂ + (1−α)k) + cx` (and likewise `v`).
#[derive(Clone, Debug, PartialEq)]
pub struct DoubleSphere {
    /// Focal lengths `(fx, fy)`, pixels.
    pub focal: [f64; 2],
    /// Principal point `(cx, cy)` = `(col, row)`, pixels.
    pub principal: [f64; 2],
    /// Distance between the two spheres' centres, `ξ`.
    pub xi: f64,
    /// Blend between the second sphere and the pinhole, `α ∈ [0, 1)`.
    pub alpha: f64,
    size: ImageSize,
    max_fov: f64,
}

impl DoubleSphere {
    /// Builds the model; `max_fov` is the full field of view in radians.
    pub fn new(
        focal: [f64; 2],
        principal: [f64; 2],
        xi: f64,
        alpha: f64,
        size: ImageSize,
        max_fov: f64,
    ) -> Result<Self, CameraError> {
        check_finite("focal", &focal)?;
        check_finite("principal", &principal)?;
        check_finite("xi", &[xi])?;
        check_finite("alpha", &[alpha])?;
        check_fov(max_fov)?;
        if !(focal[0] > 0.0 && focal[1] > 0.0) {
            return Err(CameraError::OutOfRange {
                field: "focal",
                expected: "positive",
            });
        }
        if !(0.0..1.0).contains(&alpha) {
            return Err(CameraError::OutOfRange {
                field: "alpha",
                expected: "in [0, 1)",
            });
        }
        if !(xi > -1.0) {
            return Err(CameraError::OutOfRange {
                field: "xi",
                expected: "greater than −1",
            });
        }
        if size.width == 0 || size.height == 0 {
            return Err(CameraError::ZeroImageSize);
        }
        Ok(Self {
            focal,
            principal,
            xi,
            alpha,
            size,
            max_fov,
        })
    }

    /// `true` where the model's projection is defined (`z > −w₂·d₁`).
    fn model_valid(&self, p: &Vector3<f64>, d1: f64) -> bool {
        let a = self.alpha;
        let w1 = if a <= 0.5 {
            a / (1.0 - a)
        } else {
            (1.0 - a) / a
        };
        let w2 = (w1 + self.xi) / libm::sqrt(2.0 * w1 * self.xi + self.xi * self.xi + 1.0);
        p.z > -w2 * d1
    }
}

impl CameraModel for DoubleSphere {
    fn image_size(&self) -> ImageSize {
        self.size
    }

    fn max_fov(&self) -> f64 {
        self.max_fov
    }

    fn project_with_jacobian(&self, p: &Vector3<f64>) -> Option<(Vector2<f64>, Matrix2x3<f64>)> {
        if !self.in_fov(p) {
            return None;
        }
        let (x, y, z) = (p.x, p.y, p.z);
        let d1 = p.norm();
        if !self.model_valid(p, d1) {
            return None;
        }
        let k = self.xi * d1 + z;
        let d2 = libm::sqrt(x * x + y * y + k * k);
        let norm = self.alpha * d2 + (1.0 - self.alpha) * k;
        if !(norm > 1e-12 * d1) {
            return None;
        }
        let [fx, fy] = self.focal;
        let px = Vector2::new(
            fx * x / norm + self.principal[0],
            fy * y / norm + self.principal[1],
        );
        if !self.size.contains(&px) {
            return None;
        }
        let dk = Vector3::new(self.xi * x / d1, self.xi * y / d1, self.xi * z / d1 + 1.0);
        let dd2 = (Vector3::new(x, y, 0.0) + dk * k) / d2;
        let dnorm = dd2 * self.alpha + dk * (1.0 - self.alpha);
        let n2 = norm * norm;
        let j = Matrix2x3::new(
            fx * (norm - x * dnorm.x) / n2,
            -fx * x * dnorm.y / n2,
            -fx * x * dnorm.z / n2,
            -fy * y * dnorm.x / n2,
            fy * (norm - y * dnorm.y) / n2,
            -fy * y * dnorm.z / n2,
        );
        Some((px, j))
    }

    fn unproject(&self, pixel: &Vector2<f64>) -> Option<Vector3<f64>> {
        if !(pixel.x.is_finite() && pixel.y.is_finite()) || !self.size.contains(pixel) {
            return None;
        }
        let a = self.alpha;
        let mx = (pixel.x - self.principal[0]) / self.focal[0];
        let my = (pixel.y - self.principal[1]) / self.focal[1];
        let r2 = mx * mx + my * my;
        if a > 0.5 && r2 > 1.0 / (2.0 * a - 1.0) {
            return None;
        }
        let mz = (1.0 - a * a * r2) / (a * libm::sqrt(1.0 - (2.0 * a - 1.0) * r2) + 1.0 - a);
        let disc = mz * mz + (1.0 - self.xi * self.xi) * r2;
        if !(disc >= 0.0) {
            return None;
        }
        let s = (mz * self.xi + libm::sqrt(disc)) / (mz * mz + r2);
        let ray = Vector3::new(s * mx, s * my, s * mz - self.xi);
        let n = ray.norm();
        if !(n > 0.0 && n.is_finite()) || angle_from_axis(&ray) > 0.5 * self.max_fov {
            return None;
        }
        Some(ray / n)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::testing::{check_jacobians, check_rejects_invisible, check_round_trip};

    /// Basalt's EuRoC-like double-sphere calibration, scaled to a 220° lens.
    fn cam() -> DoubleSphere {
        DoubleSphere::new(
            [220.0, 220.0],
            [399.5, 383.5],
            -0.2,
            0.59,
            ImageSize {
                width: 800,
                height: 768,
            },
            220f64.to_radians(),
        )
        .unwrap()
    }

    #[test]
    fn round_trip_and_jacobians() {
        check_round_trip(&cam(), 1e-3);
        check_jacobians(&cam(), 1e-4);
        check_rejects_invisible(&cam());
    }

    #[test]
    fn bad_parameters() {
        let size = ImageSize {
            width: 8,
            height: 8,
        };
        assert!(DoubleSphere::new([1.0, 1.0], [4.0, 4.0], 0.0, 1.0, size, 3.0).is_err());
        assert!(DoubleSphere::new([-1.0, 1.0], [4.0, 4.0], 0.0, 0.5, size, 3.0).is_err());
        assert!(DoubleSphere::new([1.0, 1.0], [f64::NAN, 4.0], 0.0, 0.5, size, 3.0).is_err());
    }
}
