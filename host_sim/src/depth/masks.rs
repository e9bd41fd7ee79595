//! The cameras' masks of a sweep (non-zero = seen): each camera's field of
//! view less the dataset's invalid mask (OmniMVS `invalid_mask`: non-zero
//! where a camera sees the rig body or another camera). Both backends use
//! them: the masked pixels leave the normalisation statistics, and no lookup
//! entry samples them ([`mask_lookup_tables`], with the footprint rule of
//! `core::sweep::lookup`).

use super::{DepthError, Frame, CAMERAS};
use crate::dataset::GreyImage;
use omnislam_core::camera::{CameraModel, Rig};
use omnislam_core::sweep::lookup;
use rayon::prelude::*;

/// One camera's mask: image width, height and pixels (row-major,
/// non-zero = seen).
pub type CameraMask = (usize, usize, Vec<u8>);

/// Field-of-view masks of the rig's cameras: `(width, height, mask)`.
pub fn fov_masks(rig: &Rig<CAMERAS>) -> Result<Vec<CameraMask>, DepthError> {
    rig.cameras()
        .par_iter()
        .map(|cam| {
            let s = cam.image_size();
            let (w, h) = (s.width as usize, s.height as usize);
            let mut mask = vec![0u8; w * h];
            // Row by row in parallel.
            mask.par_chunks_mut(w).enumerate().for_each(|(y, row)| {
                for (x, m) in row.iter_mut().enumerate() {
                    let px = nalgebra::Vector2::new(x as f64, y as f64);
                    *m = u8::from(cam.unproject(&px).is_some());
                }
            });
            Ok((w, h, mask))
        })
        .collect()
}

/// Removes from each camera's field-of-view mask (`(width, height, mask)`,
/// non-zero = seen) the pixels its invalid mask marks (non-zero =
/// invalid). `invalid` holds one entry per camera (`None`: no mask), or is
/// empty. Returns whether any pixel was removed; an invalid mask of another
/// size than its camera's images is an error.
pub fn remove_invalid(
    fov: &mut [CameraMask],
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

/// The masks a sweep of `rig` uses: the field of view less the dataset's
/// `invalid` masks ([`remove_invalid`]), and whether those removed
/// any pixel.
pub fn sweep_masks(
    rig: &Rig<CAMERAS>,
    invalid: &[Option<GreyImage>],
) -> Result<(Vec<CameraMask>, bool), DepthError> {
    let mut m = fov_masks(rig)?;
    let masked = remove_invalid(&mut m, invalid)?;
    Ok((m, masked))
}

/// Checks that every image has its camera's calibrated size.
pub fn check_frame(masks: &[CameraMask], frame: &Frame<'_>) -> Result<(), DepthError> {
    for (k, (img, (w, h, _))) in frame.iter().zip(masks).enumerate() {
        if img.width() != *w || img.height() != *h {
            return Err(DepthError::ImageSize {
                camera: k,
                got_w: img.width(),
                got_h: img.height(),
                want_w: *w,
                want_h: *h,
            });
        }
    }
    Ok(())
}

/// Marks unseen (NaN) every lookup entry (`N × H × W × 2` pixels per
/// camera, NaN = unseen) whose bilinear footprint holds a pixel outside its
/// camera's mask ([`lookup::footprint_seen`]): such a sample would mix in
/// the masked region.
pub fn mask_lookup_tables(luts: &mut [Vec<f32>], masks: &[CameraMask]) -> Result<(), DepthError> {
    for (lut, (w, h, mask)) in luts.iter_mut().zip(masks) {
        lut.par_chunks_mut(2 * 4096)
            .try_for_each(|chunk| lookup::mask_footprints(chunk, mask, *w, *h))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fov(w: usize, h: usize) -> Vec<CameraMask> {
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
        mask_lookup_tables(&mut luts, &masks).unwrap();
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
