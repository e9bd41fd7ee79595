//! Rigid-body transforms: the group SE(3).

use super::so3::{hat, So3};
use nalgebra::{Matrix3, Matrix6, UnitQuaternion, Vector3, Vector6};

/// Below this rotation angle (radians) the left Jacobian uses Taylor expansions.
const SMALL_ANGLE: f64 = 1e-2;

/// A rigid-body transform `T_a_b`: `p_a = R · p_b + t`.
///
/// This is omnislam's one pose type. Name variables by their frames:
/// `T_world_rig`, `T_rig_cam`; composition chains read right to left,
/// `T_world_cam = T_world_rig * T_rig_cam`.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct Se3 {
    /// Rotation part `R_a_b`.
    pub rotation: So3,
    /// Translation part: the origin of frame `b` in frame `a` (metres).
    pub translation: Vector3<f64>,
}

/// The left Jacobian `V` of SO(3) at `ω` (so that
/// `exp([υ; ω]).t = V υ`).
fn left_jacobian(omega: &Vector3<f64>) -> Matrix3<f64> {
    let theta2 = omega.norm_squared();
    let theta = libm::sqrt(theta2);
    let k = hat(omega);
    let (a, b) = if theta < SMALL_ANGLE {
        let theta4 = theta2 * theta2;
        (
            0.5 - theta2 / 24.0 + theta4 / 720.0,
            1.0 / 6.0 - theta2 / 120.0 + theta4 / 5040.0,
        )
    } else {
        // (1 − cos θ)/θ² as 2 sin²(θ/2)/θ²: no cancellation.
        let h = libm::sin(0.5 * theta);
        (
            2.0 * h * h / theta2,
            (theta - libm::sin(theta)) / (theta2 * theta),
        )
    };
    Matrix3::identity() + k * a + k * k * b
}

/// Inverse of [`left_jacobian`].
fn left_jacobian_inverse(omega: &Vector3<f64>) -> Matrix3<f64> {
    let theta2 = omega.norm_squared();
    let theta = libm::sqrt(theta2);
    let k = hat(omega);
    let c = if theta < SMALL_ANGLE {
        1.0 / 12.0 + theta2 / 720.0 + theta2 * theta2 / 30240.0
    } else {
        (1.0 - theta * libm::sin(theta) / (2.0 * (1.0 - libm::cos(theta)))) / theta2
    };
    Matrix3::identity() - k * 0.5 + k * k * c
}

impl Se3 {
    /// The identity transform.
    pub fn identity() -> Self {
        Self {
            rotation: So3::identity(),
            translation: Vector3::zeros(),
        }
    }

    /// From a rotation and a translation (metres).
    pub fn new(rotation: So3, translation: Vector3<f64>) -> Self {
        Self {
            rotation,
            translation,
        }
    }

    /// From an axis-angle rotation (radians) and a translation (metres): the
    /// OmniMVS `pose: [rx, ry, rz, tx, ty, tz]` (cam→rig).
    pub fn from_axis_angle_translation(axis_angle: &Vector3<f64>, t: &Vector3<f64>) -> Self {
        Self {
            rotation: So3::exp(axis_angle),
            translation: *t,
        }
    }

    /// From a unit quaternion and a translation (TUM trajectories).
    pub fn from_quaternion_translation(q: UnitQuaternion<f64>, t: Vector3<f64>) -> Self {
        Self {
            rotation: So3::from_quaternion(q),
            translation: t,
        }
    }

    /// Exponential map of the tangent vector `ξ = [υ; ω]` (translation part
    /// first, metres; rotation part second, axis-angle radians).
    pub fn exp(xi: &Vector6<f64>) -> Self {
        let upsilon = Vector3::new(xi[0], xi[1], xi[2]);
        let omega = Vector3::new(xi[3], xi[4], xi[5]);
        Self {
            rotation: So3::exp(&omega),
            translation: left_jacobian(&omega) * upsilon,
        }
    }

    /// Logarithm, the inverse of [`Se3::exp`]: `ξ = [υ; ω]`, `|ω| ≤ π`.
    pub fn log(&self) -> Vector6<f64> {
        let omega = self.rotation.log();
        let upsilon = left_jacobian_inverse(&omega) * self.translation;
        Vector6::new(upsilon.x, upsilon.y, upsilon.z, omega.x, omega.y, omega.z)
    }

    /// The inverse transform `T_b_a`.
    pub fn inverse(&self) -> Self {
        let r_inv = self.rotation.inverse();
        Self {
            rotation: r_inv,
            translation: -r_inv.act(&self.translation),
        }
    }

    /// Composition `T_a_c = T_a_b · T_b_c`.
    pub fn compose(&self, other: &Self) -> Self {
        Self {
            rotation: self.rotation.compose(&other.rotation),
            translation: self.rotation.act(&other.translation) + self.translation,
        }
    }

    /// Point action `p_a = T_a_b · p_b`.
    pub fn transform_point(&self, p: &Vector3<f64>) -> Vector3<f64> {
        self.rotation.act(p) + self.translation
    }

    /// Rotates a direction (no translation): `R_a_b · d_b`.
    pub fn transform_vector(&self, d: &Vector3<f64>) -> Vector3<f64> {
        self.rotation.act(d)
    }

    /// The 6×6 adjoint for `[υ; ω]` tangents: `T · exp(ξ) · T⁻¹ = exp(Ad_T ξ)`.
    pub fn adjoint(&self) -> Matrix6<f64> {
        let r = self.rotation.matrix();
        let tr = hat(&self.translation) * r;
        let mut ad = Matrix6::zeros();
        ad.fixed_view_mut::<3, 3>(0, 0).copy_from(&r);
        ad.fixed_view_mut::<3, 3>(0, 3).copy_from(&tr);
        ad.fixed_view_mut::<3, 3>(3, 3).copy_from(&r);
        ad
    }

