//! The Kannala–Brandt model (Kalibr's `pinhole` + `equidistant`), in the
//! atan2 form that stays valid beyond 180°.

use super::error::{check_finite, check_fov, CameraError};
use super::model::{CameraModel, ImageSize};
use nalgebra::{Matrix2x3, Vector2, Vector3};

/// Newton iterations when inverting `d(θ)`.
const NEWTON_ITERATIONS: usize = 20;

/// A Kannala–Brandt camera with four distortion coefficients:
/// `θ = atan2(|(x, y)|, z)`, `d(θ) = θ(1 + k₁θ² + k₂θ⁴ + k₃θ⁶ + k₄θ⁸)`,
/// `u = fx·d·x/|(x, y)| + cx` (and likewise `v`).
#[derive(Clone, Debug, PartialEq)]
pub struct KannalaBrandt {
    /// Focal lengths `(fx, fy)`, pixels per radian.
    pub focal: [f64; 2],
    /// Principal point `(cx, cy)` = `(col, row)`, pixels.
    pub principal: [f64; 2],
    /// Distortion coefficients `k₁…k₄`.
    pub k: [f64; 4],
    size: ImageSize,
    max_fov: f64,
}

impl KannalaBrandt {
    /// Builds the model; `max_fov` is the full field of view in radians, and
    /// `d(θ)` must increase over `[0, max_fov/2]` (else the model folds over).
    pub fn new(
        focal: [f64; 2],
        principal: [f64; 2],
        k: [f64; 4],
        size: ImageSize,
        max_fov: f64,
    ) -> Result<Self, CameraError> {
        check_finite("focal", &focal)?;
        check_finite("principal", &principal)?;
        check_finite("distortion_coeffs", &k)?;
        check_fov(max_fov)?;
        if !(focal[0] > 0.0 && focal[1] > 0.0) {
            return Err(CameraError::OutOfRange {
                field: "focal",
                expected: "positive",
            });
        }
        if size.width == 0 || size.height == 0 {
            return Err(CameraError::ZeroImageSize);
        }
        let cam = Self {
            focal,
            principal,
            k,
            size,
            max_fov,
        };
        let monotonic =
            (0..=200).all(|i| cam.distort(0.5 * max_fov * f64::from(i) / 200.0).1 > 0.0);
        if !monotonic {
            return Err(CameraError::OutOfRange {
                field: "distortion_coeffs",
                expected: "such that d(θ) increases up to max_fov/2",
            });
        }
        Ok(cam)
    }

    /// `(d(θ), d′(θ))`.
    fn distort(&self, theta: f64) -> (f64, f64) {
        let [k1, k2, k3, k4] = self.k;
        let t2 = theta * theta;
        let poly = 1.0 + t2 * (k1 + t2 * (k2 + t2 * (k3 + t2 * k4)));
        let dpoly = 1.0 + t2 * (3.0 * k1 + t2 * (5.0 * k2 + t2 * (7.0 * k3 + t2 * 9.0 * k4)));
        (theta * poly, dpoly)
    }
}

impl CameraModel for KannalaBrandt {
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
        let r = libm::hypot(x, y);
        let rho2 = r * r + z * z;
        let theta = libm::atan2(r, z);
        let (d, dd) = self.distort(theta);
        let [fx, fy] = self.focal;
        let (mx, my, jm) = if r <= 1e-12 * libm::sqrt(rho2) {
            // On the axis (z > 0 there): d/r → 1/z.
            let jm = Matrix2x3::new(1.0 / z, 0.0, 0.0, 0.0, 1.0 / z, 0.0);
            (x / z, y / z, jm)
        } else {
            let r3 = r * r * r;
            let dtheta = [z * x / (r * rho2), z * y / (r * rho2), -r / rho2];
            let dux = [y * y / r3, -x * y / r3, 0.0];
            let duy = [-x * y / r3, x * x / r3, 0.0];
            let mut jm = Matrix2x3::zeros();
            for i in 0..3 {
                jm[(0, i)] = d * dux[i] + x / r * dd * dtheta[i];
                jm[(1, i)] = d * duy[i] + y / r * dd * dtheta[i];
            }
            (d * x / r, d * y / r, jm)
        };
        let px = Vector2::new(fx * mx + self.principal[0], fy * my + self.principal[1]);
        if !self.size.contains(&px) {
            return None;
        }
        let mut j = jm;
        j.row_mut(0).scale_mut(fx);
        j.row_mut(1).scale_mut(fy);
        Some((px, j))
    }

    fn unproject(&self, pixel: &Vector2<f64>) -> Option<Vector3<f64>> {
        if !(pixel.x.is_finite() && pixel.y.is_finite()) || !self.size.contains(pixel) {
            return None;
        }
        let mx = (pixel.x - self.principal[0]) / self.focal[0];
        let my = (pixel.y - self.principal[1]) / self.focal[1];
        let rd = libm::hypot(mx, my);
        let half = 0.5 * self.max_fov;
        if rd > self.distort(half).0 {
            return None;
        }
        let mut theta = rd.min(half);
        for _ in 0..NEWTON_ITERATIONS {
            let (d, dd) = self.distort(theta);
            let step = (d - rd) / dd;
            theta = (theta - step).clamp(0.0, half);
            if step.abs() < 1e-15 {
                break;
            }
        }
        if (self.distort(theta).0 - rd).abs() > 1e-9 {
            return None;
        }
        let (s, c) = (libm::sin(theta), libm::cos(theta));
        if rd <= 0.0 {
            return Some(Vector3::z());
        }
        Some(Vector3::new(s * mx / rd, s * my / rd, c))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::testing::{check_jacobians, check_rejects_invisible, check_round_trip};

    /// An equidistant-like 220° lens with mild distortion.
    fn cam() -> KannalaBrandt {
        KannalaBrandt::new(
            [190.0, 189.0],
            [400.2, 383.7],
            [0.01, -0.002, 0.0005, -0.0001],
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
    fn sees_behind_the_image_plane() {
        // 105° off axis (z < 0) is visible with a 220° lens.
        let a = 105f64.to_radians();
        let p = Vector3::new(libm::sin(a), 0.0, libm::cos(a));
        assert!(p.z < 0.0);
        let px = cam().project(&p).unwrap();
        assert!((cam().unproject(&px).unwrap() - p).norm() < 1e-9);
    }

    #[test]
    fn folding_distortion_is_rejected() {
        let size = ImageSize {
            width: 800,
            height: 768,
        };
        assert!(KannalaBrandt::new(
            [190.0, 190.0],
            [400.0, 384.0],
            [-0.5, 0.0, 0.0, 0.0],
            size,
            3.8
        )
        .is_err());
    }
}
