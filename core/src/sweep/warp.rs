//! Warping a camera's normalised image onto the sweep spheres.
//!
//! `warped[i] = bilinear(image, lut[2i], lut[2i+1])` for every entry `i` of a
//! lookup table (see [`super::lookup`]); an invalid entry (NaN pixel) warps
//! to NaN. Bilinear sampling with pixel centres on integers; the four
//! neighbours are clamped into the image (the tables only hold pixels with
//! `−0.5 ≤ col < W − 0.5`, `−0.5 ≤ row < H − 0.5`).

use super::volume::{check_len, SweepError};

/// Bilinear sample of the `width × height` row-major `image` at `(u, v)`
/// (col, row); NaN unless `−0.5 ≤ u < W − 0.5` and `−0.5 ≤ v < H − 0.5`.
#[inline]
pub fn sample_bilinear(image: &[f32], width: usize, height: usize, u: f32, v: f32) -> f32 {
    let (wf, hf) = (width as f32, height as f32);
    if !(u >= -0.5 && v >= -0.5 && u < wf - 0.5 && v < hf - 0.5) {
        return f32::NAN;
    }
    // floor(u), exactly, for −0.5 ≤ u < W: truncate, one down below zero
    // (what `floorf` gives, without its call; −0.0 floors to +0.0).
    let (tu, tv) = (u as i32, v as i32);
    let xi = tu - i32::from(tu as f32 > u);
    let yi = tv - i32::from(tv as f32 > v);
    let (au, av) = (u - xi as f32, v - yi as f32);
    // Neighbours clamped into the image (`xi ≥ −1`, `xi ≤ W − 1`).
    let x0 = xi.max(0) as usize;
    let y0 = yi.max(0) as usize;
    let x1 = ((xi + 1) as usize).min(width - 1);
    let y1 = ((yi + 1) as usize).min(height - 1);
    let (r0, r1) = (y0 * width, y1 * width);
    let p00 = image[r0 + x0];
    let p01 = image[r0 + x1];
    let p10 = image[r1 + x0];
    let p11 = image[r1 + x1];
    let top = p00 + (p01 - p00) * au;
    let bottom = p10 + (p11 - p10) * au;
    top + (bottom - top) * av
}

/// Warps one camera's normalised `width × height` image through the lookup
/// table `lut` (`2·out.len()` floats) into `out`.
pub fn warp(
    image: &[f32],
    width: usize,
    height: usize,
    lut: &[f32],
    out: &mut [f32],
) -> Result<(), SweepError> {
    if width == 0 || height == 0 {
        return Err(SweepError::BadDims);
    }
    check_len("image", image.len(), width * height)?;
    check_len("lookup table", lut.len(), 2 * out.len())?;
    for (o, p) in out.iter_mut().zip(lut.chunks_exact(2)) {
        *o = sample_bilinear(image, width, height, p[0], p[1]);
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bilinear_and_invalid() {
        // 3×2 image: value = 10·row + col.
        let img = [0.0, 1.0, 2.0, 10.0, 11.0, 12.0];
        let lut = [
            0.5,
            0.5,
            2.0,
            1.0,
            -0.5,
            0.0,
            f32::NAN,
            f32::NAN,
            2.5,
            0.0,
            1.25,
            1.4,
        ];
        let mut out = [0f32; 6];
        warp(&img, 3, 2, &lut, &mut out).unwrap();
        assert!((out[0] - 5.5).abs() < 1e-6);
        assert!((out[1] - 12.0).abs() < 1e-6);
        assert!((out[2] - 0.0).abs() < 1e-6); // clamped neighbour
        assert!(out[3].is_nan());
        assert!(out[4].is_nan()); // col 2.5 is outside
        assert!((out[5] - 11.25).abs() < 1e-5); // row clamped at 1
        assert!(warp(&img, 3, 2, &lut[..10], &mut out).is_err());
    }
}
