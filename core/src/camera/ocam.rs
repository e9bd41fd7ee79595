//! Scaramuzza's omnidirectional model (OCamCalib), exactly as the OmniMVS
//! configs store it.
//!
//! OCamCalib works in its own frame: `xₛ` along image rows, `yₛ` along
//! columns, `zₛ` *into* the lens. omnislam's camera frame (x right = columns,
//! y down = rows, z forward) relates to it by `(x, y, z) = (yₛ, xₛ, −zₛ)`.
//!
//! * Unprojection (`cam2world`): the pixel, relative to `center = (row, col)`
//!   and through the inverse of the affine matrix `[[c, d], [e, 1]]`, gives
//!   `(xₛ, yₛ)` at radius `ρ`; then `zₛ = poly(ρ)`.
//! * Projection is the **exact inverse** of that: the radius `ρ` with
//!   `atan2(poly(ρ), ρ) = θ` for the point's elevation `θ = atan2(zₛ, |xₛ,yₛ|)`.
//!   OCamCalib's `inv_poly(θ)` is only a fit of that inverse (loose for some
//!   calibrations: several pixels), so it serves as the starting point of a
//!   few Newton steps on `poly` ([`Ocam::project_inv_poly`] keeps the raw fit
//!   for comparison).

use super::error::{check_finite, check_fov, CameraError};
use super::model::{angle_from_axis, CameraModel, ImageSize};
use super::polynomial;
use heapless::Vec;
use nalgebra::{Matrix2x3, Vector2, Vector3};

/// Most polynomial coefficients an [`Ocam`] holds (per polynomial).
pub const OCAM_MAX_COEFFS: usize = 24;

/// Newton iterations of the exact projection (it converges in 2–4).
const NEWTON_ITERATIONS: usize = 12;

/// An OCamCalib camera.
#[derive(Clone, Debug, PartialEq)]
pub struct Ocam {
    /// `poly`: `zₛ = Σ aᵢ ρⁱ`, `ρ` in pixels (OCamCalib's `ss`).
    poly: Vec<f64, OCAM_MAX_COEFFS>,
    /// `inv_poly`: `ρ ≈ Σ bᵢ θⁱ`, `θ` in radians (OCamCalib's `invpol`).
    inv_poly: Vec<f64, OCAM_MAX_COEFFS>,
    /// Distortion centre `(row, col)`, pixels.
    center: [f64; 2],
    /// Affine parameters `(c, d, e)`.
    affine: [f64; 3],
    size: ImageSize,
    max_fov: f64,
}

impl Ocam {
    /// Builds the model from OmniMVS/OCamCalib parameters: `poly` and
    /// `inv_poly` coefficients (increasing degree, *without* the leading
    /// count that the files carry), `center = (row, col)` in pixels, `affine
    /// = (c, d, e)`, the image size and the full field of view `max_fov` in
    /// radians.
    pub fn new(
        poly: &[f64],
        inv_poly: &[f64],
        center: [f64; 2],
        affine: [f64; 3],
        size: ImageSize,
        max_fov: f64,
    ) -> Result<Self, CameraError> {
        let poly = coefficients("poly", poly)?;
        let inv_poly = coefficients("inv_poly", inv_poly)?;
        check_finite("center", &center)?;
        check_finite("affine", &affine)?;
        check_fov(max_fov)?;
        if size.width == 0 || size.height == 0 {
            return Err(CameraError::ZeroImageSize);
        }
        let [c, d, e] = affine;
        if (c - d * e).abs() < 1e-9 {
            return Err(CameraError::SingularAffine);
        }
        if !(poly[0] < 0.0) {
            // zₛ(0) < 0: the optical axis looks out of the lens.
            return Err(CameraError::OutOfRange {
                field: "poly",
                expected: "with a negative constant term",
            });
        }
        Ok(Self {
            poly,
            inv_poly,
            center,
            affine,
            size,
            max_fov,
        })
    }

    /// `poly` coefficients (increasing degree).
    pub fn poly(&self) -> &[f64] {
        &self.poly
    }

    /// `inv_poly` coefficients (increasing degree).
    pub fn inv_poly(&self) -> &[f64] {
        &self.inv_poly
    }

    /// Distortion centre `(row, col)`, pixels.
    pub fn center(&self) -> [f64; 2] {
        self.center
    }

