//! The residual of one relative-pose edge and its analytic Jacobians.
//!
//! An edge measures `T_a_b` between nodes `a` and `b`; its residual is the
//! tangent `r = log(T_a_b_meas⁻¹ · T_world_a⁻¹ · T_world_b)` (`[υ; ω]`,
//! translation first, as [`Se3::log`]). The poses are perturbed on the
//! right, `T_world_k ← T_world_k · exp(δ_k)` (as the local bundle
//! adjustment does), which gives, with `E = exp(r)`,
//!
//! * `∂r/∂δ_b = J_r⁻¹(r)` since `E' = E · exp(δ_b)`;
//! * `∂r/∂δ_a = −J_r⁻¹(r) · Ad(T_world_b⁻¹ · T_world_a)` since
//!   `E' = Z⁻¹ exp(−δ_a) T_world_a⁻¹ T_world_b = E · exp(−Ad(E⁻¹Z⁻¹) δ_a)`
//!   and `E⁻¹ Z⁻¹ = T_world_b⁻¹ · T_world_a`,
//!
//! where `J_r⁻¹` is the inverse right Jacobian of SE(3), exact (not the
//! `I + ½ ad(r)` of g2o), so that the Jacobians stay right while a loop edge
//! is still far from closed.

use crate::math::{hat, Se3};
use nalgebra::{Matrix3, Matrix6, Vector3, Vector6};

/// Below this rotation angle (radians) the Jacobian coefficients use their
/// Taylor series: the closed forms cancel catastrophically near zero.
const SMALL_ANGLE: f64 = 0.05;

/// The residual `log(T_a_b_meas⁻¹ · T_world_a⁻¹ · T_world_b)` of an edge
/// (`[υ; ω]`: metres, then radians); zero when the poses agree with the
/// measurement.
///
/// The logarithm is [`Se3::log`]'s, with the inverse left Jacobian of SO(3)
/// by its Taylor series below 0.05 rad: [`Se3::log`] switches to its series
/// only below 1e-6 rad and loses digits just above, where a converging
/// residual lives.
pub fn edge_residual(T_world_a: &Se3, T_world_b: &Se3, T_a_b_meas: &Se3) -> Vector6<f64> {
    se3_log(
        &T_a_b_meas
            .inverse()
            .compose(&T_world_a.inverse())
            .compose(T_world_b),
    )
}

/// The logarithm of SE(3), `[υ; ω]` as [`Se3::log`], with the inverse left
/// Jacobian of SO(3) by its Taylor series below [`SMALL_ANGLE`].
/// [`Se3::log`] switches to its series only below 1e-6 rad and loses
/// digits just above (`exp` then `log` of a 3.7 m, 2e-6 rad tangent is off
/// by 4e-5 m), which is where a converging residual lives.
fn se3_log(t: &Se3) -> Vector6<f64> {
    let omega = t.rotation.log();
    let upsilon = so3_left_jacobian_inverse(&omega) * t.translation;
    Vector6::new(upsilon.x, upsilon.y, upsilon.z, omega.x, omega.y, omega.z)
}

/// An edge's residual and its Jacobians with respect to the right
/// perturbations of its two poses.
pub(crate) struct Linearised {
    /// The residual.
    pub residual: Vector6<f64>,
    /// `∂r/∂δ_a`.
    pub d_a: Matrix6<f64>,
    /// `∂r/∂δ_b`.
    pub d_b: Matrix6<f64>,
}

/// Residual and Jacobians of an edge (see the module documentation).
pub(crate) fn linearise(T_world_a: &Se3, T_world_b: &Se3, T_a_b_meas: &Se3) -> Linearised {
    let residual = edge_residual(T_world_a, T_world_b, T_a_b_meas);
    let jr_inv = right_jacobian_inverse(&residual);
    let d_b = jr_inv;
    let d_a = -(jr_inv * T_world_b.inverse().compose(T_world_a).adjoint());
    Linearised { residual, d_a, d_b }
}

