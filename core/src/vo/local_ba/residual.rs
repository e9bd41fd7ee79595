//! The residual of one observation and its Jacobians with respect to the
//! keyframe pose and the landmark, and the Huber kernel.
//!
//! The pose is perturbed on the right, in the rig frame:
//! `T_world_rig ← T_world_rig · exp(δ)`, `δ = [υ; ω]`. Then
//! `p_rig = exp(δ)⁻¹ · T_rig_world · X ≈ p_rig − υ + [p_rig]× ω`, so with
//! `A = ∂r/∂p_cam · R_cam_rig`:
//! `∂r/∂δ = [−A | A·[p_rig]×]` and `∂r/∂X = ∂r/∂p_cam · R_cam_world`.

use crate::math::{hat, Se3};
use crate::vo::bearing_residual;
use nalgebra::{Matrix2x3, Matrix2x6, Matrix3, Vector2, Vector3};

/// A rigid transform as a rotation matrix and a translation, for the inner
/// loops (`p_a = R · p_b + t`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct RigidMatrix {
    pub rotation: Matrix3<f64>,
    pub translation: Vector3<f64>,
}

impl RigidMatrix {
    pub fn from_se3(t: &Se3) -> Self {
        Self {
            rotation: t.rotation.matrix(),
            translation: t.translation,
        }
    }

    pub fn apply(&self, p: &Vector3<f64>) -> Vector3<f64> {
        self.rotation * p + self.translation
    }

    /// Stores the transform in 12 reals (rotation column-major, then
    /// translation).
    pub fn write(&self, out: &mut [f64]) {
        out[..9].copy_from_slice(self.rotation.as_slice());
        out[9..12].copy_from_slice(self.translation.as_slice());
    }

    /// Reads what [`RigidMatrix::write`] stored.
    pub fn read(src: &[f64]) -> Self {
        Self {
            rotation: Matrix3::from_column_slice(&src[..9]),
            translation: Vector3::new(src[9], src[10], src[11]),
        }
    }
}

/// Residual and Jacobians of one observation.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Linearisation {
    /// Tangent-plane residual (≈ angle, radians).
    pub residual: Vector2<f64>,
    /// `∂r/∂δ` of the keyframe pose (`[υ; ω]`, right perturbation).
    pub d_pose: Matrix2x6<f64>,
    /// `∂r/∂X` of the landmark (world frame).
    pub d_landmark: Matrix2x3<f64>,
}

/// Residual of landmark `X` (world) against `bearing` (tangent basis
/// `basis`, see [`crate::vo::tangent_basis`]) seen by the camera whose
/// world → camera transform is `cam_from_world`; `None` when the point is
/// more than 90° off the bearing or not finite.
///
/// The residual part of [`bearing_residual`], operation for operation (a
/// test checks they agree bit for bit), without its Jacobian: the cost
/// evaluation of every trial step needs only this.
pub(crate) fn residual(
    cam_from_world: &RigidMatrix,
    X: &Vector3<f64>,
    basis: &Matrix2x3<f64>,
    bearing: &Vector3<f64>,
) -> Option<Vector2<f64>> {
    let p_cam = cam_from_world.apply(X);
    let norm = p_cam.norm();
    if !(norm > 0.0) || !norm.is_finite() || bearing.dot(&p_cam) <= 0.0 {
        return None;
    }
    Some(basis * (p_cam / norm))
}

/// [`residual`] with the Jacobians of the keyframe pose and the landmark;
/// `rig_from_cam` is the camera's `T_rig_cam` and `R_cam_rig` its inverse
/// rotation.
pub(crate) fn linearise(
    cam_from_world: &RigidMatrix,
    R_cam_rig: &Matrix3<f64>,
    rig_from_cam: &RigidMatrix,
    X: &Vector3<f64>,
    basis: &Matrix2x3<f64>,
    bearing: &Vector3<f64>,
) -> Option<Linearisation> {
    let p_cam = cam_from_world.apply(X);
    let (r, dr_dp) = bearing_residual(basis, bearing, &p_cam)?;
    let p_rig = rig_from_cam.apply(&p_cam);
    let a = dr_dp * R_cam_rig;
    let mut d_pose = Matrix2x6::zeros();
    d_pose.fixed_view_mut::<2, 3>(0, 0).copy_from(&(-a));
    d_pose
        .fixed_view_mut::<2, 3>(0, 3)
        .copy_from(&(a * hat(&p_rig)));
    Some(Linearisation {
        residual: r,
        d_pose,
        d_landmark: dr_dp * cam_from_world.rotation,
    })
}

/// Huber kernel on the squared residual `e2 = |r|²` with scale `delta`:
/// `(ρ, w)` with `ρ = e²` inside, `2δ|e| − δ²` outside, and the weight
/// `w = ρ'(e²)` (1 inside, `δ/|e|` outside) of the reweighted normal
/// equations.
pub(crate) fn huber(e2: f64, delta: f64) -> (f64, f64) {
    if e2 <= delta * delta {
        (e2, 1.0)
    } else {
        let e = libm::sqrt(e2);
        (2.0 * delta * e - delta * delta, delta / e)
    }
}