    /// Affine parameters `(c, d, e)`.
    pub fn affine(&self) -> [f64; 3] {
        self.affine
    }

    /// Sensor-plane offset `(a, b)` (OCamCalib frame, pixels) → pixel `(col, row)`.
    fn to_pixel(&self, a: f64, b: f64) -> Vector2<f64> {
        let [c, d, e] = self.affine;
        Vector2::new(e * a + b + self.center[1], c * a + d * b + self.center[0])
    }

    /// Elevation `θ` and the radial unit vector for `p_cam`, `None` when not visible.
    fn elevation(&self, p: &Vector3<f64>) -> Option<(f64, f64, f64, f64)> {
        if !self.in_fov(p) {
            return None;
        }
        let (xs, ys, zs) = (p.y, p.x, -p.z);
        let n = libm::hypot(xs, ys);
        Some((libm::atan2(zs, n), xs, ys, n))
    }

    /// Exact radius `ρ` (pixels) for elevation `θ`: root of
    /// `f(ρ) = poly(ρ)·cos θ − ρ·sin θ` by Newton's method from `inv_poly(θ)`.
    /// Returns `(ρ, dρ/dθ)`.
    fn radius(&self, theta: f64) -> Option<(f64, f64)> {
        let (s, c) = (libm::sin(theta), libm::cos(theta));
        let mut rho = polynomial::eval(&self.inv_poly, theta).max(0.0);
        let mut converged = false;
        for _ in 0..NEWTON_ITERATIONS {
            let (p, dp) = polynomial::eval_with_derivative(&self.poly, rho);
            let f = p * c - rho * s;
            let df = dp * c - s;
            if !(df.abs() > 1e-12) {
                return None;
            }
            let step = f / df;
            rho -= step;
            if step.abs() <= 1e-13 * (1.0 + rho.abs()) {
                converged = true;
                break;
            }
        }
        if !converged || !(rho >= 0.0) || !rho.is_finite() {
            return None;
        }
        let (p, dp) = polynomial::eval_with_derivative(&self.poly, rho);
        let df = dp * c - s;
        // ∂f/∂θ = −p sin θ − ρ cos θ; dρ/dθ = −(∂f/∂θ)/(∂f/∂ρ).
        let drho = (p * s + rho * c) / df;
        // A root on a falling branch of the model is not the lens' mapping.
        if !(drho > 0.0) {
            return None;
        }
        Some((rho, drho))
    }

    /// OCamCalib's own `world2cam`: the pixel from the `inv_poly` fit alone,
    /// without refinement. An approximation of [`CameraModel::project`]; use
    /// it only to measure how good a file's `inv_poly` is.
    pub fn project_inv_poly(&self, p_cam: &Vector3<f64>) -> Option<Vector2<f64>> {
        let (theta, xs, ys, n) = self.elevation(p_cam)?;
        let rho = polynomial::eval(&self.inv_poly, theta);
        let (a, b) = if n > 0.0 {
            (xs / n * rho, ys / n * rho)
        } else {
            (0.0, 0.0)
        };
        let px = self.to_pixel(a, b);
        self.size.contains(&px).then_some(px)
    }
}

fn coefficients(
    field: &'static str,
    values: &[f64],
) -> Result<Vec<f64, OCAM_MAX_COEFFS>, CameraError> {
    check_finite(field, values)?;
    if values.is_empty() {
        return Err(CameraError::PolynomialLength {
            field,
            len: 0,
            capacity: OCAM_MAX_COEFFS,
        });
    }
    Vec::from_slice(values).map_err(|_| CameraError::PolynomialLength {
        field,
        len: values.len(),
        capacity: OCAM_MAX_COEFFS,
    })
}

impl CameraModel for Ocam {
    fn image_size(&self) -> ImageSize {
        self.size
    }

    fn max_fov(&self) -> f64 {
        self.max_fov
    }

    fn project(&self, p_cam: &Vector3<f64>) -> Option<Vector2<f64>> {
        let (theta, xs, ys, n) = self.elevation(p_cam)?;
        let (rho, _) = self.radius(theta)?;
        let (a, b) = if n > 0.0 {
            (xs / n * rho, ys / n * rho)
        } else {
            (0.0, 0.0)
        };
        let px = self.to_pixel(a, b);
        self.size.contains(&px).then_some(px)
    }

