//! Timestamp association of an estimate with its ground truth, as evo's
//! `sync.associate_trajectories` does it.

/// Matched pairs of poses, `(estimate index, ground-truth index)`, in time
/// order, each pose in at most one pair.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Association {
    /// `(estimate, ground truth)` indices, both strictly increasing.
    pub pairs: Vec<(usize, usize)>,
    /// The largest `|t_est + t_offset − t_gt|` over the pairs, seconds
    /// (0 without pairs).
    pub max_abs_dt: f64,
}

/// The index of the value of `sorted` nearest to `t`, the earlier one on a
/// tie (as numpy's `argmin`); `None` for an empty slice.
fn nearest(sorted: &[f64], t: f64) -> Option<usize> {
    let k = sorted.partition_point(|&s| s < t);
    match (k.checked_sub(1), sorted.get(k)) {
        (Some(b), Some(&after)) => Some(if t - sorted[b] <= after - t { b } else { k }),
        (Some(b), None) => Some(b),
        (None, Some(_)) => Some(k),
        (None, None) => None,
    }
}

/// Pairs the poses of the estimate (timestamps `est_t`, shifted by
/// `t_offset` seconds) with those of the ground truth (`gt_t`); both must be
/// strictly increasing (unchecked here, [`evaluate`](super::evaluate)
/// checks).
///
/// evo's rule: every pose of the shorter trajectory (the estimate when both
/// have as many) takes the nearest pose in time of the longer one, and keeps
/// it when the difference is at most `max_dt`. Where evo would match two
/// poses to one (only possible when `max_dt` is at least half the spacing
/// of the longer trajectory), the nearer one keeps it (the earlier on a
/// tie), so that every pose is in at most one pair; otherwise the result is
/// evo's.
pub fn associate(est_t: &[f64], gt_t: &[f64], max_dt: f64, t_offset: f64) -> Association {
    let est: Vec<f64> = est_t.iter().map(|t| t + t_offset).collect();
    let est_is_short = est.len() <= gt_t.len();
    let (short, long) = if est_is_short {
        (&est[..], gt_t)
    } else {
        (gt_t, &est[..])
    };
    // (short index, long index, |dt|), long indices non-decreasing.
    let mut matched: Vec<(usize, usize, f64)> = Vec::new();
    for (s, &t) in short.iter().enumerate() {
        let Some(l) = nearest(long, t) else { break };
        let dt = (long[l] - t).abs();
        if !(dt <= max_dt) {
            continue;
        }
        match matched.last_mut() {
            // Two poses on one: the nearer keeps it.
            Some(last) if last.1 == l => {
                if dt < last.2 {
                    *last = (s, l, dt);
                }
            }
            _ => matched.push((s, l, dt)),
        }
    }
    let max_abs_dt = matched.iter().fold(0.0f64, |m, p| m.max(p.2));
    let pairs = matched
        .into_iter()
        .map(|(s, l, _)| if est_is_short { (s, l) } else { (l, s) })
        .collect();
    Association { pairs, max_abs_dt }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nearest_prefers_the_earlier_on_a_tie() {
        let s = [0.0, 1.0, 2.0];
        assert_eq!(nearest(&s, -5.0), Some(0));
        assert_eq!(nearest(&s, 0.5), Some(0));
        assert_eq!(nearest(&s, 0.6), Some(1));
        assert_eq!(nearest(&s, 1.0), Some(1));
        assert_eq!(nearest(&s, 9.0), Some(2));
        assert_eq!(nearest(&[], 1.0), None);
    }

    #[test]
    fn matches_within_max_dt_with_offset_and_missing_poses() {
        let gt: Vec<f64> = (0..10).map(|i| i as f64 * 0.1).collect();
        // The estimate's clock runs 5 s ahead and 3 ms late; pose 4 is
        // missing; one extra estimate pose lies between GT stamps.
        let mut est: Vec<f64> = (0..10)
            .filter(|&i| i != 4)
            .map(|i| 5.0 + i as f64 * 0.1 + 0.003)
            .collect();
        est.insert(6, 5.0 + 0.65);
        let a = associate(&est, &gt, 0.01, -5.0);
        let expected: Vec<(usize, usize)> = (0..10)
            .filter(|&i| i != 4)
            .map(|i| (if i < 7 { i - usize::from(i > 4) } else { i }, i))
            .collect();
        assert_eq!(a.pairs, expected);
        assert!((a.max_abs_dt - 0.003).abs() < 1e-9, "{}", a.max_abs_dt);
        // Without the offset nothing matches.
        assert!(associate(&est, &gt, 0.01, 0.0).pairs.is_empty());
    }

    #[test]
    fn the_longer_trajectory_is_searched_and_each_pose_is_used_once() {
        // GT at 10 Hz, estimate at 20 Hz: each GT pose takes its nearest
        // estimate pose.
        let gt: Vec<f64> = (0..5).map(|i| i as f64 * 0.1).collect();
        let est: Vec<f64> = (0..10).map(|i| i as f64 * 0.05 + 0.001).collect();
        let a = associate(&est, &gt, 0.01, 0.0);
        assert_eq!(a.pairs, vec![(0, 0), (2, 1), (4, 2), (6, 3), (8, 4)]);
        // A max_dt over half the spacing: evo would give two estimate poses
        // the GT pose at 0.1 s; the nearer one keeps it.
        let gt = [0.0, 0.1];
        let est = [0.07, 0.09];
        assert_eq!(associate(&est, &gt, 0.5, 0.0).pairs, vec![(1, 1)]);
    }
}
