//! The local warp KLT should expect around a tracked landmark.
//!
//! Between two frame sets a patch around a near point grows or shrinks
//! (the rig drives towards or past it) and the hybrid projection stretches
//! it differently across the image; a translational KLT fit of such a patch
//! lands a pixel or more off the point (measured against the simulator's
//! truth: `docs/vo-klt-warp.md`). The landmark's position gives the point's
//! range, the predicted motion the next view, so the patch's local linear
//! map from the previous image to the next follows: the patch is taken to
//! lie on the plane through the landmark facing the previous camera (the
//! surface's own tilt is unknown here; the range, which sets the scale, is
//! what matters most), and the map is the derivative of "previous pixel →
//! point on that plane → next pixel", by central differences through the
//! exact hybrid projection.

use crate::math::Se3;
use crate::vo::hybrid::HybridProjection;
use nalgebra::{Vector2, Vector3};

/// Step of the central differences, pixels: a few pixels, the scale of the
/// KLT window, so the map is the patch's and not one pixel's.
const STEP: f64 = 2.0;

/// A warp whose entries all differ from the identity's by less than this
/// is not worth resampling a template for: over a 21-pixel window it moves
/// the outermost pixels by under a fifth of a pixel.
pub const NEGLIGIBLE_WARP: f32 = 0.02;

/// Whether `w` differs from the identity by less than [`NEGLIGIBLE_WARP`]
/// in every entry.
pub fn is_negligible(w: &[f32; 4]) -> bool {
    let id = [1.0, 0.0, 0.0, 1.0];
    w.iter()
        .zip(&id)
        .all(|(a, b)| (a - b).abs() < NEGLIGIBLE_WARP)
}

/// The row-major 2 × 2 map `[∂c'/∂c, ∂c'/∂r, ∂r'/∂c, ∂r'/∂r]` from offsets
/// around `pixel` (previous hybrid image, `[col, row]`) to offsets around
/// the point in the next image, for a point at `range` metres along the
/// unit `bearing` (previous camera frame; `range` is the distance to the
/// point's plane along the bearing) and the previous → next camera motion
/// `T_next_prev` (`p_next = T_next_prev · p_prev`). `None` where a
/// neighbour leaves the projection or the plane, or the range is not
/// positive.
pub fn predicted_warp(
    hybrid: &HybridProjection,
    pixel: [f32; 2],
    bearing: &Vector3<f64>,
    range: f64,
    T_next_prev: &Se3,
) -> Option<[f32; 4]> {
    if !(range > 0.0 && range.is_finite()) {
        return None;
    }
    let centre = Vector2::new(f64::from(pixel[0]), f64::from(pixel[1]));
    let next_pixel = |offset: Vector2<f64>| -> Option<Vector2<f64>> {
        let p = centre + offset;
        let b = hybrid.pixel_to_bearing(p.x, p.y)?;
        let cos = b.dot(bearing);
        // Neighbours a few pixels away are within a degree or two of the
        // bearing; anything far off means the projection folded.
        if !(cos > 0.5) {
            return None;
        }
        let point = b * (range / cos);
        hybrid.bearing_to_pixel(&T_next_prev.transform_point(&point))
    };
    let column = |axis: Vector2<f64>| -> Option<Vector2<f64>> {
        Some((next_pixel(axis * STEP)? - next_pixel(-axis * STEP)?) / (2.0 * STEP))
    };
    let dc = column(Vector2::x())?;
    let dr = column(Vector2::y())?;
    Some([dc.x as f32, dr.x as f32, dc.y as f32, dr.y as f32])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::So3;
    use crate::vo::hybrid::HybridParams;

    fn hybrid() -> HybridProjection {
        HybridProjection::new(HybridParams::default()).unwrap()
    }

    fn close(a: [f32; 4], b: [f32; 4], tol: f32) -> bool {
        a.iter().zip(&b).all(|(x, y)| (x - y).abs() <= tol)
    }

    #[test]
    fn no_motion_is_the_identity() {
        let h = hybrid();
        let b = h.pixel_to_bearing(500.0, 300.0).unwrap();
        let w = predicted_warp(&h, [500.0, 300.0], &b, 7.0, &Se3::identity()).unwrap();
        assert!(close(w, [1.0, 0.0, 0.0, 1.0], 1e-6), "{w:?}");
    }

    #[test]
    fn moving_halfway_to_a_point_on_the_axis_doubles_its_patch() {
        // At the image centre the hybrid image is a pinhole: a fronto-
        // parallel patch at 8 m seen from 4 m is twice the size.
        let h = hybrid();
        let c = h.params().principal;
        let pixel = [c[0] as f32, c[1] as f32];
        let b = h.pixel_to_bearing(c[0], c[1]).unwrap();
        let forward = Se3::new(So3::identity(), Vector3::new(0.0, 0.0, -4.0));
        let w = predicted_warp(&h, pixel, &b, 8.0, &forward).unwrap();
        assert!(close(w, [2.0, 0.0, 0.0, 2.0], 1e-3), "{w:?}");
        // Moving away halves it; a far point hardly changes.
        let back = Se3::new(So3::identity(), Vector3::new(0.0, 0.0, 8.0));
        let w = predicted_warp(&h, pixel, &b, 8.0, &back).unwrap();
        assert!(close(w, [0.5, 0.0, 0.0, 0.5], 1e-3), "{w:?}");
        let w = predicted_warp(&h, pixel, &b, 8000.0, &forward).unwrap();
        assert!(close(w, [1.0, 0.0, 0.0, 1.0], 1e-3), "{w:?}");
    }

    #[test]
    fn the_warp_maps_neighbours_where_the_geometry_puts_them() {
        // A point off-centre, a turning and sideways motion: a neighbour a
        // pixel away, placed on the plane and projected, lands where the
        // warp says to within the second-order term.
        let h = hybrid();
        let pixel = [650.0f32, 250.0];
        let b = h.pixel_to_bearing(650.0, 250.0).unwrap();
        let motion = Se3::new(
            So3::exp(&Vector3::new(0.02, -0.1, 0.01)),
            Vector3::new(0.5, 0.05, -0.8),
        );
        let range = 5.0;
        let w = predicted_warp(&h, pixel, &b, range, &motion).unwrap();
        let project = |col: f64, row: f64| {
            let nb = h.pixel_to_bearing(col, row).unwrap();
            let point = nb * (range / nb.dot(&b));
            h.bearing_to_pixel(&motion.transform_point(&point)).unwrap()
        };
        let centre = project(650.0, 250.0);
        for (dc, dr) in [(1.0, 0.0), (0.0, 1.0), (-0.7, 0.7)] {
            let moved = project(650.0 + dc, 250.0 + dr) - centre;
            let predicted = Vector2::new(
                f64::from(w[0]) * dc + f64::from(w[1]) * dr,
                f64::from(w[2]) * dc + f64::from(w[3]) * dr,
            );
            assert!((moved - predicted).norm() < 0.01, "{moved} vs {predicted}");
        }
    }

    #[test]
    fn bad_ranges_give_none() {
        let h = hybrid();
        let b = h.pixel_to_bearing(500.0, 300.0).unwrap();
        for r in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            assert_eq!(
                predicted_warp(&h, [500.0, 300.0], &b, r, &Se3::identity()),
                None
            );
        }
    }
}
