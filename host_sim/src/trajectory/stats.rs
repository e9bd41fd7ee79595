//! Summary statistics of a set of errors, as evo reports them.

/// Statistics of non-negative errors (the unit is the caller's: metres,
/// %, °/m), numpy's definitions as evo uses them.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct ErrorStats {
    /// `sqrt(mean(e²))`.
    pub rmse: f64,
    /// Arithmetic mean.
    pub mean: f64,
    /// The middle value (mean of the two middle ones for an even count).
    pub median: f64,
    /// Population standard deviation `sqrt(mean((e − mean)²))`.
    pub std: f64,
    /// Smallest error.
    pub min: f64,
    /// Largest error.
    pub max: f64,
    /// Number of errors.
    pub count: usize,
}

impl ErrorStats {
    /// The statistics of `errors`; `None` when there are none.
    pub fn of(errors: &[f64]) -> Option<Self> {
        if errors.is_empty() {
            return None;
        }
        let n = errors.len() as f64;
        let mean = errors.iter().sum::<f64>() / n;
        let rmse = (errors.iter().map(|e| e * e).sum::<f64>() / n).sqrt();
        let std = (errors.iter().map(|e| (e - mean) * (e - mean)).sum::<f64>() / n).sqrt();
        let mut sorted = errors.to_vec();
        sorted.sort_by(f64::total_cmp);
        let m = sorted.len() / 2;
        let median = if sorted.len() % 2 == 1 {
            sorted[m]
        } else {
            0.5 * (sorted[m - 1] + sorted[m])
        };
        Some(Self {
            rmse,
            mean,
            median,
            std,
            min: sorted[0],
            max: sorted[sorted.len() - 1],
            count: errors.len(),
        })
    }

    /// These statistics with every value multiplied by `k ≥ 0` (a change
    /// of unit).
    pub fn scaled(&self, k: f64) -> Self {
        Self {
            rmse: self.rmse * k,
            mean: self.mean * k,
            median: self.median * k,
            std: self.std * k,
            min: self.min * k,
            max: self.max * k,
            count: self.count,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numpy_definitions() {
        let s = ErrorStats::of(&[3.0, 1.0, 4.0, 1.0]).unwrap();
        assert_eq!(s.mean, 2.25);
        assert_eq!(s.median, 2.0);
        assert_eq!(s.min, 1.0);
        assert_eq!(s.max, 4.0);
        assert!((s.rmse - (27.0f64 / 4.0).sqrt()).abs() < 1e-15);
        assert!((s.std - (27.0f64 / 4.0 - 2.25 * 2.25).sqrt()).abs() < 1e-15);
        assert_eq!(ErrorStats::of(&[2.0, 7.0, 5.0]).unwrap().median, 5.0);
        assert_eq!(ErrorStats::of(&[]), None);
        assert_eq!(s.scaled(2.0).max, 8.0);
    }
}
