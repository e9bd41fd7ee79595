//! Depth error against ground truth: the paper's Eq. 1,
//! `E = 100/N · |n − n*|` (percent of the index range), over valid GT rays.
//!
//! Ground truth is inverse depth in 1/m (the OmniMVS `omnidepth_gt` maps);
//! it becomes an index through the sweep's hypotheses, clamped to
//! `[0, N−1]`. A GT ray is valid when its inverse depth is finite and ≥ 0.

use crate::io::depth_output::first_non_index;
use omnislam_core::sweep::InverseDepthHypotheses;

/// Accumulated error statistics over one or more frames.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct DepthMetrics {
    /// Frames evaluated.
    pub frames: usize,
    /// Valid GT rays evaluated.
    pub rays: usize,
    /// Mean E, percent.
    pub mean_e: f64,
    /// Share of rays with E > 1 %, percent.
    pub share_e_gt_1: f64,
    /// Share of rays with E > 3 %, percent.
    pub share_e_gt_3: f64,
    /// Share of rays with E > 5 %, percent.
    pub share_e_gt_5: f64,
    /// Root mean square of E, percent.
    pub rms_e: f64,
    /// Root mean square of `n − n*`, indices.
    pub rms_index: f64,
}

/// Running sums behind [`DepthMetrics`].
#[derive(Clone, Copy, Debug, Default)]
pub struct MetricsAccumulator {
    frames: usize,
    rays: usize,
    sum_e: f64,
    sum_e2: f64,
    gt1: usize,
    gt3: usize,
    gt5: usize,
    count: usize,
}

/// Why a prediction could not be evaluated.
#[derive(Debug, thiserror::Error)]
pub enum EvalError {
    /// Prediction and ground truth differ in size.
    #[error("prediction has {pred} rays but ground truth {gt}")]
    Size {
        /// Rays in the prediction.
        pred: usize,
        /// Rays in the ground truth.
        gt: usize,
    },
    /// The prediction holds NaN or infinity.
    #[error("prediction holds NaN or infinity at ray {0}")]
    NonFinite(usize),
    /// The prediction holds a value outside the index range `0 … N−1`: it
    /// is not an index map of these hypotheses.
    #[error("prediction holds {value} at ray {ray}, outside the index range 0 … {max} (not an index map of {count} hypotheses?)")]
    OutOfRange {
        /// The ray.
        ray: usize,
        /// Its value.
        value: f32,
        /// The largest index, `N − 1`.
        max: usize,
        /// Hypotheses `N`.
        count: usize,
    },
}

impl MetricsAccumulator {
    /// A new, empty accumulator for `count` hypotheses.
    pub fn new(count: usize) -> Self {
        Self {
            count,
            ..Self::default()
        }
    }

    /// Adds one frame: `pred` is an index map, `gt_inv` inverse depth (1/m).
    pub fn add(
        &mut self,
        pred: &[f32],
        gt_inv: &[f32],
        hyps: &InverseDepthHypotheses,
    ) -> Result<(), EvalError> {
        if pred.len() != gt_inv.len() {
            return Err(EvalError::Size {
                pred: pred.len(),
                gt: gt_inv.len(),
            });
        }
        if let Some(i) = pred.iter().position(|v| !v.is_finite()) {
            return Err(EvalError::NonFinite(i));
        }
        let max = (hyps.count - 1) as f64;
        if let Some((ray, value)) = first_non_index(pred, hyps.count) {
            return Err(EvalError::OutOfRange {
                ray,
                value,
                max: hyps.count - 1,
                count: hyps.count,
            });
        }
        let scale = 100.0 / hyps.count as f64;
        for (&p, &g) in pred.iter().zip(gt_inv) {
            if !(g.is_finite() && g >= 0.0) {
                continue;
            }
            let n_star = hyps.index(f64::from(g)).clamp(0.0, max);
            let e = scale * (f64::from(p) - n_star).abs();
            self.rays += 1;
            self.sum_e += e;
            self.sum_e2 += e * e;
            self.gt1 += usize::from(e > 1.0);
            self.gt3 += usize::from(e > 3.0);
            self.gt5 += usize::from(e > 5.0);
        }
        self.frames += 1;
        Ok(())
    }

    /// The metrics so far.
    pub fn metrics(&self) -> DepthMetrics {
        let n = self.rays.max(1) as f64;
        let share = |c: usize| 100.0 * c as f64 / n;
        let rms_e = (self.sum_e2 / n).sqrt();
        DepthMetrics {
            frames: self.frames,
            rays: self.rays,
            mean_e: self.sum_e / n,
            share_e_gt_1: share(self.gt1),
            share_e_gt_3: share(self.gt3),
            share_e_gt_5: share(self.gt5),
            rms_e,
            rms_index: rms_e * self.count as f64 / 100.0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_index_outside_the_hypotheses_is_an_error() {
        let hyps = InverseDepthHypotheses::from_min_depth(16, 0.5);
        let mut acc = MetricsAccumulator::new(16);
        let gt = [0.5f32; 3];
        assert!(acc.add(&[0.0, 7.5, 15.0], &gt, &hyps).is_ok());
        for bad in [-0.5f32, 15.5, 1e30] {
            let e = acc.add(&[1.0, bad, 2.0], &gt, &hyps).unwrap_err();
            assert!(matches!(e, EvalError::OutOfRange { ray: 1, .. }), "{e}");
        }
        assert_eq!(acc.metrics().frames, 1);
    }

    #[test]
    fn eq1_and_shares() {
        let h = InverseDepthHypotheses::from_min_depth(100, 0.5); // step 2/99
        let gt = [0.0, h.inverse_depth(10.0) as f32, f32::NAN, -1.0];
        let pred = [2.0, 10.0, 5.0, 5.0];
        let mut acc = MetricsAccumulator::new(100);
        acc.add(&pred, &gt, &h).unwrap();
        let m = acc.metrics();
        assert_eq!(m.rays, 2);
        assert!((m.mean_e - 1.0).abs() < 1e-4);
        assert!((m.share_e_gt_1 - 50.0).abs() < 1e-9);
        assert_eq!(m.share_e_gt_3, 0.0);
        assert!(acc.add(&[f32::NAN; 4], &gt, &h).is_err());
        assert!(acc.add(&pred[..3], &gt, &h).is_err());
    }
}
