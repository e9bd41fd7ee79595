//! The Gaussian smoothing ORB samples its binary tests on (7 × 7,
//! σ = 2 px, as OpenCV's ORB): BRIEF compares single pixels, which noise
//! would flip without it.

use crate::image::ImageView;

/// Half the kernel side (pixels).
pub const BLUR_RADIUS: usize = 3;

/// The separable kernel, `exp(−x²/(2σ²))` for `x = −3 … 3`, σ = 2,
/// normalised to 256 (Q8; the sum is exactly 256, so a pass of bytes fits
/// `u16` lanes).
pub const KERNEL_Q8: [u16; 2 * BLUR_RADIUS + 1] = [18, 34, 49, 54, 49, 34, 18];

/// Pixels a pass handles at once (16-bit lanes the compiler vectorises).
const LANES: usize = 16;

/// `Σ_k KERNEL_Q8[k] · taps[k][j]`, rounded back to a byte, for 16 lanes.
#[inline(always)]
fn convolve(taps: [&[u8]; 7], out: &mut [u8]) {
    let mut acc = [128u16; LANES];
    for (tap, &k) in taps.iter().zip(KERNEL_Q8.iter()) {
        for (a, &v) in acc.iter_mut().zip(tap.iter()) {
            *a += u16::from(v) * k;
        }
    }
    for (o, a) in out.iter_mut().zip(acc.iter()) {
        *o = (a >> 8) as u8;
    }
}

/// Smooths `src` into `dst` (packed, `width · height` bytes), using `tmp`
/// (at least as many bytes) for the horizontal pass; borders are clamped.
/// Returns `false` (writing nothing) when a buffer is too short.
pub fn gaussian_blur_7x7(src: &ImageView<'_>, tmp: &mut [u8], dst: &mut [u8]) -> bool {
    let (w, h) = (src.width(), src.height());
    let n = w * h;
    if tmp.len() < n || dst.len() < n {
        return false;
    }
    let k = KERNEL_Q8;
    let r = BLUR_RADIUS;
    // One output pixel from clamped taps (borders and row tails).
    let single = |at: &dyn Fn(isize) -> u8, i: isize| -> u8 {
        let mut acc = 128u32;
        for (j, &kk) in k.iter().enumerate() {
            acc += u32::from(at(i + j as isize - r as isize)) * u32::from(kk);
        }
        (acc >> 8) as u8
    };
    // Horizontal pass into tmp.
    for (row_i, out) in tmp.chunks_exact_mut(w).take(h).enumerate() {
        let Some(row) = src.row(row_i) else {
            return false;
        };
        let at = |c: isize| row[c.clamp(0, w as isize - 1) as usize];
        let mut c = 0;
        while c < w {
            if c >= r && c + LANES + r <= w {
                let taps: [&[u8]; 7] = core::array::from_fn(|j| &row[c + j - r..c + j - r + LANES]);
                convolve(taps, &mut out[c..c + LANES]);
                c += LANES;
            } else {
                out[c] = single(&at, c as isize);
                c += 1;
            }
        }
    }
    // Vertical pass into dst: seven clamped rows of tmp per output row.
    let tmp = &tmp[..n];
    for (row_i, out) in dst.chunks_exact_mut(w).take(h).enumerate() {
        let rows: [&[u8]; 7] = core::array::from_fn(|j| {
            let rr = (row_i as isize + j as isize - r as isize).clamp(0, h as isize - 1);
            let start = rr as usize * w;
            &tmp[start..start + w]
        });
        let mut c = 0;
        while c + LANES <= w {
            let taps: [&[u8]; 7] = core::array::from_fn(|j| &rows[j][c..c + LANES]);
            convolve(taps, &mut out[c..c + LANES]);
            c += LANES;
        }
        for (cc, o) in out.iter_mut().enumerate().skip(c) {
            let mut acc = 128u32;
            for (row, &kk) in rows.iter().zip(k.iter()) {
                acc += u32::from(row[cc]) * u32::from(kk);
            }
            *o = (acc >> 8) as u8;
        }
    }
    true
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kernel_is_a_normalised_gaussian_of_sigma_two() {
        assert_eq!(KERNEL_Q8.iter().sum::<u16>(), 256);
        let g: [f64; 4] = core::array::from_fn(|x| libm::exp(-((x * x) as f64) / 8.0));
        let total = g[0] + 2.0 * (g[1] + g[2] + g[3]);
        for x in 0..4 {
            let want = g[x] / total * 256.0;
            assert!((f64::from(KERNEL_Q8[3 + x]) - want).abs() < 1.5);
            assert_eq!(KERNEL_Q8[3 + x], KERNEL_Q8[3 - x]);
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
        // Centre 255·(54/256)² ≈ 11.3 (rounded per pass: 54, then 11);
        // symmetric; zero beyond 3 px.
        assert_eq!(out[5 * 20 + 10], 11);
        assert_eq!(out[5 * 20 + 9], out[5 * 20 + 11]);
        assert_eq!(out[4 * 20 + 10], out[6 * 20 + 10]);
        assert_eq!(out[5 * 20 + 14], 0);
        let mut short = [0u8; 199];
        assert!(!gaussian_blur_7x7(&img, &mut tmp, &mut short));
    }
}