    /// Geodesic interpolation `self · exp(s · log(self⁻¹ · other))`:
    /// `s = 0` gives `self`, `s = 1` gives `other` (constant twist between them).
    pub fn interpolate(&self, other: &Self, s: f64) -> Self {
        let delta = self.inverse().compose(other).log();
        self.compose(&Self::exp(&(delta * s)))
    }

    /// 4×4 homogeneous matrix.
    pub fn matrix(&self) -> nalgebra::Matrix4<f64> {
        let mut m = nalgebra::Matrix4::identity();
        m.fixed_view_mut::<3, 3>(0, 0)
            .copy_from(&self.rotation.matrix());
        m.fixed_view_mut::<3, 1>(0, 3).copy_from(&self.translation);
        m
    }
}

impl core::ops::Mul for Se3 {
    type Output = Se3;
    fn mul(self, rhs: Se3) -> Se3 {
        self.compose(&rhs)
    }
}

impl core::ops::Mul<Vector3<f64>> for Se3 {
    type Output = Vector3<f64>;
    fn mul(self, rhs: Vector3<f64>) -> Vector3<f64> {
        self.transform_point(&rhs)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    fn samples() -> [Vector6<f64>; 5] {
        [
            Vector6::zeros(),
            Vector6::new(0.1, -0.2, 0.3, 1e-9, -1e-9, 2e-9),
            Vector6::new(1.0, 2.0, -3.0, 0.3, -0.2, 0.1),
            Vector6::new(-0.5, 0.0, 4.0, 0.0, 2.9, 0.0),
            Vector6::new(0.2, 0.2, 0.2, -1.0, 2.0, 0.5),
        ]
    }

    #[test]
    fn exp_log_round_trip() {
        for xi in samples() {
            assert_relative_eq!(Se3::exp(&xi).log(), xi, epsilon = 1e-9);
        }
    }

    #[test]
    fn exp_log_round_trip_is_exact_at_every_angle_scale() {
        // Just above a series switch, (1 − cos θ)/θ² and its like lose
        // digits to cancellation: a 3.7 m step with a 2 µrad turn came back
        // 4.4e-5 m off when the switch was at 1e-6 rad.
        for k in 0..=12 {
            let theta = 10f64.powi(-k) * 1.7;
            let axis = Vector3::new(0.3, -0.8, 0.52).normalize() * theta;
            let xi = Vector6::new(3.7, -1.2, 0.4, axis.x, axis.y, axis.z);
            let back = Se3::exp(&xi).log();
            assert!(
                (back - xi).norm() < 1e-12,
                "θ = {theta:e}: {:e}",
                (back - xi).norm()
            );
        }
    }

    #[test]
    fn exp_matches_matrix_exponential_series() {
        // exp of the 4×4 twist matrix by its power series.
        for xi in samples() {
            let mut twist = nalgebra::Matrix4::zeros();
            let w = Vector3::new(xi[3], xi[4], xi[5]);
            twist.fixed_view_mut::<3, 3>(0, 0).copy_from(&hat(&w));
            twist[(0, 3)] = xi[0];
            twist[(1, 3)] = xi[1];
            twist[(2, 3)] = xi[2];
            let mut term = nalgebra::Matrix4::identity();
            let mut sum = nalgebra::Matrix4::identity();
            for k in 1..40 {
                term = term * twist / k as f64;
                sum += term;
            }
            assert_relative_eq!(Se3::exp(&xi).matrix(), sum, epsilon = 1e-9);
        }
    }

    #[test]
    fn inverse_and_point_action() {
        let t = Se3::exp(&samples()[2]);
        let p = Vector3::new(0.3, -1.0, 2.0);
        assert_relative_eq!(
            t.inverse().transform_point(&t.transform_point(&p)),
            p,
            epsilon = 1e-12
        );
        assert_relative_eq!(
            t.compose(&t.inverse()).matrix(),
            nalgebra::Matrix4::identity(),
            epsilon = 1e-12
        );
        assert_relative_eq!((t * p), (t.matrix() * p.push(1.0)).xyz(), epsilon = 1e-12);
    }

    #[test]
    fn adjoint_identity() {
        let t = Se3::exp(&samples()[4]);
        let xi = Vector6::new(0.01, -0.03, 0.02, 0.05, 0.01, -0.02);
        let lhs = t.compose(&Se3::exp(&xi)).compose(&t.inverse());
        let rhs = Se3::exp(&(t.adjoint() * xi));
        assert_relative_eq!(lhs.matrix(), rhs.matrix(), epsilon = 1e-12);
    }

    #[test]
    fn interpolation() {
        let a = Se3::exp(&samples()[2]);
        let b = Se3::exp(&samples()[4]);
        assert_relative_eq!(a.interpolate(&b, 0.0).matrix(), a.matrix(), epsilon = 1e-12);
        assert_relative_eq!(a.interpolate(&b, 1.0).matrix(), b.matrix(), epsilon = 1e-9);
        // Two half steps make the whole step.
        let mid = a.interpolate(&b, 0.5);
        assert_relative_eq!(
            mid.interpolate(&b, 1.0).matrix(),
            b.matrix(),
            epsilon = 1e-9
        );
        let d1 = a.inverse().compose(&mid).log();
        let d2 = mid.inverse().compose(&b).log();
        assert_relative_eq!(d1, d2, epsilon = 1e-9);
    }
}
