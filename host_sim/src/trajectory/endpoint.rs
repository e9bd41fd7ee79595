//! The start-to-end error: how far the estimate's end is from where it
//! should be.

use omnislam_core::math::Se3;

/// The end-point errors of a trajectory.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct StartToEnd {
    /// `|(a_n − a_0) − (q_n − q_0)|`, metres: the aligned estimate's
    /// displacement from its first to its last matched pose against the
    /// ground truth's (for a loop that the ground truth closes, the gap the
    /// estimate leaves).
    pub aligned_m: f64,
    /// The end-point drift without fitting: the estimate placed on the
    /// ground truth's first pose (evo's `--align_origin`), `|translation of
    /// Q_n⁻¹ Q_0 P_0⁻¹ P_n|`, metres.
    pub origin_aligned_m: f64,
    /// `origin_aligned_m` as % of the ground-truth path length (`None` for
    /// a path of length 0).
    pub origin_aligned_percent: Option<f64>,
    /// The rotation angle of `Q_n⁻¹ Q_0 P_0⁻¹ P_n`, degrees.
    pub origin_aligned_rotation_deg: f64,
    /// `|p_n − q_n|` in the files' own coordinates (no alignment of any
    /// kind), metres.
    pub raw_m: f64,
}

/// The end-point errors of `est` against `gt` (matched poses, pairs by
/// index, at least one); `aligned_est` is `est` after the alignment
/// ([`Alignment::apply_pose`](super::Alignment::apply_pose)), whose scale
/// also enters the origin-aligned drift.
pub fn start_to_end(
    est: &[Se3],
    aligned_est: &[Se3],
    gt: &[Se3],
    gt_path_length_m: f64,
) -> Option<StartToEnd> {
    let n = est.len().min(aligned_est.len()).min(gt.len());
    if n == 0 {
        return None;
    }
    let (a0, an) = (&aligned_est[0], &aligned_est[n - 1]);
    let (q0, qn) = (&gt[0], &gt[n - 1]);
    let aligned_m = ((an.translation - a0.translation) - (qn.translation - q0.translation)).norm();
    // Invariant to the rigid part of the alignment, so `aligned_est` gives
    // the unaligned figure with the scale applied.
    let e = qn.inverse() * *q0 * a0.inverse() * *an;
    let origin_aligned_m = e.translation.norm();
    Some(StartToEnd {
        aligned_m,
        origin_aligned_m,
        origin_aligned_percent: (gt_path_length_m > 0.0)
            .then(|| 100.0 * origin_aligned_m / gt_path_length_m),
        origin_aligned_rotation_deg: e.rotation.angle().to_degrees(),
        raw_m: (est[n - 1].translation - qn.translation).norm(),
    })
}