/// `ρ` of an observation whose point lies more than 90° off its bearing: the
/// value at 90° (`|r| = 1`), so the cost is continuous there.
pub(crate) fn behind_cost(delta: f64) -> f64 {
    huber(1.0, delta).0
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vo::tangent_basis;
    use nalgebra::Vector6;

    fn setup() -> (Se3, Se3, Vector3<f64>, Vector3<f64>) {
        let T_world_rig = Se3::exp(&Vector6::new(0.4, -0.2, 1.5, 0.1, -0.7, 0.2));
        // A side camera: 0.6 m out along x, looking along the rig's +x.
        let T_rig_cam = Se3::from_axis_angle_translation(
            &Vector3::new(0.0, core::f64::consts::FRAC_PI_2, 0.0),
            &Vector3::new(0.6, 0.0, 0.0),
        );
        let T_world_cam = T_world_rig * T_rig_cam;
        let p_cam = Vector3::new(1.5, -0.8, 4.0);
        let X = T_world_cam.transform_point(&p_cam);
        // A bearing a little off the point, so the residual is not zero.
        let bearing = (p_cam + Vector3::new(0.05, 0.03, 0.0)).normalize();
        (T_world_rig, T_rig_cam, X, bearing)
    }

    fn eval(
        T_world_rig: &Se3,
        T_rig_cam: &Se3,
        X: &Vector3<f64>,
        b: &Vector3<f64>,
    ) -> Vector2<f64> {
        let cw = RigidMatrix::from_se3(&(*T_world_rig * *T_rig_cam).inverse());
        residual(&cw, X, &tangent_basis(b), b).unwrap()
    }

    #[test]
    fn jacobians_match_finite_differences() {
        let (T_world_rig, T_rig_cam, X, b) = setup();
        let cw = RigidMatrix::from_se3(&(T_world_rig * T_rig_cam).inverse());
        let rc = RigidMatrix::from_se3(&T_rig_cam);
        let R_cam_rig = rc.rotation.transpose();
        let lin = linearise(&cw, &R_cam_rig, &rc, &X, &tangent_basis(&b), &b).unwrap();
        assert!((lin.residual - eval(&T_world_rig, &T_rig_cam, &X, &b)).norm() < 1e-15);
        assert!(lin.residual.norm() > 1e-3);
        let h = 1e-6;
        for k in 0..6 {
            let mut d = Vector6::zeros();
            d[k] = h;
            let rp = eval(&(T_world_rig * Se3::exp(&d)), &T_rig_cam, &X, &b);
            let rm = eval(&(T_world_rig * Se3::exp(&(-d))), &T_rig_cam, &X, &b);
            let fd = (rp - rm) / (2.0 * h);
            assert!(
                (fd - lin.d_pose.column(k)).norm() < 1e-8,
                "pose column {k}: {fd} vs {}",
                lin.d_pose.column(k)
            );
        }
        for k in 0..3 {
            let mut d = Vector3::zeros();
            d[k] = h;
            let rp = eval(&T_world_rig, &T_rig_cam, &(X + d), &b);
            let rm = eval(&T_world_rig, &T_rig_cam, &(X - d), &b);
            let fd = (rp - rm) / (2.0 * h);
            assert!(
                (fd - lin.d_landmark.column(k)).norm() < 1e-9,
                "landmark column {k}"
            );
        }
    }

    #[test]
    fn the_residual_is_bearing_residual_s_bit_for_bit() {
        let (T_world_rig, T_rig_cam, X, b) = setup();
        let basis = tangent_basis(&b);
        let cw = RigidMatrix::from_se3(&(T_world_rig * T_rig_cam).inverse());
        let mut behind = 0;
        for k in 0..200 {
            let s = k as f64;
            let x = X + Vector3::new(
                libm::sin(s) * 9.0,
                libm::cos(1.3 * s) * 9.0,
                libm::sin(0.7 * s) * 9.0,
            );
            let p_cam = cw.apply(&x);
            let expect = bearing_residual(&basis, &b, &p_cam).map(|(r, _)| r);
            assert_eq!(residual(&cw, &x, &basis, &b), expect);
            behind += usize::from(expect.is_none());
        }
        assert!(
            behind > 10 && behind < 190,
            "both branches: {behind} behind"
        );
        let nan = Vector3::new(f64::NAN, 0.0, 0.0);
        assert_eq!(residual(&cw, &nan, &basis, &b), None);
    }

    #[test]
    fn huber_is_continuous_and_its_weight_is_its_derivative() {
        let delta = 0.01;
        let (inside, _) = huber(delta * delta * (1.0 - 1e-12), delta);
        let (outside, _) = huber(delta * delta * (1.0 + 1e-12), delta);
        assert!((inside - outside).abs() < 1e-15);
        for e in [0.003, 0.02, 0.5] {
            let e2: f64 = e * e;
            let h = 1e-9 * e2;
            let fd = (huber(e2 + h, delta).0 - huber(e2 - h, delta).0) / (2.0 * h);
            assert!((fd - huber(e2, delta).1).abs() < 1e-6, "e = {e}");
        }
        assert!((behind_cost(delta) - (2.0 * delta - delta * delta)).abs() < 1e-15);
    }
}
