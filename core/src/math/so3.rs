//! Rotations: the group SO(3) as unit quaternions.

use nalgebra::{Matrix3, Quaternion, UnitQuaternion, Vector3};

/// Below this rotation angle (radians) exp/log use Taylor expansions.
const SMALL_ANGLE: f64 = 1e-8;

/// The skew-symmetric ("hat") matrix of `v`: `hat(v) · w = v × w`.
pub fn hat(v: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

/// A rotation `R_a_b` (frame `b` into frame `a`), stored as a unit quaternion.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct So3 {
    q: UnitQuaternion<f64>,
}

impl Default for So3 {
    fn default() -> Self {
        Self::identity()
    }
}

impl So3 {
    /// The identity rotation.
    pub fn identity() -> Self {
        Self {
            q: UnitQuaternion::identity(),
        }
    }

    /// Wraps a unit quaternion.
    pub fn from_quaternion(q: UnitQuaternion<f64>) -> Self {
        Self { q }
    }

    /// Builds a rotation from a rotation matrix (re-orthonormalised).
    pub fn from_matrix(r: &Matrix3<f64>) -> Self {
        // nalgebra's iteration started from the identity stays there for a
        // half turn about y (diag(−1, 1, −1)); start it from the quaternion
        // that Shepperd's method reads off the matrix instead.
        let guess =
            UnitQuaternion::from_rotation_matrix(&nalgebra::Rotation3::from_matrix_unchecked(*r));
        let rot =
            nalgebra::Rotation3::from_matrix_eps(r, f64::EPSILON, 0, guess.to_rotation_matrix());
        Self {
            q: UnitQuaternion::from_rotation_matrix(&rot),
        }
    }

    /// The quaternion (`w` ≥ 0 is not enforced; `q` and `−q` are the same rotation).
    pub fn quaternion(&self) -> &UnitQuaternion<f64> {
        &self.q
    }

    /// The 3×3 rotation matrix.
    pub fn matrix(&self) -> Matrix3<f64> {
        self.q.to_rotation_matrix().into_inner()
    }

    /// Exponential map: the rotation by `|ω|` radians about `ω/|ω|`
    /// (axis-angle, as in the OmniMVS `pose` field).
    pub fn exp(omega: &Vector3<f64>) -> Self {
        let theta2 = omega.norm_squared();
        let theta = libm::sqrt(theta2);
        let (w, s) = if theta < SMALL_ANGLE {
            // sin(θ/2)/θ ≈ 1/2 − θ²/48
            (1.0 - theta2 / 8.0, 0.5 - theta2 / 48.0)
        } else {
            (libm::cos(0.5 * theta), libm::sin(0.5 * theta) / theta)
        };
        let q = Quaternion::new(w, s * omega.x, s * omega.y, s * omega.z);
        Self {
            q: UnitQuaternion::new_normalize(q),
        }
    }

    /// Logarithm: the axis-angle vector `ω` with `|ω| ∈ [0, π]`, `exp(log(R)) = R`.
    pub fn log(&self) -> Vector3<f64> {
        let q = self.q.quaternion();
        // Use the representative with w ≥ 0 so that the angle is in [0, π].
        let (w, v) = if q.w < 0.0 {
            (-q.w, -q.imag())
        } else {
            (q.w, q.imag())
        };
        let n = v.norm();
        if n < SMALL_ANGLE {
            // θ ≈ 2n, so ω ≈ 2v/w (w ≈ 1)
            v * (2.0 / w)
        } else {
            let theta = 2.0 * libm::atan2(n, w);
            v * (theta / n)
        }
    }

    /// The inverse rotation `R_b_a`.
    pub fn inverse(&self) -> Self {
        Self {
            q: self.q.inverse(),
        }
    }

    /// Rotates a vector: `R · v`.
    pub fn act(&self, v: &Vector3<f64>) -> Vector3<f64> {
        self.q.transform_vector(v)
    }

    /// Composition `R_a_c = R_a_b · R_b_c`.
    pub fn compose(&self, other: &Self) -> Self {
        Self {
            q: self.q * other.q,
        }
    }

