//! Polynomials with coefficients in increasing degree order.

/// `Σ cᵢ xⁱ` by Horner's scheme.
pub(crate) fn eval(coeffs: &[f64], x: f64) -> f64 {
    coeffs.iter().rev().fold(0.0, |acc, c| acc * x + c)
}

/// `(p(x), p'(x))` by Horner's scheme.
pub(crate) fn eval_with_derivative(coeffs: &[f64], x: f64) -> (f64, f64) {
    let mut p = 0.0;
    let mut dp = 0.0;
    for c in coeffs.iter().rev() {
        dp = dp * x + p;
        p = p * x + c;
    }
    (p, dp)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn horner() {
        let c = [1.0, -2.0, 0.5, 3.0]; // 1 − 2x + 0.5x² + 3x³
        assert_eq!(eval(&c, 2.0), 1.0 - 4.0 + 2.0 + 24.0);
        let (p, dp) = eval_with_derivative(&c, 2.0);
        assert_eq!(p, 23.0);
        assert_eq!(dp, -2.0 + 2.0 + 36.0);
        assert_eq!(eval(&[], 3.0), 0.0);
    }
}