/// The inverse left Jacobian of SO(3) at `ω`.
fn so3_left_jacobian_inverse(omega: &Vector3<f64>) -> Matrix3<f64> {
    let theta2 = omega.norm_squared();
    let theta = libm::sqrt(theta2);
    let k = hat(omega);
    let c = if theta < SMALL_ANGLE {
        1.0 / 12.0 + theta2 / 720.0 + theta2 * theta2 / 30240.0
    } else {
        // (1 − (θ/2)·cot(θ/2))/θ²: the half-angle form has no 1 − cos θ to
        // lose digits in.
        let half = 0.5 * theta;
        (1.0 - half * libm::cos(half) / libm::sin(half)) / theta2
    };
    Matrix3::identity() - k * 0.5 + k * k * c
}

/// Barfoot's `Q(ρ, φ)`: the upper-right block of the left Jacobian of
/// SE(3) in the `[ρ; φ]` (translation first) ordering,
/// `J_l(ξ) = [[J_l(φ), Q], [0, J_l(φ)]]` (Barfoot, *State Estimation for
/// Robotics*, eq. 7.86).
fn barfoot_q(rho: &Vector3<f64>, phi: &Vector3<f64>) -> Matrix3<f64> {
    let theta2 = phi.norm_squared();
    let theta = libm::sqrt(theta2);
    let (c1, c2, c3) = if theta < SMALL_ANGLE {
        let t4 = theta2 * theta2;
        (
            1.0 / 6.0 - theta2 / 120.0 + t4 / 5040.0,
            1.0 / 24.0 - theta2 / 720.0 + t4 / 40320.0,
            1.0 / 120.0 - theta2 / 2520.0 + t4 / 120960.0,
        )
    } else {
        let (s, c) = (libm::sin(theta), libm::cos(theta));
        let t3 = theta2 * theta;
        let t4 = theta2 * theta2;
        let c1 = (theta - s) / t3;
        let c2 = (0.5 * theta2 + c - 1.0) / t4;
        let c3 = (2.0 * theta - 3.0 * s + theta * c) / (2.0 * t4 * theta);
        (c1, c2, c3)
    };
    let r = hat(rho);
    let p = hat(phi);
    let pr = p * r;
    let rp = r * p;
    let prp = pr * p;
    let ppr = p * pr;
    let rpp = rp * p;
    r * 0.5 + (pr + rp + prp) * c1 + (ppr + rpp - prp * 3.0) * c2 + (prp * p + p * prp) * c3
}

/// The inverse left Jacobian of SE(3) at `ξ = [υ; ω]`:
/// `[[J⁻¹, −J⁻¹ Q J⁻¹], [0, J⁻¹]]` with `J = J_l(ω)`, `Q = Q(υ, ω)`.
fn left_jacobian_inverse(xi: &Vector6<f64>) -> Matrix6<f64> {
    let upsilon = Vector3::new(xi[0], xi[1], xi[2]);
    let omega = Vector3::new(xi[3], xi[4], xi[5]);
    let j_inv = so3_left_jacobian_inverse(&omega);
    let q = barfoot_q(&upsilon, &omega);
    let mut m = Matrix6::zeros();
    m.fixed_view_mut::<3, 3>(0, 0).copy_from(&j_inv);
    m.fixed_view_mut::<3, 3>(0, 3)
        .copy_from(&(-(j_inv * q * j_inv)));
    m.fixed_view_mut::<3, 3>(3, 3).copy_from(&j_inv);
    m
}

