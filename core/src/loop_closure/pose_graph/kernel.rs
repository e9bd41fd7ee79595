//! Robust kernels on an edge's squared Mahalanobis distance.

/// A robust kernel `ρ(s)` of the squared Mahalanobis distance
/// `s = rᵀ Ω r` of one edge (dimensionless, `χ²` with 6 degrees of
/// freedom for a correct edge with a true information `Ω`).
///
/// Its `scale` is a Mahalanobis distance `√s`: below it every kernel counts
/// `s` (the plain least-squares cost), above it the kernel grows more
/// slowly, so that one edge with a wildly wrong measurement (a false loop)
/// cannot pull the whole graph with a force that grows with its error.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum RobustKernel {
    /// Plain least squares: `ρ(s) = s`.
    None,
    /// Huber: `ρ(s) = s` for `√s ≤ scale`, else `2·scale·√s − scale²`.
    /// The pull of an edge is bounded but does not fall off: a false edge
    /// still pulls with the force of an edge `scale` away.
    Huber {
        /// Mahalanobis distance where the cost turns linear.
        scale: f64,
    },
    /// Cauchy: `ρ(s) = scale²·ln(1 + s/scale²)`. Redescending: an edge far
    /// beyond `scale` pulls less the farther it is, so a false loop is
    /// nearly ignored once the correct edges agree with one another.
    Cauchy {
        /// Mahalanobis distance where the weight has fallen to ½.
        scale: f64,
    },
}

impl RobustKernel {
    /// `(ρ(s), ρ'(s))`: the robust cost of a squared distance `s ≥ 0` and
    /// its derivative, the weight of the edge in the reweighted normal
    /// equations.
    pub fn evaluate(&self, s: f64) -> (f64, f64) {
        match *self {
            RobustKernel::None => (s, 1.0),
            RobustKernel::Huber { scale } => {
                if s <= scale * scale {
                    (s, 1.0)
                } else {
                    let d = libm::sqrt(s);
                    (2.0 * scale * d - scale * scale, scale / d)
                }
            }
            RobustKernel::Cauchy { scale } => {
                let c2 = scale * scale;
                (c2 * libm::log1p(s / c2), 1.0 / (1.0 + s / c2))
            }
        }
    }

    /// Whether the kernel's parameters are usable (a positive, finite scale).
    pub fn is_valid(&self) -> bool {
        match *self {
            RobustKernel::None => true,
            RobustKernel::Huber { scale } | RobustKernel::Cauchy { scale } => {
                scale > 0.0 && scale.is_finite()
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn weights_are_derivatives_of_the_costs() {
        let kernels = [
            RobustKernel::None,
            RobustKernel::Huber { scale: 2.0 },
            RobustKernel::Cauchy { scale: 2.0 },
        ];
        for k in kernels {
            for s in [0.0, 0.5, 3.9, 4.1, 10.0, 1e4] {
                let h = 1e-6 * (1.0 + s);
                let lo = if s >= h { s - h } else { s };
                let numeric = (k.evaluate(s + h).0 - k.evaluate(lo).0) / (s + h - lo);
                let (_, w) = k.evaluate(s);
                assert!(
                    (numeric - w).abs() < 1e-5,
                    "{k:?} at s = {s}: {numeric} vs {w}"
                );
            }
            // Quadratic near zero: ρ(s) ≈ s.
            assert!((k.evaluate(1e-8).0 - 1e-8).abs() < 1e-14);
        }
        // Cauchy redescends: its pull √s·ρ'(s) falls beyond the scale, Huber's
        // stays at the scale.
        let pull = |k: RobustKernel, s: f64| libm::sqrt(s) * k.evaluate(s).1;
        let c = RobustKernel::Cauchy { scale: 2.0 };
        let h = RobustKernel::Huber { scale: 2.0 };
        assert!(pull(c, 400.0) < 0.25 * pull(c, 4.0));
        assert!((pull(h, 400.0) - 2.0).abs() < 1e-12);
        assert!(!RobustKernel::Huber { scale: 0.0 }.is_valid());
        assert!(!RobustKernel::Cauchy { scale: f64::NAN }.is_valid());
    }
}
