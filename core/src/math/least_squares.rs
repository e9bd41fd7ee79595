//! Gauss–Newton and Levenberg–Marquardt steps on fixed-size normal equations.

use super::ldlt::Ldlt;
use nalgebra::{SMatrix, SVector};

/// Why a least-squares step could not be computed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum SolverError {
    /// The (damped) normal matrix is not positive definite: the parameters
    /// are not all constrained by the residuals added so far.
    Degenerate,
    /// A residual, Jacobian or weight was NaN or infinite.
    NonFinite,
}

/// Accumulated normal equations `H = Σ wᵢ Jᵢᵀ Jᵢ`, `g = Σ wᵢ Jᵢᵀ rᵢ` for `N`
/// parameters, and the cost `½ Σ wᵢ |rᵢ|²`.
///
/// The step `δ` solves `H δ = −g`; apply it with the parameterisation's
/// own ⊞ (e.g. `T ← T · Se3::exp(δ)`).
#[derive(Clone, Debug)]
pub struct NormalEquations<const N: usize> {
    /// `Σ wᵢ Jᵢᵀ Jᵢ`.
    pub hessian: SMatrix<f64, N, N>,
    /// `Σ wᵢ Jᵢᵀ rᵢ`.
    pub gradient: SVector<f64, N>,
    /// `½ Σ wᵢ |rᵢ|²`.
    pub cost: f64,
    /// Number of residual blocks added.
    pub count: usize,
    non_finite: bool,
}

impl<const N: usize> Default for NormalEquations<N> {
    fn default() -> Self {
        Self::new()
    }
}

impl<const N: usize> NormalEquations<N> {
    /// Empty normal equations.
    pub fn new() -> Self {
        Self {
            hessian: SMatrix::zeros(),
            gradient: SVector::zeros(),
            cost: 0.0,
            count: 0,
            non_finite: false,
        }
    }

    /// Adds one residual block `r` (dimension `M`) with Jacobian `J = ∂r/∂x`
    /// and weight `w` (e.g. a robust-kernel weight). Non-finite input is
    /// remembered and makes the next solve fail with [`SolverError::NonFinite`].
    pub fn add<const M: usize>(
        &mut self,
        jacobian: &SMatrix<f64, M, N>,
        residual: &SVector<f64, M>,
        weight: f64,
    ) {
        if !weight.is_finite()
            || residual.iter().any(|v| !v.is_finite())
            || jacobian.iter().any(|v| !v.is_finite())
        {
            self.non_finite = true;
            return;
        }
        let jt = jacobian.transpose();
        self.hessian += jt * jacobian * weight;
        self.gradient += jt * residual * weight;
        self.cost += 0.5 * weight * residual.norm_squared();
        self.count += 1;
    }

    /// The Gauss–Newton step: `H δ = −g`.
    pub fn gauss_newton_step(&self) -> Result<SVector<f64, N>, SolverError> {
        self.damped_step(0.0)
    }

    /// The Levenberg–Marquardt step `(H + λ·diag(H)) δ = −g` (Marquardt's
    /// scaling; `λ = 0` is Gauss–Newton).
    pub fn levenberg_marquardt_step(&self, lambda: f64) -> Result<SVector<f64, N>, SolverError> {
        self.damped_step(lambda)
    }

    fn damped_step(&self, lambda: f64) -> Result<SVector<f64, N>, SolverError> {
        if self.non_finite || !lambda.is_finite() {
            return Err(SolverError::NonFinite);
        }
        let mut h = self.hessian;
        for i in 0..N {
            h[(i, i)] += lambda * self.hessian[(i, i)];
        }
        let f = Ldlt::new(&h).ok_or(SolverError::Degenerate)?;
        Ok(-f.solve(&self.gradient))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::Se3;
    use approx::assert_relative_eq;
    use nalgebra::{Matrix3x6, Vector3, Vector6};

    /// Point-to-point alignment: recover a pose from exact correspondences.
    #[test]
    fn gauss_newton_recovers_pose() {
        let truth = Se3::exp(&Vector6::new(0.3, -0.1, 0.5, 0.2, -0.3, 0.1));
        let pts = [
            Vector3::new(1.0, 0.0, 2.0),
            Vector3::new(-1.0, 0.5, 3.0),
            Vector3::new(0.0, -1.0, 1.5),
            Vector3::new(2.0, 1.0, 4.0),
        ];
        let mut est = Se3::identity();
        for _ in 0..10 {
            let mut ne = NormalEquations::<6>::new();
            for p in &pts {
                // r(δ) = (T·exp(δ))·p − T_true·p; ∂r/∂δ at 0 = R [I, −[p]×]
                let r = est.transform_point(p) - truth.transform_point(p);
                let rm = est.rotation.matrix();
                let mut j = Matrix3x6::zeros();
                j.fixed_view_mut::<3, 3>(0, 0).copy_from(&rm);
                j.fixed_view_mut::<3, 3>(0, 3)
                    .copy_from(&(-rm * crate::math::hat(p)));
                ne.add(&j, &r, 1.0);
            }
            let delta = ne.levenberg_marquardt_step(1e-6).unwrap();
            est = est.compose(&Se3::exp(&delta));
        }
        assert_relative_eq!(est.matrix(), truth.matrix(), epsilon = 1e-9);
    }

    #[test]
    fn degenerate_and_non_finite_are_errors() {
        let mut ne = NormalEquations::<2>::new();
        ne.add(
            &nalgebra::Matrix1x2::new(1.0, 0.0),
            &nalgebra::Vector1::new(1.0),
            1.0,
        );
        assert_eq!(ne.gauss_newton_step(), Err(SolverError::Degenerate));
        ne.add(
            &nalgebra::Matrix1x2::new(0.0, 1.0),
            &nalgebra::Vector1::new(f64::NAN),
            1.0,
        );
        assert_eq!(ne.gauss_newton_step(), Err(SolverError::NonFinite));
    }
}
