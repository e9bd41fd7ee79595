//! Map evaluation as the OmniSLAM paper defines it: completeness `C_tc`
//! (the fraction of ground-truth vertices with an estimated vertex within
//! `t`) and accuracy `A_ta` (the fraction of estimated vertices with a
//! ground-truth vertex within `t`), from nearest-vertex distances.

use rayon::prelude::*;
use std::collections::HashMap;

/// Completeness and accuracy at one threshold.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct ThresholdScore {
    /// Threshold `t`, metres.
    pub threshold: f64,
    /// `C_tc`: fraction of ground-truth vertices within `t` of an estimated vertex.
    pub completeness: f64,
    /// `A_ta`: fraction of estimated vertices within `t` of a ground-truth vertex.
    pub accuracy: f64,
}

/// The result of [`evaluate_map`].
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct MapEvaluation {
    /// Number of estimated vertices.
    pub pred_vertices: usize,
    /// Number of ground-truth vertices.
    pub gt_vertices: usize,
    /// One score per threshold, in the order given.
    pub scores: Vec<ThresholdScore>,
    /// Median distance from an estimated vertex to the nearest ground-truth
    /// vertex, metres (`null` when above the largest threshold's search radius).
    pub median_pred_to_gt: Option<f64>,
}

/// A uniform grid over points for radius-bounded nearest-neighbour queries.
pub struct PointGrid<'p> {
    points: &'p [[f32; 3]],
    cell: f32,
    cells: HashMap<[i32; 3], Vec<u32>>,
}

impl<'p> PointGrid<'p> {
    /// Buckets `points` into cubes of side `cell` metres (> 0).
    pub fn new(points: &'p [[f32; 3]], cell: f32) -> Self {
        let mut cells: HashMap<[i32; 3], Vec<u32>> = HashMap::new();
        for (i, p) in points.iter().enumerate() {
            cells.entry(Self::key(p, cell)).or_default().push(i as u32);
        }
        Self {
            points,
            cell,
            cells,
        }
    }

    fn key(p: &[f32; 3], cell: f32) -> [i32; 3] {
        p.map(|c| (c / cell).floor() as i32)
    }

    /// Distance from `q` to its nearest point, exact when it is at most the
    /// cell size; `None` when no point lies within one cell size.
    pub fn nearest_within_cell(&self, q: &[f32; 3]) -> Option<f32> {
        let k = Self::key(q, self.cell);
        let mut best = f32::INFINITY;
        for dz in -1..=1 {
            for dy in -1..=1 {
                for dx in -1..=1 {
                    if let Some(v) = self.cells.get(&[k[0] + dx, k[1] + dy, k[2] + dz]) {
                        for &i in v {
                            let p = self.points[i as usize];
                            let d2 = (p[0] - q[0]).powi(2)
                                + (p[1] - q[1]).powi(2)
                                + (p[2] - q[2]).powi(2);
                            best = best.min(d2);
                        }
                    }
                }
            }
        }
        let d = best.sqrt();
        (d <= self.cell).then_some(d)
    }
}

/// Nearest distances from each of `queries` to `reference`, exact up to
/// `radius` metres, `None` beyond.
pub fn nearest_distances(
    queries: &[[f32; 3]],
    reference: &[[f32; 3]],
    radius: f32,
) -> Vec<Option<f32>> {
    let grid = PointGrid::new(reference, radius);
    queries
        .par_iter()
        .map(|q| grid.nearest_within_cell(q))
        .collect()
}

fn fraction_within(d: &[Option<f32>], t: f64) -> f64 {
    if d.is_empty() {
        return 0.0;
    }
    d.iter()
        .filter(|x| matches!(x, Some(v) if (*v as f64) <= t))
        .count() as f64
        / d.len() as f64
}

/// Completeness and accuracy of the estimated vertices `pred` against the
/// ground-truth vertices `gt` at each of `thresholds` (metres, > 0).
pub fn evaluate_map(pred: &[[f32; 3]], gt: &[[f32; 3]], thresholds: &[f64]) -> MapEvaluation {
    let radius = thresholds.iter().copied().fold(0.0f64, f64::max).max(1e-6) as f32;
    let pred_to_gt = nearest_distances(pred, gt, radius);
    let gt_to_pred = nearest_distances(gt, pred, radius);
    let scores = thresholds
        .iter()
        .map(|&t| ThresholdScore {
            threshold: t,
            completeness: fraction_within(&gt_to_pred, t),
            accuracy: fraction_within(&pred_to_gt, t),
        })
        .collect();
    let mut sorted: Vec<f32> = pred_to_gt
        .iter()
        .map(|d| d.unwrap_or(f32::INFINITY))
        .collect();
    sorted.sort_by(f32::total_cmp);
    let median_pred_to_gt = sorted
        .get(sorted.len() / 2)
        .filter(|m| m.is_finite())
        .map(|&m| m as f64);
    MapEvaluation {
        pred_vertices: pred.len(),
        gt_vertices: gt.len(),
        scores,
        median_pred_to_gt,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fractions_on_a_shifted_grid() {
        let gt: Vec<[f32; 3]> = (0..100).map(|i| [i as f32 * 0.1, 0.0, 0.0]).collect();
        // Half the estimate is 0.05 off, half 0.5 off; it covers only x < 5.
        let pred: Vec<[f32; 3]> = (0..50)
            .map(|i| [i as f32 * 0.1, if i % 2 == 0 { 0.05 } else { 0.5 }, 0.0])
            .collect();
        let e = evaluate_map(&pred, &gt, &[0.1, 1.0]);
        assert_eq!(e.scores[0].accuracy, 0.5);
        assert_eq!(e.scores[1].accuracy, 1.0);
        // Within 0.1 m: only the 25 GT vertices under an even-index estimate
        // (0.05 m away); the odd ones are √(0.1² + 0.05²) ≈ 0.112 m from the
        // nearest even estimate and 0.5 m from the odd one above them.
        assert_eq!(e.scores[0].completeness, 0.25);
        // Within 1 m: x ≤ 5.7 (the estimate at (4.9, 0.5) reaches
        // √(1 − 0.5²) ≈ 0.866 m further along x), 58 of 100.
        assert_eq!(e.scores[1].completeness, 0.58);
        let d = nearest_distances(&[[100.0, 0.0, 0.0]], &gt, 1.0);
        assert_eq!(d, vec![None]);
    }
}
