//! The Harris corner response that ranks FAST corners, as ORB (Rublee et
//! al.) and ORB-SLAM rank them: Sobel-like gradients summed over a 7 × 7
//! block, `R = det(M) − k·trace(M)²` with `k = 0.04`.

use crate::image::ImageView;

/// Side of the block the structure tensor is summed over (pixels).
pub const HARRIS_BLOCK: usize = 7;

/// Pixels of image the response needs around the centre: half the block
/// plus one for the gradient.
pub const HARRIS_MARGIN: usize = HARRIS_BLOCK / 2 + 1;

/// Harris response at pixel `(col, row)` of `img`, normalised as OpenCV's
/// ORB normalises it (gradients divided by `4 · 7 · 255`), so values are
/// comparable across images; `None` when the block and its gradients do not
/// fit in the image ([`HARRIS_MARGIN`] pixels from each border).
///
/// With `k = 1/25` the response times 25 is the exact integer
/// `25·(ab − c²) − (a + b)²`, formed in `i64` and scaled once.
pub fn harris_response(img: &ImageView<'_>, col: usize, row: usize) -> Option<f32> {
    let m = HARRIS_MARGIN;
    if col < m || row < m || col + m >= img.width() || row + m >= img.height() {
        return None;
    }
    let stride = img.stride();
    let data = img.data();
    let r = HARRIS_BLOCK / 2;
    let (mut a, mut b, mut c) = (0i64, 0i64, 0i64);
    for y in row - r..=row + r {
        let up = data.get((y - 1) * stride..(y - 1) * stride + img.width())?;
        let mid = data.get(y * stride..y * stride + img.width())?;
        let down = data.get((y + 1) * stride..(y + 1) * stride + img.width())?;
        let (mut sa, mut sb, mut sc) = (0i32, 0i32, 0i32);
        for x in col - r..=col + r {
            let p = |s: &[u8], i: usize| i32::from(s[i]);
            let ix = (p(mid, x + 1) - p(mid, x - 1)) * 2
                + (p(up, x + 1) - p(up, x - 1))
                + (p(down, x + 1) - p(down, x - 1));
            let iy = (p(down, x) - p(up, x)) * 2
                + (p(down, x - 1) - p(up, x - 1))
                + (p(down, x + 1) - p(up, x + 1));
            sa += ix * ix;
            sb += iy * iy;
            sc += ix * iy;
        }
        a += i64::from(sa);
        b += i64::from(sb);
        c += i64::from(sc);
    }
    let r25 = 25 * (a * b - c * c) - (a + b) * (a + b);
    let scale = 1.0 / (4.0 * HARRIS_BLOCK as f64 * 255.0);
    let s2 = scale * scale;
    Some((r25 as f64 * s2 * s2 / 25.0) as f32)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn corner_beats_edge_beats_flat() {
        // A bright quadrant: corner at (32, 32), an edge along x = 32 below.
        let mut data = [0u8; 64 * 64];
        for r in 0..64 {
            for c in 0..64 {
                if c >= 32 && r >= 32 {
                    data[r * 64 + c] = 200;
                }
            }
        }
        let img = ImageView::packed(&data, 64, 64).unwrap();
        let corner = harris_response(&img, 32, 32).unwrap();
        let edge = harris_response(&img, 32, 50).unwrap();
        let flat = harris_response(&img, 10, 10).unwrap();
        assert!(corner > 0.0, "corner {corner}");
        assert!(edge < 0.0, "edge {edge}");
        assert_eq!(flat, 0.0);
        assert!(harris_response(&img, 3, 30).is_none());
        assert!(harris_response(&img, 30, 60).is_none());
        assert!(harris_response(&img, 4, 4).is_some());
    }
}