    /// The adjoint of SO(3) is the rotation matrix itself:
    /// `R · exp(ω) · Rᵀ = exp(R ω)`.
    pub fn adjoint(&self) -> Matrix3<f64> {
        self.matrix()
    }

    /// Geodesic interpolation: `self · exp(t · log(self⁻¹ · other))`,
    /// `t = 0` gives `self`, `t = 1` gives `other`.
    pub fn interpolate(&self, other: &Self, t: f64) -> Self {
        let delta = self.inverse().compose(other).log();
        self.compose(&Self::exp(&(delta * t)))
    }

    /// Rotation angle in radians, in [0, π].
    pub fn angle(&self) -> f64 {
        self.log().norm()
    }
}

impl core::ops::Mul for So3 {
    type Output = So3;
    fn mul(self, rhs: So3) -> So3 {
        self.compose(&rhs)
    }
}

impl core::ops::Mul<Vector3<f64>> for So3 {
    type Output = Vector3<f64>;
    fn mul(self, rhs: Vector3<f64>) -> Vector3<f64> {
        self.act(&rhs)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    fn samples() -> [Vector3<f64>; 6] {
        [
            Vector3::new(0.0, 0.0, 0.0),
            Vector3::new(1e-10, -2e-10, 3e-10),
            Vector3::new(0.3, -0.2, 0.1),
            Vector3::new(0.0, 3.1, 0.0),
            Vector3::new(-1.0, 2.0, 0.5),
            Vector3::new(0.0, 0.0, core::f64::consts::PI - 1e-6),
        ]
    }

    #[test]
    fn half_turns_are_read_from_their_matrices() {
        for axis in [
            Vector3::x(),
            Vector3::y(),
            Vector3::z(),
            Vector3::new(1.0, -2.0, 0.5).normalize(),
        ] {
            let r = So3::exp(&(axis * core::f64::consts::PI));
            let back = So3::from_matrix(&r.matrix());
            assert!((back.matrix() - r.matrix()).norm() < 1e-12, "{axis:?}");
        }
        let half_y = Matrix3::new(-1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, -1.0);
        assert!((So3::from_matrix(&half_y).angle() - core::f64::consts::PI).abs() < 1e-12);
    }

    #[test]
    fn exp_log_round_trip() {
        for w in samples() {
            let r = So3::exp(&w);
            assert_relative_eq!(r.log(), w, epsilon = 1e-9);
        }
    }

    #[test]
    fn exp_matches_rodrigues() {
        for w in samples() {
            let theta = w.norm();
            let k = hat(&w);
            let expected = if theta < 1e-12 {
                Matrix3::identity() + k
            } else {
                Matrix3::identity()
                    + k * (libm::sin(theta) / theta)
                    + k * k * ((1.0 - libm::cos(theta)) / (theta * theta))
            };
            assert_relative_eq!(So3::exp(&w).matrix(), expected, epsilon = 1e-12);
        }
    }

    #[test]
    fn adjoint_identity() {
        let r = So3::exp(&Vector3::new(0.4, -0.7, 1.1));
        let w = Vector3::new(0.05, 0.2, -0.1);
        let lhs = r.compose(&So3::exp(&w)).compose(&r.inverse());
        let rhs = So3::exp(&(r.adjoint() * w));
        assert_relative_eq!(lhs.matrix(), rhs.matrix(), epsilon = 1e-12);
    }

    #[test]
    fn interpolation_end_points_and_midpoint() {
        let a = So3::exp(&Vector3::new(0.1, 0.2, 0.3));
        let b = So3::exp(&Vector3::new(-0.5, 0.4, 1.0));
        assert_relative_eq!(a.interpolate(&b, 0.0).matrix(), a.matrix(), epsilon = 1e-12);
        assert_relative_eq!(a.interpolate(&b, 1.0).matrix(), b.matrix(), epsilon = 1e-12);
        let mid = a.interpolate(&b, 0.5);
        let da = a.inverse().compose(&mid).angle();
        let db = mid.inverse().compose(&b).angle();
        assert_relative_eq!(da, db, epsilon = 1e-12);
    }
}