/// The inverse right Jacobian of SE(3): `J_r⁻¹(ξ) = J_l⁻¹(−ξ)`, so that
/// `log(exp(ξ) · exp(δ)) ≈ ξ + J_r⁻¹(ξ) δ` for small `δ`.
pub(crate) fn right_jacobian_inverse(xi: &Vector6<f64>) -> Matrix6<f64> {
    left_jacobian_inverse(&(-xi))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::Rng;

    fn random_pose(rng: &mut Rng, angle: f64, distance: f64) -> Se3 {
        let mut xi = Vector6::zeros();
        for i in 0..3 {
            xi[i] = rng.uniform(-distance, distance);
            xi[i + 3] = rng.uniform(-angle, angle);
        }
        Se3::exp(&xi)
    }

    /// `∂/∂δ log(exp(ξ)·exp(δ))` at `δ = 0` by central differences.
    fn numeric_right_jacobian_inverse(xi: &Vector6<f64>) -> Matrix6<f64> {
        let h = 1e-6;
        let e = Se3::exp(xi);
        let mut m = Matrix6::zeros();
        for j in 0..6 {
            let mut d = Vector6::zeros();
            d[j] = h;
            let plus = se3_log(&e.compose(&Se3::exp(&d)));
            let minus = se3_log(&e.compose(&Se3::exp(&(-d))));
            m.set_column(j, &((plus - minus) / (2.0 * h)));
        }
        m
    }

    #[test]
    fn right_jacobian_inverse_matches_finite_differences_small_and_large() {
        let mut rng = Rng::new(11);
        // Angles on both sides of the Taylor switch and up to ~2.5 rad.
        for angle in [1e-9, 1e-4, 0.03, 0.07, 0.5, 1.4] {
            for _ in 0..5 {
                let mut xi = Vector6::zeros();
                for i in 0..3 {
                    xi[i] = rng.uniform(-3.0, 3.0);
                    xi[i + 3] = rng.uniform(-angle, angle);
                }
                let analytic = right_jacobian_inverse(&xi);
                let numeric = numeric_right_jacobian_inverse(&xi);
                let err = (analytic - numeric).abs().max();
                assert!(err < 1e-7, "angle {angle}: max error {err}");
            }
        }
    }

    #[test]
    fn edge_jacobians_match_finite_differences() {
        let mut rng = Rng::new(3);
        let h = 1e-6;
        for trial in 0..20 {
            let a = random_pose(&mut rng, 3.0, 20.0);
            let b = random_pose(&mut rng, 3.0, 20.0);
            // A measurement off the truth by up to ~0.8 rad and 2 m, so the
            // residual is far from zero (an unclosed loop).
            let truth = a.inverse().compose(&b);
            let z = truth.compose(&random_pose(&mut rng, 0.45, 1.2));
            let lin = linearise(&a, &b, &z);
            assert!(lin.residual.norm() > 0.05, "trial {trial}");
            for (which, analytic) in [(0, lin.d_a), (1, lin.d_b)] {
                let mut numeric = Matrix6::zeros();
                for j in 0..6 {
                    let mut d = Vector6::zeros();
                    d[j] = h;
                    let r = |d: &Vector6<f64>| {
                        let p = Se3::exp(d);
                        if which == 0 {
                            edge_residual(&a.compose(&p), &b, &z)
                        } else {
                            edge_residual(&a, &b.compose(&p), &z)
                        }
                    };
                    numeric.set_column(j, &((r(&d) - r(&(-d))) / (2.0 * h)));
                }
                let err = (analytic - numeric).abs().max();
                assert!(err < 1e-6, "trial {trial}, pose {which}: max error {err}");
            }
        }
    }

    #[test]
    fn log_inverts_exp_at_every_angle_scale() {
        for theta in [0.0, 1e-9, 2e-6, 1e-5, 1e-3, 0.049, 0.051, 1.0, 3.1] {
            let xi = Vector6::new(3.0, -2.0, 1.0, theta * 0.6, 0.0, -theta * 0.8);
            // Se3::exp itself keeps ~1e-10 here (its own series switch).
            let err = (se3_log(&Se3::exp(&xi)) - xi).abs().max();
            assert!(err < 1e-9, "angle {theta}: {err}");
        }
    }

    #[test]
    fn residual_is_zero_for_an_exact_measurement() {
        let mut rng = Rng::new(5);
        let a = random_pose(&mut rng, 2.0, 10.0);
        let b = random_pose(&mut rng, 2.0, 10.0);
        let r = edge_residual(&a, &b, &a.inverse().compose(&b));
        assert!(r.norm() < 1e-12, "{r}");
        let lin = linearise(&a, &b, &a.inverse().compose(&b));
        // At r = 0: ∂r/∂δ_b = I and ∂r/∂δ_a = −Ad(T_b⁻¹ T_a).
        assert!((lin.d_b - Matrix6::identity()).abs().max() < 1e-12);
        let ad = b.inverse().compose(&a).adjoint();
        assert!((lin.d_a + ad).abs().max() < 1e-10);
    }
}
