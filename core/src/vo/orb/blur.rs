//! The Gaussian smoothing ORB samples its binary tests on (7 × 7,
//! σ = 2 px, as OpenCV's ORB): BRIEF compares single pixels, which noise
//! would flip without it.

use crate::image::ImageView;

/// Half the kernel side (pixels).
pub const BLUR_RADIUS: usize = 3;

/// The separable kernel, `exp(−x²/(2σ²))` for `x = −3 … 3`, σ = 2,
/// normalised to 4096 (Q12; the sum is exactly 4096).
pub const KERNEL_Q12: [u32; 2 * BLUR_RADIUS + 1] = [287, 537, 781, 886, 781, 537, 287];

/// Smooths `src` into `dst` (packed, `width · height` bytes), using `tmp`
/// (at least as many bytes) for the horizontal pass; borders are clamped.
/// Returns `false` (writing nothing) when a buffer is too short.
pub fn gaussian_blur_7x7(src: &ImageView<'_>, tmp: &mut [u8], dst: &mut [u8]) -> bool {
    let (w, h) = (src.width(), src.height());
    let n = w * h;
    if tmp.len() < n || dst.len() < n {
        return false;
    }
    let k = KERNEL_Q12;
    let round = |v: u32| ((v + 2048) >> 12) as u8;
    // Horizontal pass into tmp.
    for (r, out) in tmp.chunks_exact_mut(w).take(h).enumerate() {
        let Some(row) = src.row(r) else {
            return false;
        };
        let px = |c: isize| u32::from(row[c.clamp(0, w as isize - 1) as usize]);
        for (c, o) in out.iter_mut().enumerate() {
            if c >= BLUR_RADIUS && c + BLUR_RADIUS < w {
                let s = &row[c - BLUR_RADIUS..=c + BLUR_RADIUS];
                let mut acc = 0u32;
                for (&v, &kk) in s.iter().zip(k.iter()) {
                    acc += u32::from(v) * kk;
                }
                *o = round(acc);
            } else {
                let mut acc = 0u32;
                for (j, &kk) in k.iter().enumerate() {
                    acc += px(c as isize + j as isize - BLUR_RADIUS as isize) * kk;
                }
                *o = round(acc);
            }
        }
    }
    // Vertical pass into dst: seven clamped source rows per output row.
    let tmp = &tmp[..n];
    for (r, out) in dst.chunks_exact_mut(w).take(h).enumerate() {
        let rows: [&[u8]; 7] = core::array::from_fn(|j| {
            let rr = (r as isize + j as isize - BLUR_RADIUS as isize).clamp(0, h as isize - 1);
            let start = rr as usize * w;
            &tmp[start..start + w]
        });
        for (c, o) in out.iter_mut().enumerate() {
            let mut acc = 0u32;
            for (row, &kk) in rows.iter().zip(k.iter()) {
                acc += u32::from(row[c]) * kk;
            }
            *o = round(acc);
        }
    }
    true
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kernel_is_a_normalised_gaussian_of_sigma_two() {
        assert_eq!(KERNEL_Q12.iter().sum::<u32>(), 4096);
        let g: [f64; 4] = core::array::from_fn(|x| libm::exp(-((x * x) as f64) / 8.0));
        let total = g[0] + 2.0 * (g[1] + g[2] + g[3]);
        for x in 0..4 {
            let want = g[x] / total * 4096.0;
            assert!((f64::from(KERNEL_Q12[3 + x]) - want).abs() < 1.0);
            assert_eq!(KERNEL_Q12[3 + x], KERNEL_Q12[3 - x]);
        }
    }

    #[test]
    fn blur_keeps_flat_images_and_spreads_an_impulse() {
        let flat = [77u8; 20 * 10];
        let img = ImageView::packed(&flat, 20, 10).unwrap();
        let mut tmp = [0u8; 200];
        let mut out = [0u8; 200];
        assert!(gaussian_blur_7x7(&img, &mut tmp, &mut out));
        assert!(out.iter().all(|&v| v == 77));
        let mut imp = [0u8; 20 * 10];
        imp[5 * 20 + 10] = 255;
        let img = ImageView::packed(&imp, 20, 10).unwrap();
        assert!(gaussian_blur_7x7(&img, &mut tmp, &mut out));
        // Centre 255·(884/4096)² ≈ 11.9; symmetric; zero beyond 3 px.
        assert_eq!(out[5 * 20 + 10], 12);
        assert_eq!(out[5 * 20 + 9], out[5 * 20 + 11]);
        assert_eq!(out[4 * 20 + 10], out[6 * 20 + 10]);
        assert_eq!(out[5 * 20 + 14], 0);
        let mut short = [0u8; 199];
        assert!(!gaussian_blur_7x7(&img, &mut tmp, &mut short));
    }
}
