//! The linear drop-off weight behind the surface.

/// Weight of an update with signed distance `d` (metres, positive in front
/// of the surface) for a ray of weight `rho`, voxel size `v` and truncation
/// `δ` (the paper's, after Voxblox):
///
/// * `rho` for `d > −v` (in front of the surface and just behind it),
/// * `rho · (δ + d)/(δ − v)` for `−δ < d ≤ −v` (linear to 0 at `−δ`),
/// * 0 for `d ≤ −δ`.
///
/// When `δ ≤ v` there is no ramp: `rho` for `d > −δ`, else 0.
#[inline]
pub fn dropoff_weight(d: f32, rho: f32, voxel_size: f32, truncation: f32) -> f32 {
    if d > -voxel_size && d > -truncation {
        rho
    } else if d > -truncation {
        rho * (truncation + d) / (truncation - voxel_size)
    } else {
        0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dropoff_shape() {
        let (v, t) = (0.1, 0.3);
        assert_eq!(dropoff_weight(1.0, 2.0, v, t), 2.0);
        assert_eq!(dropoff_weight(-0.05, 2.0, v, t), 2.0);
        assert!((dropoff_weight(-0.2, 2.0, v, t) - 1.0).abs() < 1e-6);
        assert!((dropoff_weight(-0.1, 2.0, v, t) - 2.0).abs() < 1e-6);
        assert_eq!(dropoff_weight(-0.3, 2.0, v, t), 0.0);
        assert_eq!(dropoff_weight(-1.0, 2.0, v, t), 0.0);
        // No ramp when δ ≤ v.
        assert_eq!(dropoff_weight(-0.05, 1.0, 0.1, 0.08), 1.0);
        assert_eq!(dropoff_weight(-0.09, 1.0, 0.1, 0.08), 0.0);
    }
}
