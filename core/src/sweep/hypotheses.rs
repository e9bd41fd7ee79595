//! Inverse-depth hypotheses of the sweep: the spheres' radii.

/// `N` inverse depths `inv_i = inv_min + i·(inv_max − inv_min)/(N−1)`
/// (1/metres), `i = 0…N−1`; `inv_min ≈ 0` is infinity, `inv_max = 1/min_depth`.
///
/// Depth outputs are inverse-depth **indices** (fractional `i`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct InverseDepthHypotheses {
    /// Number of hypotheses `N` (≥ 2).
    pub count: usize,
    /// Smallest inverse depth, 1/m (0 = infinity).
    pub inv_min: f64,
    /// Largest inverse depth, 1/m (`1/min_depth`).
    pub inv_max: f64,
}

impl InverseDepthHypotheses {
    /// `count` hypotheses from infinity (`inv_min = 0`) to `min_depth` metres.
    pub fn from_min_depth(count: usize, min_depth: f64) -> Self {
        Self {
            count,
            inv_min: 0.0,
            inv_max: 1.0 / min_depth,
        }
    }

    /// Spacing between two hypotheses, 1/m.
    pub fn step(&self) -> f64 {
        (self.inv_max - self.inv_min) / (self.count as f64 - 1.0)
    }

    /// Inverse depth (1/m) of the (fractional) index `i`.
    pub fn inverse_depth(&self, index: f64) -> f64 {
        self.inv_min + index * self.step()
    }

    /// Fractional index of the inverse depth `inv` (1/m); not clamped.
    pub fn index(&self, inv: f64) -> f64 {
        (inv - self.inv_min) / self.step()
    }

    /// Depth (metres) of the index `i`; `f64::INFINITY` at inverse depth 0.
    pub fn depth(&self, index: f64) -> f64 {
        let inv = self.inverse_depth(index);
        if inv > 0.0 {
            1.0 / inv
        } else {
            f64::INFINITY
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn end_points_and_inverse() {
        let h = InverseDepthHypotheses::from_min_depth(192, 0.5);
        assert_eq!(h.inverse_depth(0.0), 0.0);
        assert_relative_eq!(h.inverse_depth(191.0), 2.0, epsilon = 1e-12);
        assert_relative_eq!(h.depth(191.0), 0.5, epsilon = 1e-12);
        assert!(h.depth(0.0).is_infinite());
        assert_relative_eq!(h.index(h.inverse_depth(37.25)), 37.25, epsilon = 1e-9);
    }
}
