//! LDLᵀ factorisation of small symmetric matrices of compile-time size.
//!
//! Hand-written rather than nalgebra's `Cholesky` because Gauss–Newton
//! systems are often only semi-definite: LDLᵀ reports a vanishing pivot as a
//! typed failure (`None`) instead of a NaN, and needs no square roots.

use nalgebra::{SMatrix, SVector};

/// `A = L · D · Lᵀ` with `L` unit lower triangular and `D` diagonal.
#[derive(Clone, Debug)]
pub struct Ldlt<const N: usize> {
    /// Strictly lower part holds `L`; the diagonal holds `D`.
    packed: SMatrix<f64, N, N>,
}

impl<const N: usize> Ldlt<N> {
    /// Factorises the symmetric matrix `a` (only its lower triangle is read).
    ///
    /// Returns `None` when a pivot is not positive beyond `1e-12` times the
    /// largest diagonal entry (the matrix is not positive definite, or it is
    /// numerically singular) or when `a` holds a non-finite value.
    pub fn new(a: &SMatrix<f64, N, N>) -> Option<Self> {
        if a.iter().any(|v| !v.is_finite()) {
            return None;
        }
        let scale = (0..N).map(|i| a[(i, i)].abs()).fold(0.0_f64, f64::max);
        let tol = 1e-12 * scale.max(f64::MIN_POSITIVE);
        let mut p = SMatrix::<f64, N, N>::zeros();
        for j in 0..N {
            let mut d = a[(j, j)];
            for k in 0..j {
                d -= p[(j, k)] * p[(j, k)] * p[(k, k)];
            }
            if d.is_nan() || d <= tol {
                return None;
            }
            p[(j, j)] = d;
            for i in (j + 1)..N {
                let mut l = a[(i, j)];
                for k in 0..j {
                    l -= p[(i, k)] * p[(j, k)] * p[(k, k)];
                }
                p[(i, j)] = l / d;
            }
        }
        Some(Self { packed: p })
    }

    /// The diagonal `D`.
    pub fn d(&self) -> SVector<f64, N> {
        self.packed.diagonal()
    }

    /// Solves `A x = b`.
    pub fn solve(&self, b: &SVector<f64, N>) -> SVector<f64, N> {
        let p = &self.packed;
        let mut x = *b;
        // L y = b
        for i in 0..N {
            for k in 0..i {
                x[i] -= p[(i, k)] * x[k];
            }
        }
        // D z = y
        for i in 0..N {
            x[i] /= p[(i, i)];
        }
        // Lᵀ x = z
        for i in (0..N).rev() {
            for k in (i + 1)..N {
                x[i] -= p[(k, i)] * x[k];
            }
        }
        x
    }
}

/// Solves the symmetric positive-definite system `A x = b`; `None` when `A`
/// is not positive definite (see [`Ldlt::new`]).
pub fn solve_ldlt<const N: usize>(
    a: &SMatrix<f64, N, N>,
    b: &SVector<f64, N>,
) -> Option<SVector<f64, N>> {
    Ldlt::new(a).map(|f| f.solve(b))
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;
    use nalgebra::{Matrix4, Vector4};

    #[test]
    fn solves_known_system() {
        // A = Mᵀ M + I is SPD; x known, b = A x.
        let m = Matrix4::new(
            1.0, 2.0, 0.0, -1.0, 0.5, 1.0, 3.0, 0.0, -2.0, 0.0, 1.0, 1.0, 0.0, 1.0, -1.0, 2.0,
        );
        let a = m.transpose() * m + Matrix4::identity();
        let x = Vector4::new(1.0, -2.0, 0.5, 3.0);
        let b = a * x;
        let f = Ldlt::new(&a).unwrap();
        assert_relative_eq!(f.solve(&b), x, epsilon = 1e-10);
        // L D Lᵀ reproduces A.
        let mut l = f.packed;
        for i in 0..4 {
            l[(i, i)] = 1.0;
            for j in (i + 1)..4 {
                l[(i, j)] = 0.0;
            }
        }
        let d = Matrix4::from_diagonal(&f.d());
        assert_relative_eq!(l * d * l.transpose(), a, epsilon = 1e-10);
    }

    #[test]
    fn rejects_singular_indefinite_and_nan() {
        let singular = Matrix4::from_diagonal(&Vector4::new(1.0, 1.0, 0.0, 1.0));
        assert!(Ldlt::new(&singular).is_none());
        let indefinite = Matrix4::from_diagonal(&Vector4::new(1.0, -1.0, 1.0, 1.0));
        assert!(Ldlt::new(&indefinite).is_none());
        let mut nan = Matrix4::identity();
        nan[(2, 1)] = f64::NAN;
        assert!(Ldlt::new(&nan).is_none());
    }
}
