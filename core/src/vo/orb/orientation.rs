//! Intensity-centroid orientation (Rosin; ORB): the angle of the vector
//! from a feature to the centroid of the intensities of the disc around it,
//! which turns with the image, so descriptors sampled along it are
//! rotation-invariant.

use crate::image::ImageView;

/// Radius of the disc (pixels): half of ORB's 31-pixel patch.
pub const HALF_PATCH: usize = 15;

/// Integer square root (floor), usable in constants.
const fn isqrt(n: usize) -> usize {
    let mut r = 0;
    while (r + 1) * (r + 1) <= n {
        r += 1;
    }
    r
}

/// `UMAX[v]`: the largest `|u|` with `u² + v² ≤ 15²`, so the disc is the
/// pixels `|u| ≤ UMAX[|v|]`, `|v| ≤ 15` (symmetric under the 8 symmetries
/// of the grid).
pub const UMAX: [usize; HALF_PATCH + 1] = {
    let mut t = [0usize; HALF_PATCH + 1];
    let mut v = 0;
    while v <= HALF_PATCH {
        t[v] = isqrt(HALF_PATCH * HALF_PATCH - v * v);
        v += 1;
    }
    t
};

/// Orientation (radians, in `(−π, π]`, measured from +x towards +y, i.e.
/// clockwise on screen with rows going down) of the feature at pixel
/// `(col, row)`: `atan2(m01, m10)` of the first moments of the disc of
/// radius [`HALF_PATCH`]. `None` when the disc does not fit in the image; 0
/// on a flat disc.
pub fn intensity_centroid_angle(img: &ImageView<'_>, col: usize, row: usize) -> Option<f32> {
    let r = HALF_PATCH;
    if col < r || row < r || col + r >= img.width() || row + r >= img.height() {
        return None;
    }
    let stride = img.stride();
    let data = img.data();
    let centre = row * stride + col;
    let mut m10 = 0i32;
    let mut m01 = 0i32;
    // Row v = 0.
    for u in -(r as isize)..=(r as isize) {
        let x = i32::from(*data.get((centre as isize + u) as usize)?);
        m10 += u as i32 * x;
    }
    // Rows ±v together.
    for (v, &umax) in UMAX.iter().enumerate().skip(1) {
        let d = umax as isize;
        let above = centre - v * stride;
        let below = centre + v * stride;
        let mut v_sum = 0i32;
        for u in -d..=d {
            let a = i32::from(*data.get((above as isize + u) as usize)?);
            let b = i32::from(*data.get((below as isize + u) as usize)?);
            v_sum += b - a;
            m10 += u as i32 * (a + b);
        }
        m01 += v as i32 * v_sum;
    }
    Some(libm::atan2f(m01 as f32, m10 as f32))
}

#[cfg(test)]
#[allow(clippy::needless_range_loop)]
mod tests {
    use super::*;
    use core::f32::consts::PI;

    /// A 64 × 64 image of a lopsided blob pattern rotated by `theta` about
    /// (32, 32): intensity `f(R(−θ)·(p − c))` for a fixed asymmetric `f`.
    fn rotated_pattern(theta: f32, data: &mut [u8; 64 * 64]) {
        let (s, c) = (libm::sinf(theta), libm::cosf(theta));
        for r in 0..64 {
            for col in 0..64 {
                let (x, y) = (col as f32 - 32.0, r as f32 - 32.0);
                // Back into the pattern's frame.
                let (u, v) = (c * x + s * y, -s * x + c * y);
                let blob = |bx: f32, by: f32, sig: f32, a: f32| {
                    a * libm::expf(-((u - bx) * (u - bx) + (v - by) * (v - by)) / (2.0 * sig * sig))
                };
                let val = 40.0 + blob(7.0, 2.0, 4.0, 180.0) + blob(-4.0, 6.0, 3.0, 60.0);
                data[r * 64 + col] = val.clamp(0.0, 255.0) as u8;
            }
        }
    }

    fn wrap(a: f32) -> f32 {
        let mut a = a;
        while a > PI {
            a -= 2.0 * PI;
        }
        while a <= -PI {
            a += 2.0 * PI;
        }
        a
    }

    #[test]
    fn orientation_turns_with_the_patch() {
        let mut data = [0u8; 64 * 64];
        rotated_pattern(0.0, &mut data);
        let a0 =
            intensity_centroid_angle(&ImageView::packed(&data, 64, 64).unwrap(), 32, 32).unwrap();
        for deg in [30.0f32, 90.0, 135.0, -60.0, 180.0] {
            let theta = deg * PI / 180.0;
            rotated_pattern(theta, &mut data);
            let img = ImageView::packed(&data, 64, 64).unwrap();
            let a = intensity_centroid_angle(&img, 32, 32).unwrap();
            let err = wrap(a - a0 - theta).abs();
            assert!(err < 0.03, "rotation {deg}°: angle moved by {} rad", a - a0);
        }
    }

    #[test]
    fn disc_is_symmetric_and_bounded() {
        assert_eq!(UMAX[0], 15);
        assert_eq!(UMAX[15], 0);
        for v in 0..=HALF_PATCH {
            for u in 0..=UMAX[v] {
                assert!(UMAX[u] >= v, "({u}, {v}) in but ({v}, {u}) out");
            }
        }
        let data = [9u8; 64 * 64];
        let img = ImageView::packed(&data, 64, 64).unwrap();
        assert_eq!(intensity_centroid_angle(&img, 32, 32), Some(0.0));
        assert_eq!(intensity_centroid_angle(&img, 14, 32), None);
        assert_eq!(intensity_centroid_angle(&img, 32, 49), None);
        assert!(intensity_centroid_angle(&img, 15, 48).is_some());
    }
}
