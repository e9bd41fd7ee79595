//! Path length along a sequence of positions.

use omnislam_core::math::Vector3;

/// The distance travelled from the first position to each one (metres):
/// `d[0] = 0`, `d[k] = d[k−1] + |p[k] − p[k−1]|` (evo's
/// `geometry.accumulated_distances`). Empty for no positions.
pub fn accumulated_distances(positions: &[Vector3<f64>]) -> Vec<f64> {
    let mut d = Vec::with_capacity(positions.len());
    let mut sum = 0.0;
    for (k, p) in positions.iter().enumerate() {
        if k > 0 {
            sum += (p - positions[k - 1]).norm();
        }
        d.push(sum);
    }
    d
}

/// The length of the polyline through `positions` (metres; evo's
/// `path_length`).
pub fn path_length(positions: &[Vector3<f64>]) -> f64 {
    accumulated_distances(positions)
        .last()
        .copied()
        .unwrap_or(0.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sums_the_segments() {
        let p = [
            Vector3::new(0.0, 0.0, 0.0),
            Vector3::new(3.0, 4.0, 0.0),
            Vector3::new(3.0, 4.0, 2.0),
        ];
        assert_eq!(accumulated_distances(&p), vec![0.0, 5.0, 7.0]);
        assert_eq!(path_length(&p), 7.0);
        assert_eq!(path_length(&[]), 0.0);
    }
}
