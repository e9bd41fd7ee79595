//! Rotated BRIEF (ORB's "steered BRIEF"): 256 intensity comparisons of
//! point pairs of [`PATTERN`], turned by the feature's orientation, on the
//! smoothed image.

use super::brief_pattern::{PATTERN, PATTERN_RADIUS};
use super::descriptor::Descriptor;
use crate::image::ImageView;

/// Pixels of (smoothed) image the descriptor needs around the feature: the
/// pattern's disc, whatever the angle, and one more for the bilinear
/// sampling.
pub const BRIEF_MARGIN: usize = PATTERN_RADIUS as usize + 1;

/// The descriptor of the feature at pixel `(col, row)` of the smoothed
/// image `smooth`, with orientation `angle` (radians, as
/// [`super::intensity_centroid_angle`]): bit `i` is set when
/// `I(R·p1) < I(R·p2)` for pair `i`, `R` the rotation by `angle`, `I`
/// sampled bilinearly (OpenCV and ORB-SLAM round the points to the nearest
/// pixel instead; bilinear matched 1 point more of the features in the 30°
/// rotation test, `docs/vo-orb.md`). `None` when the disc of radius
/// [`BRIEF_MARGIN`] does not fit in the image.
pub fn steered_brief(
    smooth: &ImageView<'_>,
    col: usize,
    row: usize,
    angle: f32,
) -> Option<Descriptor> {
    let m = BRIEF_MARGIN;
    if col < m || row < m || col + m >= smooth.width() || row + m >= smooth.height() {
        return None;
    }
    // Rotation in Q16 fixed point: the rotated point's integer part and
    // 8-bit bilinear weights come from shifts, with no float per sample.
    let q = |v: f32| libm::roundf(v * 65536.0) as i32;
    let (s, c) = (q(libm::sinf(angle)), q(libm::cosf(angle)));
    let stride = smooth.stride() as isize;
    let data = smooth.data();
    let centre = (row * smooth.stride() + col) as isize;
    // Bilinear sample (weights ×256, value ×256) at the rotated point: bits
    // then change smoothly with the angle instead of jumping with the
    // rounding of each point.
    let at = |x: i8, y: i8| -> u32 {
        let (x, y) = (i32::from(x), i32::from(y));
        let fx = x * c - y * s;
        let fy = x * s + y * c;
        // Arithmetic shifts floor, also for negative coordinates.
        let (ix, iy) = ((fx >> 16) as isize, (fy >> 16) as isize);
        let wx = ((fx >> 8) & 0xff) as u32;
        let wy = ((fy >> 8) & 0xff) as u32;
        let i = (centre + iy * stride + ix) as usize;
        let p = |k: usize| u32::from(data.get(k).copied().unwrap_or(0));
        let st = stride as usize;
        let top = p(i) * (256 - wx) + p(i + 1) * wx;
        let bot = p(i + st) * (256 - wx) + p(i + st + 1) * wx;
        (top * (256 - wy) + bot * wy) >> 8
    };
    let mut d = Descriptor::default();
    for (i, p) in PATTERN.iter().enumerate() {
        if at(p[0], p[1]) < at(p[2], p[3]) {
            d.set_bit(i);
        }
    }
    Some(d)
}

#[cfg(test)]
mod tests {
    use super::*;
    use core::f32::consts::PI;

    fn noise_image(data: &mut [u8]) {
        let mut s = 12345u32;
        for v in data.iter_mut() {
            s = s.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
            *v = (s >> 24) as u8;
        }
    }

    #[test]
    fn quarter_turn_of_the_image_with_the_angle_gives_the_same_bits() {
        // Turning the image by 90° (x, y) → (−y, x) about (32, 32) and the
        // angle by π/2 samples the same pixels: identical descriptors.
        let mut a = [0u8; 65 * 65];
        noise_image(&mut a);
        let mut b = [0u8; 65 * 65];
        for y in 0..65usize {
            for x in 0..65usize {
                let (u, v) = (x as isize - 32, y as isize - 32);
                // b(R·p) = a(p) with R·(u, v) = (−v, u).
                let (bx, by) = ((32 - v) as usize, (32 + u) as usize);
                b[by * 65 + bx] = a[y * 65 + x];
            }
        }
        let ia = ImageView::packed(&a, 65, 65).unwrap();
        let ib = ImageView::packed(&b, 65, 65).unwrap();
        let da = steered_brief(&ia, 32, 32, 0.3).unwrap();
        let db = steered_brief(&ib, 32, 32, 0.3 + PI / 2.0).unwrap();
        assert!(da.hamming(&db) <= 8, "{}", da.hamming(&db));
        // A different place gives an unrelated descriptor (~128 bits).
        let dc = steered_brief(&ia, 20, 40, 0.3).unwrap();
        assert!(da.hamming(&dc) > 80);
    }

    #[test]
    fn needs_the_disc_inside_the_image() {
        let a = [0u8; 40 * 40];
        let img = ImageView::packed(&a, 40, 40).unwrap();
        assert!(steered_brief(&img, 15, 20, 0.0).is_none());
        assert!(steered_brief(&img, 20, 24, 0.0).is_none());
        assert!(steered_brief(&img, 16, 23, 1.0).is_some());
    }
}
