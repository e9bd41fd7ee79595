//! The absolute trajectory error (evo's APE, translation part).

use omnislam_core::math::Vector3;

/// The ATE of each matched pose: `|q_i − a_i|` (metres), `a_i` the aligned
/// estimate position, `q_i` the ground-truth one (pairs by index, over the
/// shorter of the two slices). This is the norm of the translation of
/// `Q_i⁻¹ A_i`, evo's APE with `--pose_relation trans_part`.
pub fn ate_errors(aligned_est: &[Vector3<f64>], gt: &[Vector3<f64>]) -> Vec<f64> {
    aligned_est
        .iter()
        .zip(gt)
        .map(|(a, q)| (q - a).norm())
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn distances_pair_by_index() {
        let a = [Vector3::new(0.0, 0.0, 0.0), Vector3::new(1.0, 1.0, 1.0)];
        let q = [Vector3::new(3.0, 4.0, 0.0), Vector3::new(1.0, 1.0, 1.0)];
        assert_eq!(ate_errors(&a, &q), vec![5.0, 0.0]);
    }
}