    fn project_with_jacobian(
        &self,
        p_cam: &Vector3<f64>,
    ) -> Option<(Vector2<f64>, Matrix2x3<f64>)> {
        let (theta, xs, ys, n) = self.elevation(p_cam)?;
        let (rho, drho) = self.radius(theta)?;
        let zs = -p_cam.z;
        let rho2 = n * n + zs * zs;
        // ∂(a, b)/∂(xₛ, yₛ, zₛ)
        let mut jab = Matrix2x3::zeros();
        let (a, b);
        if n <= 1e-12 * libm::sqrt(rho2) {
            // On the axis ρ ≈ (dρ/dθ)·n/|zₛ|, so (a, b) ≈ (dρ/dθ/|zₛ|)·(xₛ, yₛ).
            let k = drho / zs.abs();
            jab[(0, 0)] = k;
            jab[(1, 1)] = k;
            (a, b) = (xs * k, ys * k);
        } else {
            let (ux, uy) = (xs / n, ys / n);
            let n3 = n * n * n;
            let dtheta = [-zs * xs / (n * rho2), -zs * ys / (n * rho2), n / rho2];
            let dux = [ys * ys / n3, -xs * ys / n3, 0.0];
            let duy = [-xs * ys / n3, xs * xs / n3, 0.0];
            for i in 0..3 {
                jab[(0, i)] = rho * dux[i] + ux * drho * dtheta[i];
                jab[(1, i)] = rho * duy[i] + uy * drho * dtheta[i];
            }
            (a, b) = (ux * rho, uy * rho);
        }
        let px = self.to_pixel(a, b);
        if !self.size.contains(&px) {
            return None;
        }
        let [c, d, e] = self.affine;
        // pixel = [[e, 1], [c, d]]·(a, b); (xₛ, yₛ, zₛ) = (y, x, −z).
        let jpix_s = nalgebra::Matrix2::new(e, 1.0, c, d) * jab;
        let mut j = Matrix2x3::zeros();
        for r in 0..2 {
            j[(r, 0)] = jpix_s[(r, 1)];
            j[(r, 1)] = jpix_s[(r, 0)];
            j[(r, 2)] = -jpix_s[(r, 2)];
        }
        Some((px, j))
    }

