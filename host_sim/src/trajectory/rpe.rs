//! The relative pose error over segments of ground-truth path length
//! (evo's RPE with `--delta_unit m`, KITTI's per-length errors).

use super::path::accumulated_distances;
use super::stats::ErrorStats;
use omnislam_core::math::Se3;

/// Which pose pairs `(i, j)` the RPE compares.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum RpePairs {
    /// Every pose `i` starts a segment (KITTI's, `evo_rpe --all_pairs` up
    /// to its nearest-length choice of `j`): overlapping segments.
    Every,
    /// Segments end to end from pose 0: `i₀ = 0`, `i_{k+1} = j(i_k)`:
    /// disjoint segments, the pairs of `evo_rpe --delta_unit m
    /// --pairs_from_reference` without `--all_pairs` (evo's default measures
    /// the path along the estimate instead).
    Chained,
}

/// For the ground-truth positions' path `d` ([`accumulated_distances`]),
/// the pairs `(i, j)` where `j` is the first pose after `i` with
/// `d[j] − d[i] ≥ delta`: from every `i` or chained (see [`RpePairs`]). A
/// pose whose remaining path is shorter than `delta` starts no pair.
pub fn segment_pairs(
    gt_positions: &[omnislam_core::math::Vector3<f64>],
    delta: f64,
    mode: RpePairs,
) -> Vec<(usize, usize)> {
    let d = accumulated_distances(gt_positions);
    let mut pairs = Vec::new();
    match mode {
        RpePairs::Every => {
            // d is non-decreasing, so j(i) is too: one forward sweep.
            let mut j = 0;
            for i in 0..d.len() {
                j = j.max(i + 1);
                while j < d.len() && d[j] - d[i] < delta {
                    j += 1;
                }
                if j == d.len() {
                    break;
                }
                pairs.push((i, j));
            }
        }
        RpePairs::Chained => {
            let mut i = 0;
            let mut j = 1;
            while j < d.len() {
                if d[j] - d[i] >= delta {
                    pairs.push((i, j));
                    i = j;
                }
                j += 1;
            }
        }
    }
    pairs
}

/// The relative error of one pair: `E = (Q_i⁻¹ Q_j)⁻¹ (P_i⁻¹ P_j)` (`Q`
/// ground truth, `P` estimate).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct RelativeError {
    /// First pose of the segment (index into the matched poses).
    pub i: usize,
    /// Last pose of the segment.
    pub j: usize,
    /// `|translation(E)|`, metres.
    pub translation_m: f64,
    /// The rotation angle of `E`, radians in `[0, π]`.
    pub rotation_rad: f64,
}

/// The relative errors of `pairs` (indices into `est` and `gt`, which pair
/// by index). Invariant to a rigid transform of either trajectory.
pub fn relative_errors(est: &[Se3], gt: &[Se3], pairs: &[(usize, usize)]) -> Vec<RelativeError> {
    pairs
        .iter()
        .map(|&(i, j)| {
            let rel_gt = gt[i].inverse() * gt[j];
            let rel_est = est[i].inverse() * est[j];
            let e = rel_gt.inverse() * rel_est;
            RelativeError {
                i,
                j,
                translation_m: e.translation.norm(),
                rotation_rad: e.rotation.angle(),
            }
        })
        .collect()
}

/// The RPE over segments of `delta_m` of ground-truth path, per metre of
/// the nominal segment length `delta_m` (as KITTI and `evo_rpe --delta
/// D --delta_unit m` divided by D).
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Rpe {
    /// The segment length, metres of ground-truth path.
    pub delta_m: f64,
    /// Which pairs were compared.
    pub pairs: RpePairs,
    /// How many pairs (0 when the path is shorter than `delta_m`).
    pub count: usize,
    /// `100 · |translation(E)| / delta_m` over the pairs, % (`None`
    /// without pairs).
    pub translation_percent: Option<ErrorStats>,
    /// `angle(E) / delta_m` over the pairs, degrees per metre (`None`
    /// without pairs).
    pub rotation_deg_per_m: Option<ErrorStats>,
}

/// The RPE of `est` against `gt` (pairs by index) over segments of
/// `delta_m` metres of ground-truth path (`delta_m > 0`, checked by
/// [`evaluate`](super::evaluate)).
pub fn rpe(est: &[Se3], gt: &[Se3], delta_m: f64, mode: RpePairs) -> Rpe {
    let positions: Vec<_> = gt.iter().map(|p| p.translation).collect();
    let pairs = segment_pairs(&positions, delta_m, mode);
    let errors = relative_errors(est, gt, &pairs);
    let t: Vec<f64> = errors
        .iter()
        .map(|e| 100.0 * e.translation_m / delta_m)
        .collect();
    let r: Vec<f64> = errors
        .iter()
        .map(|e| e.rotation_rad.to_degrees() / delta_m)
        .collect();
    Rpe {
        delta_m,
        pairs: mode,
        count: errors.len(),
        translation_percent: ErrorStats::of(&t),
        rotation_deg_per_m: ErrorStats::of(&r),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use omnislam_core::math::Vector3;

    fn line(n: usize, step: f64) -> Vec<Vector3<f64>> {
        (0..n)
            .map(|i| Vector3::new(i as f64 * step, 0.0, 0.0))
            .collect()
    }

    #[test]
    fn pairs_end_where_the_path_first_reaches_delta() {
        // 1 m steps: j = i + 10.
        let p = line(25, 1.0);
        let every = segment_pairs(&p, 10.0, RpePairs::Every);
        assert_eq!(every, (0..15).map(|i| (i, i + 10)).collect::<Vec<_>>());
        let chained = segment_pairs(&p, 10.0, RpePairs::Chained);
        assert_eq!(chained, vec![(0, 10), (10, 20)]);
        // 0.75 m steps: 10 m is first reached after 14 steps (10.5 m).
        let p = line(30, 0.75);
        assert_eq!(segment_pairs(&p, 10.0, RpePairs::Every)[0], (0, 14));
        // A path shorter than delta: no pair.
        assert!(segment_pairs(&line(5, 1.0), 10.0, RpePairs::Every).is_empty());
        assert!(segment_pairs(&line(5, 1.0), 10.0, RpePairs::Chained).is_empty());
        // Standing still for a while does not end a segment.
        let mut p = line(12, 1.0);
        p.insert(3, p[3]);
        assert_eq!(segment_pairs(&p, 10.0, RpePairs::Every)[0], (0, 11));
    }
}
