//! The error of a bearing against a point, on the tangent plane of the
//! bearing: the residual every pose and bundle adjustment minimises.
//!
//! A fisheye sees beyond 180°, so a pixel error (or one on the image plane
//! `z = 1`) is undefined for part of the view. Instead, with `b` the observed
//! unit bearing and `B` a 2 × 3 orthonormal basis of the plane normal to `b`,
//! the residual of a point `p` in the camera frame is `r = B · p / |p|`: zero
//! when `p` lies along `b`, and `|r| = sin(angle)` between them, so it is
//! the angular error (radians) to first order, the same in every direction
//! of the view.

use nalgebra::{Matrix2x3, Matrix3, Vector2, Vector3};

/// A 2 × 3 matrix whose rows are orthonormal and normal to the unit vector
/// `b`: a basis of the tangent plane of the unit sphere at `b`.
pub fn tangent_basis(b: &Vector3<f64>) -> Matrix2x3<f64> {
    // Cross with the axis least aligned with b: well conditioned everywhere.
    let a = if b.x.abs() <= b.y.abs() && b.x.abs() <= b.z.abs() {
        Vector3::x()
    } else if b.y.abs() <= b.z.abs() {
        Vector3::y()
    } else {
        Vector3::z()
    };
    let e1 = b.cross(&a).normalize();
    let e2 = b.cross(&e1);
    Matrix2x3::from_rows(&[e1.transpose(), e2.transpose()])
}

/// Residual `B·p/|p|` of the point `p_cam` (camera frame, metres) against
/// the bearing whose tangent basis is `basis` ([`tangent_basis`]), and its
/// Jacobian with respect to `p_cam`; `None` when `p_cam` is not a finite
/// non-zero point or lies more than 90° from the bearing (the residual would
/// shrink again towards the antipode).
pub fn bearing_residual(
    basis: &Matrix2x3<f64>,
    bearing: &Vector3<f64>,
    p_cam: &Vector3<f64>,
) -> Option<(Vector2<f64>, Matrix2x3<f64>)> {
    let norm = p_cam.norm();
    if !(norm > 0.0) || !norm.is_finite() || bearing.dot(p_cam) <= 0.0 {
        return None;
    }
    let n = p_cam / norm;
    let r = basis * n;
    // ∂n/∂p = (I − n nᵀ) / |p|
    let dn = (Matrix3::identity() - n * n.transpose()) / norm;
    Some((r, basis * dn))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn basis_is_orthonormal_and_normal_to_the_bearing() {
        for b in [
            Vector3::new(0.0, 0.0, 1.0),
            Vector3::new(1.0, 0.0, 0.0),
            Vector3::new(0.3, -0.9, -0.2).normalize(),
            Vector3::new(-0.577, 0.577, 0.578).normalize(),
        ] {
            let B = tangent_basis(&b);
            let g = B * B.transpose();
            assert!((g - nalgebra::Matrix2::identity()).norm() < 1e-12);
            assert!((B * b).norm() < 1e-12);
        }
    }

    #[test]
    fn residual_is_the_sine_of_the_angle_and_its_jacobian_matches_differences() {
        let b = Vector3::new(0.2, -0.1, -0.9).normalize(); // behind the image plane
        let B = tangent_basis(&b);
        let angle = 0.01;
        let axis = b.cross(&Vector3::x()).normalize();
        let p = nalgebra::Rotation3::from_axis_angle(&nalgebra::Unit::new_normalize(axis), angle)
            * b
            * 7.5;
        let (r, J) = bearing_residual(&B, &b, &p).unwrap();
        assert!((r.norm() - libm::sin(angle)).abs() < 1e-12);
        let h = 1e-6;
        for k in 0..3 {
            let mut dp = Vector3::zeros();
            dp[k] = h;
            let (rp, _) = bearing_residual(&B, &b, &(p + dp)).unwrap();
            let (rm, _) = bearing_residual(&B, &b, &(p - dp)).unwrap();
            let fd = (rp - rm) / (2.0 * h);
            assert!((fd - J.column(k)).norm() < 1e-8, "column {k}");
        }
        assert!(bearing_residual(&B, &b, &(-p)).is_none());
        assert!(bearing_residual(&B, &b, &Vector3::zeros()).is_none());
        assert!(bearing_residual(&B, &b, &Vector3::new(f64::NAN, 0.0, 1.0)).is_none());
    }
}
