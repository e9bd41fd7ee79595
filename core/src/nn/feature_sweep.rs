//! The networks' spherical sweep: a camera's unary features sampled on one
//! sweep sphere through the sweep's lookup table.
//!
//! The table is the classical path's ([`crate::sweep::lookup`]): image
//! pixels `(col, row)` of the camera, NaN where it does not see the ray.
//! The features sit at half the image size, feature pixel `i` centred on
//! image pixel `2i` (the stride-2 5×5 conv with padding 2), so an image
//! pixel `u` is feature pixel `u/2`; it is clamped into the feature map
//! (the image's last half pixel lies beyond the last feature centre) and
//! sampled bilinearly by the classical sampler
//! ([`crate::sweep::warp::sample_bilinear`]). An unseen entry samples 0.
//!
//! This is PyTorch's `grid_sample(…, mode="bilinear",
//! padding_mode="border", align_corners=False)` at the normalised
//! coordinate `(2·u/2 + 1)/W_f − 1`, times the seen mask
//! (`training/omnimvs/model.py`).

use super::error::{check_len, NnError};
use super::shape::Shape2d;
use crate::sweep::warp::sample_bilinear;

/// Samples every channel of `features` (`C × H_f × W_f`) at the `H·W`
/// entries of one sphere's lookup table `table` (`2·H·W` floats, `(col,
/// row)` image pixels) into `out` (`C × H × W`, channel-major).
pub fn sweep_sphere(
    features: &[f32],
    shape: Shape2d,
    table: &[f32],
    out: &mut [f32],
) -> Result<(), NnError> {
    shape.check()?;
    check_len("features", features.len(), shape.len())?;
    let rays = table.len() / 2;
    check_len("sphere table", table.len(), 2 * rays)?;
    check_len("swept sphere", out.len(), shape.channels * rays)?;
    let (w, h) = (shape.width, shape.height);
    let (umax, vmax) = ((w - 1) as f32, (h - 1) as f32);
    for (c, plane) in out.chunks_exact_mut(rays.max(1)).enumerate() {
        let f = &features[c * shape.plane()..(c + 1) * shape.plane()];
        for (o, px) in plane.iter_mut().zip(table.chunks_exact(2)) {
            let (u, v) = (px[0], px[1]);
            *o = if u.is_nan() || v.is_nan() {
                0.0
            } else {
                // In range after the clamp: NaN only from NaN features.
                let (uf, vf) = ((u * 0.5).clamp(0.0, umax), (v * 0.5).clamp(0.0, vmax));
                sample_bilinear(f, w, h, uf, vf)
            };
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn samples_at_half_the_pixel_clamped_and_zero_where_unseen() {
        // 2 channels of a 3×2 map: value = 10·row + col (+100 for channel 1).
        let f = [
            0.0, 1.0, 2.0, 10.0, 11.0, 12.0, 100.0, 101.0, 102.0, 110.0, 111.0, 112.0,
        ];
        let s = Shape2d::new(2, 2, 3);
        // Image pixels (col, row): (2, 0) → feature (1, 0); (1, 1) → (0.5, 0.5);
        // (5, 3) → (2.5, 1.5) clamped to (2, 1); NaN → 0; (−1, 0) clamped to (0, 0).
        let t = [2.0, 0.0, 1.0, 1.0, 5.0, 3.0, f32::NAN, 1.0, -1.0, 0.0];
        let mut out = [9f32; 10];
        sweep_sphere(&f, s, &t, &mut out).unwrap();
        let want = [1.0, 5.5, 12.0, 0.0, 0.0];
        for i in 0..5 {
            assert!((out[i] - want[i]).abs() < 1e-6, "{i}: {}", out[i]);
            let w1 = if want[i] == 0.0 && i == 3 {
                0.0
            } else {
                want[i] + 100.0
            };
            assert!((out[5 + i] - w1).abs() < 1e-5, "channel 1, {i}");
        }
        assert!(sweep_sphere(&f, s, &t, &mut out[..8]).is_err());
    }
}
