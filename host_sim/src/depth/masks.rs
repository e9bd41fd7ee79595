//! The datasets' invalid masks (OmniMVS `invalid_mask`: non-zero where a
//! camera sees the rig body or another camera) applied to a sweep: the
//! pixels they cover leave the normalisation statistics and no lookup
//! entry samples them.

use super::{DepthError, CAMERAS};
use crate::dataset::GreyImage;
use rayon::prelude::*;

/// Removes from each camera's field-of-view mask (`(width, height, mask)`,
/// non-zero = seen) the pixels its invalid mask marks (non-zero =
/// invalid). `invalid` holds one entry per camera (`None`: no mask), or is
/// empty. Returns whether any pixel was removed; an invalid mask of another
/// size than its camera's images is an error.
pub fn remove_invalid(
    fov: &mut [(usize, usize, Vec<u8>)],
    invalid: &[Option<GreyImage>],
) -> Result<bool, DepthError> {
    if !invalid.is_empty() && invalid.len() != CAMERAS {
        return Err(DepthError::MaskCount {
            got: invalid.len(),
            want: CAMERAS,
        });
    }
    let mut any = false;
    for (k, ((w, h, seen), mask)) in fov.iter_mut().zip(invalid).enumerate() {
        let Some(mask) = mask else { continue };
        if (mask.width, mask.height) != (*w, *h) {
            return Err(DepthError::MaskSize {
                camera: k,
                got_w: mask.width,
                got_h: mask.height,
                want_w: *w,
                want_h: *h,
            });
        }
        for (s, &m) in seen.iter_mut().zip(&mask.data) {
            if m != 0 && *s != 0 {
                *s = 0;
                any = true;
            }
        }
    }
    Ok(any)
}

/// Marks unseen (NaN) every lookup entry (`N × H × W × 2` pixels per
/// camera, NaN = unseen) whose bilinear footprint — the four pixels
/// `core::sweep::warp::sample_bilinear` reads, clamped into the image —
/// holds a pixel outside its camera's `mask` (`(width, height, mask)`,
/// non-zero = seen): such a sample would mix in the masked region.
pub fn mask_lookup_tables(luts: &mut [Vec<f32>], masks: &[(usize, usize, Vec<u8>)]) {
    for (lut, (w, h, mask)) in luts.iter_mut().zip(masks) {
        let (w, h) = (*w, *h);
        if w == 0 || h == 0 {
            continue;
        }
        let seen = |x: i32, y: i32| {
            let x = x.clamp(0, w as i32 - 1) as usize;
            let y = y.clamp(0, h as i32 - 1) as usize;
            mask[y * w + x] != 0
        };
        lut.par_chunks_mut(2 * 4096).for_each(|chunk| {
            for e in chunk.chunks_exact_mut(2) {
                let (u, v) = (e[0], e[1]);
                if u.is_nan() || v.is_nan() {
                    continue;
                }
                let (x0, y0) = (u.floor() as i32, v.floor() as i32);
                let clear =
                    seen(x0, y0) && seen(x0 + 1, y0) && seen(x0, y0 + 1) && seen(x0 + 1, y0 + 1);
                if !clear {
                    e[0] = f32::NAN;
                    e[1] = f32::NAN;
                }
            }
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fov(w: usize, h: usize) -> Vec<(usize, usize, Vec<u8>)> {
        (0..CAMERAS).map(|_| (w, h, vec![1u8; w * h])).collect()
    }

    #[test]
    fn invalid_pixels_leave_the_mask_and_the_tables() {
        let (w, h) = (8, 4);
        let mut masks = fov(w, h);
        // Camera 1's left half is the rig body.
        let body = GreyImage {
            width: w,
            height: h,
            data: (0..w * h).map(|i| u8::from(i % w < 4) * 255).collect(),
        };
        let invalid = [None, Some(body), None, None];
        assert!(remove_invalid(&mut masks, &invalid).unwrap());
        assert!(masks[0].2.iter().all(|&m| m == 1));
        assert_eq!(masks[1].2[3], 0);
        assert_eq!(masks[1].2[4], 1);
        // Entries: well inside the body, straddling its edge (footprint
        // 3..4), just clear of it, unseen already.
        let entries = [1.0f32, 1.0, 3.5, 1.0, 4.0, 1.0, f32::NAN, f32::NAN];
        let mut luts: Vec<Vec<f32>> = (0..CAMERAS).map(|_| entries.to_vec()).collect();
        mask_lookup_tables(&mut luts, &masks);
        assert_eq!(luts[0][..6], entries[..6]);
        let l = &luts[1];
        assert!(l[0].is_nan() && l[1].is_nan());
        assert!(l[2].is_nan() && l[3].is_nan());
        assert_eq!(l[4..6], [4.0, 1.0]);
        assert!(l[6].is_nan());
        // No masks: nothing removed.
        let mut plain = fov(w, h);
        assert!(!remove_invalid(&mut plain, &[]).unwrap());
    }

    #[test]
    fn a_mask_of_another_size_or_count_is_an_error() {
        let mut masks = fov(8, 4);
        let small = GreyImage {
            width: 4,
            height: 4,
            data: vec![0; 16],
        };
        let e = remove_invalid(&mut masks, &[Some(small), None, None, None]).unwrap_err();
        assert!(e.to_string().contains("4x4"), "{e}");
        let e = remove_invalid(&mut masks, &[None]).unwrap_err();
        assert!(e.to_string().contains("1 invalid masks"), "{e}");
    }
}
