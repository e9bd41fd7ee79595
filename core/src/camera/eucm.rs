//! The extended unified camera model (Khomutenko et al. 2016), with basalt's
//! parameters `fx, fy, cx, cy, α, β`.

use super::error::{check_finite, check_fov, CameraError};
use super::model::{angle_from_axis, CameraModel, ImageSize};
use nalgebra::{Matrix2x3, Vector2, Vector3};

/// An EUCM camera: `d = √(β(x² + y²) + z²)`, `u = fx·x/(αd + (1−α)z) + cx`.
///
/// The unified model (Kalibr `omni` with parameter `ξ`, no distortion) is
/// the special case `α = ξ/(1+ξ)`, `β = 1`, `f = γ/(1+ξ)`.
#[derive(Clone, Debug, PartialEq)]
pub struct Eucm {
    /// Focal lengths `(fx, fy)`, pixels.
    pub focal: [f64; 2],
    /// Principal point `(cx, cy)` = `(col, row)`, pixels.
    pub principal: [f64; 2],
    /// `α ∈ [0, 1]`.
    pub alpha: f64,
    /// `β > 0`.
    pub beta: f64,
    size: ImageSize,
    max_fov: f64,
}

impl Eucm {
    /// Builds the model; `max_fov` is the full field of view in radians.
    pub fn new(
        focal: [f64; 2],
        principal: [f64; 2],
        alpha: f64,
        beta: f64,
        size: ImageSize,
        max_fov: f64,
    ) -> Result<Self, CameraError> {
        check_finite("focal", &focal)?;
        check_finite("principal", &principal)?;
        check_finite("alpha", &[alpha])?;
        check_finite("beta", &[beta])?;
        check_fov(max_fov)?;
        if !(focal[0] > 0.0 && focal[1] > 0.0) {
            return Err(CameraError::OutOfRange {
                field: "focal",
                expected: "positive",
            });
        }
        if !(0.0..=1.0).contains(&alpha) {
            return Err(CameraError::OutOfRange {
                field: "alpha",
                expected: "in [0, 1]",
            });
        }
        if !(beta > 0.0) {
            return Err(CameraError::OutOfRange {
                field: "beta",
                expected: "positive",
            });
        }
        if size.width == 0 || size.height == 0 {
            return Err(CameraError::ZeroImageSize);
        }
        Ok(Self {
            focal,
            principal,
            alpha,
            beta,
            size,
            max_fov,
        })
    }
}

impl CameraModel for Eucm {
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
        let (a, b) = (self.alpha, self.beta);
        let d = libm::sqrt(b * (x * x + y * y) + z * z);
        let w = if a > 0.5 {
            (1.0 - a) / a
        } else {
            a / (1.0 - a)
        };
        if a > 0.5 && z <= -w * d {
            return None;
        }
        let norm = a * d + (1.0 - a) * z;
        if !(norm > 1e-12 * p.norm()) {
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
        let dnorm = Vector3::new(a * b * x / d, a * b * y / d, a * z / d + 1.0 - a);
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
        let (a, b) = (self.alpha, self.beta);
        let mx = (pixel.x - self.principal[0]) / self.focal[0];
        let my = (pixel.y - self.principal[1]) / self.focal[1];
        let r2 = mx * mx + my * my;
        if a > 0.5 && r2 > 1.0 / (b * (2.0 * a - 1.0)) {
            return None;
        }
        let mz =
            (1.0 - b * a * a * r2) / (a * libm::sqrt(1.0 - (2.0 * a - 1.0) * b * r2) + 1.0 - a);
        let ray = Vector3::new(mx, my, mz);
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

    fn cam() -> Eucm {
        Eucm::new(
            [215.0, 214.0],
            [399.0, 383.0],
            0.62,
            1.05,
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
        assert!(Eucm::new([1.0, 1.0], [4.0, 4.0], 1.5, 1.0, size, 3.0).is_err());
        assert!(Eucm::new([1.0, 1.0], [4.0, 4.0], 0.5, 0.0, size, 3.0).is_err());
    }
}
