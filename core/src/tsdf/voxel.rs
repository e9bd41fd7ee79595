//! The TSDF voxel.

/// One voxel of the truncated signed distance field.
///
/// `distance` is the weighted running average of the signed distance (metres)
/// from the voxel centre to the nearest observed surface along the viewing
/// rays, clamped to `[−δ, δ]` (δ the truncation distance): positive in front
/// of the surface (free space, towards the sensor), negative behind it.
/// `weight` is the accumulated (capped) integration weight; 0 means never
/// observed. `observations` counts the ray updates with a non-zero weight
/// (saturating). `stamp` is the integrator's frame stamp of the last update
/// (used by the fast carving option; 0 = never).
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct Voxel {
    /// Signed distance, metres (valid only when `weight > 0`).
    pub distance: f32,
    /// Accumulated weight (dimensionless, ≥ 0).
    pub weight: f32,
    /// Number of ray updates that reached this voxel (saturating at `u16::MAX`).
    pub observations: u16,
    /// Frame stamp of the last update (wrapping, 0 = never updated).
    pub stamp: u16,
}

impl Voxel {
    /// An unobserved voxel.
    pub const EMPTY: Voxel = Voxel {
        distance: 0.0,
        weight: 0.0,
        observations: 0,
        stamp: 0,
    };

    /// `true` once the voxel has received any weight.
    #[inline]
    pub fn is_observed(&self) -> bool {
        self.weight > 0.0
    }

    /// Weighted running average update with signed distance `d` (metres,
    /// already clamped to the truncation band) and weight `w > 0`; the total
    /// weight is capped at `max_weight`.
    #[inline]
    pub fn update(&mut self, d: f32, w: f32, max_weight: f32, observations: u16, stamp: u16) {
        let total = self.weight + w;
        self.distance = (self.distance * self.weight + d * w) / total;
        self.weight = if total < max_weight {
            total
        } else {
            max_weight
        };
        self.observations = self.observations.saturating_add(observations);
        self.stamp = stamp;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn running_average_and_cap() {
        let mut v = Voxel::EMPTY;
        v.update(0.1, 1.0, 3.0, 1, 1);
        assert_eq!(v.distance, 0.1);
        v.update(-0.1, 1.0, 3.0, 1, 1);
        assert!(v.distance.abs() < 1e-7);
        assert_eq!(v.weight, 2.0);
        v.update(0.3, 2.0, 3.0, 1, 2);
        assert!((v.distance - 0.15).abs() < 1e-6);
        assert_eq!(v.weight, 3.0);
        assert_eq!(v.observations, 3);
        assert_eq!(v.stamp, 2);
    }
}