    fn unproject(&self, pixel: &Vector2<f64>) -> Option<Vector3<f64>> {
        if !(pixel.x.is_finite() && pixel.y.is_finite()) || !self.size.contains(pixel) {
            return None;
        }
        let [c, d, e] = self.affine;
        let inv_det = 1.0 / (c - d * e);
        let dr = pixel.y - self.center[0];
        let dc = pixel.x - self.center[1];
        let xs = inv_det * (dr - d * dc);
        let ys = inv_det * (-e * dr + c * dc);
        let zs = polynomial::eval(&self.poly, libm::hypot(xs, ys));
        let ray = Vector3::new(ys, xs, -zs);
        let norm = ray.norm();
        if !(norm > 0.0 && norm.is_finite()) || angle_from_axis(&ray) > 0.5 * self.max_fov {
            return None;
        }
        Some(ray / norm)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::testing::{check_jacobians, check_rejects_invisible, check_round_trip};

    /// Camera 1 of the public `sunny_single` sample (OmniMVS urban set).
    pub(crate) fn sunny_cam1() -> Ocam {
        Ocam::new(
            &[
                -1.966560e+02,
                0.0,
                3.053428e-03,
                -9.784996e-06,
                2.278718e-08,
            ],
            &[
                300.888356, 180.967781, -21.353055, 14.896848, 31.786100, -12.778866, -10.889768,
                20.862822, 6.557302, -10.383775, -2.519069, 2.891402, 1.028544,
            ],
            [383.0, 399.0],
            [1.0, 0.0, 0.0],
            ImageSize {
                width: 800,
                height: 768,
            },
            220f64.to_radians(),
        )
        .unwrap()
    }

    /// Camera 1 of the real `itbt_sample` rig: loose `inv_poly`, real affine part.
    fn itbt_cam1() -> Ocam {
        Ocam::new(
            &[
                -392.21983020642324,
                0.0,
                0.0012707685299884767,
                -1.7456026867522776E-6,
                2.257655719602505E-9,
            ],
            &[
                611.433, 386.965, -15.0504, -65.1466, -119.568, 27.7131, 355.781, 206.82, -667.654,
                -1290.67, -985.814, -361.63, -52.6566,
            ],
            [756.215, 811.661],
            [0.999876, -2.91382E-4, -1.66556E-4],
            ImageSize {
                width: 1600,
                height: 1532,
            },
            220f64.to_radians(),
        )
        .unwrap()
    }

    #[test]
    fn round_trip_and_jacobians() {
        for cam in [sunny_cam1(), itbt_cam1()] {
            check_round_trip(&cam, 1e-3);
            check_jacobians(&cam, 1e-4);
            check_rejects_invisible(&cam);
        }
    }

    #[test]
    fn principal_axis_maps_to_center() {
        let cam = itbt_cam1();
        let px = cam.project(&Vector3::new(0.0, 0.0, 2.0)).unwrap();
        assert!((px.x - 811.661).abs() < 1e-9 && (px.y - 756.215).abs() < 1e-9);
        let ray = cam.unproject(&px).unwrap();
        assert!((ray - Vector3::z()).norm() < 1e-9);
    }

    #[test]
    fn axes_follow_the_design_convention() {
        // x right → larger column; y down → larger row.
        let cam = sunny_cam1();
        let c = cam.project(&Vector3::new(0.0, 0.0, 1.0)).unwrap();
        let right = cam.project(&Vector3::new(0.2, 0.0, 1.0)).unwrap();
        let down = cam.project(&Vector3::new(0.0, 0.2, 1.0)).unwrap();
        assert!(right.x > c.x + 10.0 && (right.y - c.y).abs() < 1e-9);
        assert!(down.y > c.y + 10.0 && (down.x - c.x).abs() < 1e-9);
    }

    #[test]
    fn inv_poly_fit_is_loose_for_itbt_and_tight_for_sunny() {
        let worst = |cam: &Ocam| {
            let mut worst = 0.0_f64;
            for i in 0..=200 {
                let alpha = f64::from(i) / 200.0 * 109.0f64.to_radians();
                let p = Vector3::new(libm::sin(alpha), 0.0, libm::cos(alpha));
                if let (Some(a), Some(b)) = (cam.project(&p), cam.project_inv_poly(&p)) {
                    worst = worst.max((a - b).norm());
                }
            }
            worst
        };
        let itbt = worst(&itbt_cam1());
        let sunny = worst(&sunny_cam1());
        assert!(
            itbt > 1.0 && itbt < 5.0,
            "itbt inv_poly inconsistency {itbt} px"
        );
        assert!(sunny < 0.05, "sunny inv_poly inconsistency {sunny} px");
    }

    #[test]
    fn bad_parameters_are_typed_errors() {
        let size = ImageSize {
            width: 800,
            height: 768,
        };
        let fov = 220f64.to_radians();
        let p = [-196.0, 0.0, 3e-3];
        let ip = [300.0, 180.0];
        assert_eq!(
            Ocam::new(&p, &ip, [383.0, 399.0], [1.0, 1.0, 1.0], size, fov),
            Err(CameraError::SingularAffine)
        );
        assert_eq!(
            Ocam::new(&[], &ip, [383.0, 399.0], [1.0, 0.0, 0.0], size, fov),
            Err(CameraError::PolynomialLength {
                field: "poly",
                len: 0,
                capacity: OCAM_MAX_COEFFS
            })
        );
        assert_eq!(
            Ocam::new(&p, &[f64::NAN], [383.0, 399.0], [1.0, 0.0, 0.0], size, fov),
            Err(CameraError::NonFinite { field: "inv_poly" })
        );
        assert_eq!(
            Ocam::new(
                &p,
                &ip,
                [383.0, 399.0],
                [1.0, 0.0, 0.0],
                ImageSize {
                    width: 0,
                    height: 768
                },
                fov
            ),
            Err(CameraError::ZeroImageSize)
        );
        assert!(Ocam::new(
            &p,
            &ip,
            [383.0, 399.0],
            [1.0, 0.0, 0.0],
            size,
            f64::INFINITY
        )
        .is_err());
        assert!(Ocam::new(&[1.0], &ip, [383.0, 399.0], [1.0, 0.0, 0.0], size, fov).is_err());
    }
}
