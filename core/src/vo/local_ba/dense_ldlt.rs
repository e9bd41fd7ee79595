//! LDLᵀ factorisation of a dense symmetric matrix of run-time size, in a
//! caller slice: the reduced camera system of the local bundle adjustment
//! (`6·K` square for `K` free keyframes), whose size cannot be a const
//! generic as [`crate::math::Ldlt`]'s is.
//!
//! The matrix is row-major, `n × n`; only its lower triangle is read. The
//! factor overwrites it: `L` (unit lower triangular) below the diagonal, `D`
//! on it. No square roots; a pivot that is not clearly positive is a typed
//! failure rather than a NaN.

/// Why a dense LDLᵀ factorisation or solve failed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum DenseLdltError {
    /// The slice is shorter than `n²` (matrix) or `n` (right-hand side).
    ShortSlice,
    /// Pivot `pivot` is not positive beyond `1e-12` times the largest
    /// diagonal entry, or a value is not finite: the matrix is not
    /// (numerically) positive definite.
    NotPositiveDefinite {
        /// Index of the failing pivot.
        pivot: usize,
    },
}

/// Factorises the symmetric `n × n` row-major matrix `a` in place into
/// `L·D·Lᵀ` (see the module documentation for the layout); the upper
/// triangle is neither read nor written.
///
/// Row by row (Crout): row `i` first holds `w_ik = L_ik·D_k`, built from
/// rows `i` and `k` of the factor (both contiguous), then is divided by `D`.
pub fn ldlt_factor(a: &mut [f64], n: usize) -> Result<(), DenseLdltError> {
    let a = a.get_mut(..n * n).ok_or(DenseLdltError::ShortSlice)?;
    let mut scale = 0.0_f64;
    for i in 0..n {
        let d = a[i * n + i];
        if !d.is_finite() {
            return Err(DenseLdltError::NotPositiveDefinite { pivot: i });
        }
        scale = scale.max(d.abs());
    }
    let tol = 1e-12 * scale.max(f64::MIN_POSITIVE);
    for i in 0..n {
        let (done, rest) = a.split_at_mut(i * n);
        let row = &mut rest[..n];
        for j in 0..i {
            let l_j = &done[j * n..j * n + j];
            let s: f64 = row[..j].iter().zip(l_j).map(|(w, l)| w * l).sum();
            row[j] -= s;
        }
        let mut d = row[i];
        for k in 0..i {
            let w = row[k];
            let l = w / done[k * n + k];
            d -= l * w;
            row[k] = l;
        }
        if !(d > tol) {
            return Err(DenseLdltError::NotPositiveDefinite { pivot: i });
        }
        row[i] = d;
    }
    Ok(())
}

/// Solves `A x = b` in place (`b` becomes `x`) with the factor that
/// [`ldlt_factor`] left in `factor`.
pub fn ldlt_solve(factor: &[f64], n: usize, b: &mut [f64]) -> Result<(), DenseLdltError> {
    let f = factor.get(..n * n).ok_or(DenseLdltError::ShortSlice)?;
    let x = b.get_mut(..n).ok_or(DenseLdltError::ShortSlice)?;
    for i in 0..n {
        let row = &f[i * n..i * n + i];
        let s: f64 = row.iter().zip(&x[..i]).map(|(l, v)| l * v).sum();
        x[i] -= s;
    }
    for i in 0..n {
        x[i] /= f[i * n + i];
    }
    for i in (0..n).rev() {
        let mut s = x[i];
        for k in (i + 1)..n {
            s -= f[k * n + i] * x[k];
        }
        x[i] = s;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A symmetric positive definite matrix `M·Mᵀ + n·I` from a fixed
    /// pseudo-random `M`.
    fn spd(n: usize, out: &mut [f64]) {
        let mut seed = 12345u64;
        let mut m = [0.0; 24 * 24];
        for v in m.iter_mut().take(n * n) {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            *v = ((seed >> 11) as f64 / (1u64 << 53) as f64) - 0.5;
        }
        for i in 0..n {
            for j in 0..n {
                let mut s = if i == j { n as f64 * 0.1 } else { 0.0 };
                for k in 0..n {
                    s += m[i * n + k] * m[j * n + k];
                }
                out[i * n + j] = s;
            }
        }
    }

    #[test]
    fn solves_a_known_system() {
        // A·x = b with x chosen; A symmetric positive definite, 24 × 24.
        let n = 24;
        let mut a = [0.0; 24 * 24];
        spd(n, &mut a);
        let x_true: [f64; 24] = core::array::from_fn(|i| (i as f64 - 7.5) * 0.25);
        let mut b = [0.0; 24];
        for i in 0..n {
            b[i] = (0..n).map(|k| a[i * n + k] * x_true[k]).sum();
        }
        let orig = a;
        ldlt_factor(&mut a, n).unwrap();
        ldlt_solve(&a, n, &mut b).unwrap();
        for i in 0..n {
            assert!((b[i] - x_true[i]).abs() < 1e-10, "x[{i}] = {}", b[i]);
        }
        // L·D·Lᵀ reproduces the matrix.
        for i in 0..n {
            for j in 0..=i {
                let mut s = 0.0;
                for k in 0..=j {
                    let lik = if k == i { 1.0 } else { a[i * n + k] };
                    let ljk = if k == j { 1.0 } else { a[j * n + k] };
                    s += lik * a[k * n + k] * ljk;
                }
                assert!((s - orig[i * n + j]).abs() < 1e-12);
            }
        }
    }

    #[test]
    fn matches_the_fixed_size_ldlt() {
        let n = 6;
        let mut a = [0.0; 36];
        spd(n, &mut a);
        let m = nalgebra::Matrix6::from_row_slice(&a);
        let b = nalgebra::Vector6::new(1.0, -2.0, 0.5, 3.0, 0.0, -1.0);
        let expect = crate::math::Ldlt::new(&m).unwrap().solve(&b);
        let mut x = [0.0; 6];
        x.copy_from_slice(b.as_slice());
        ldlt_factor(&mut a, n).unwrap();
        ldlt_solve(&a, n, &mut x).unwrap();
        for i in 0..6 {
            assert!((x[i] - expect[i]).abs() < 1e-12);
        }
    }

    #[test]
    fn indefinite_singular_and_short_input_are_errors() {
        // [[1, 2], [2, 1]] is indefinite: the second pivot is 1 − 4 = −3.
        let mut a = [1.0, 2.0, 2.0, 1.0];
        assert_eq!(
            ldlt_factor(&mut a, 2),
            Err(DenseLdltError::NotPositiveDefinite { pivot: 1 })
        );
        let mut s = [1.0, 1.0, 1.0, 1.0];
        assert_eq!(
            ldlt_factor(&mut s, 2),
            Err(DenseLdltError::NotPositiveDefinite { pivot: 1 })
        );
        let mut nan = [f64::NAN, 0.0, 0.0, 1.0];
        assert!(ldlt_factor(&mut nan, 2).is_err());
        let mut short = [1.0; 3];
        assert_eq!(ldlt_factor(&mut short, 2), Err(DenseLdltError::ShortSlice));
        let f = [1.0, 0.0, 0.0, 1.0];
        assert_eq!(
            ldlt_solve(&f, 2, &mut [1.0]),
            Err(DenseLdltError::ShortSlice)
        );
        // The empty system is fine.
        assert_eq!(ldlt_factor(&mut [], 0), Ok(()));
    }
}
