//! Erosion of a validity mask by a square: where a feature's whole patch
//! lies inside the image.
//!
//! The hybrid image is 0 where no fisheye pixel is the source (beyond the
//! lens, on a dataset's `invalid_mask`). The step from image to 0 is a strong
//! edge: FAST would fire along it and descriptors near it would see the black.
//! A detector that needs its `(2r + 1)²` patch inside the image takes the mask
//! eroded by `r`: valid where every pixel of the square around it is valid.
//! The mask is fixed per camera, so this runs once per camera, not per frame.

use super::error::HybridError;
use super::lut::MASK_VALID;

/// Largest erosion radius: run lengths are counted in a `u8` up to
/// `2·radius + 1 ≤ 255`.
pub const MAX_ERODE_RADIUS: usize = 127;

/// Erodes the `width × height` mask `mask` (packed rows, non-zero = valid) by
/// the square of half-size `radius` into `out`: [`MASK_VALID`] where every
/// pixel `(c ± radius, r ± radius)` is valid **and inside the image**, 0
/// elsewhere (so the outer `radius` pixels are 0 too). `scratch` holds the
/// horizontal pass. `mask`, `scratch` and `out` need `width·height` bytes
/// (their first that many are used). Two passes of run lengths: O(pixels),
/// whatever the radius.
///
/// Errors: a short slice, a zero size, or `radius > MAX_ERODE_RADIUS`.
pub fn erode_mask(
    mask: &[u8],
    width: usize,
    height: usize,
    radius: usize,
    scratch: &mut [u8],
    out: &mut [u8],
) -> Result<(), HybridError> {
    if width == 0 || height == 0 {
        return Err(HybridError::ZeroImageSize);
    }
    if radius > MAX_ERODE_RADIUS {
        return Err(HybridError::OutOfRange {
            field: "radius",
            expected: "at most 127 pixels",
        });
    }
    let n = width.checked_mul(height).ok_or(HybridError::OutOfRange {
        field: "width",
        expected: "such that width × height fits in usize",
    })?;
    let short = |buffer, got| HybridError::BufferTooSmall {
        buffer,
        needed: n,
        got,
    };
    let mask = mask.get(..n).ok_or(short("mask", mask.len()))?;
    let scratch_len = scratch.len();
    let scratch = scratch.get_mut(..n).ok_or(short("scratch", scratch_len))?;
    let out_len = out.len();
    let out = out.get_mut(..n).ok_or(short("eroded mask", out_len))?;
    let window = 2 * radius + 1;
    // Horizontal: pixel c is kept when the run of valid pixels ending at
    // c + radius is at least `window` long.
    for (src, dst) in mask
        .chunks_exact(width)
        .zip(scratch.chunks_exact_mut(width))
    {
        dst.fill(0);
        let mut run = 0u8;
        for (c, &m) in src.iter().enumerate() {
            run = if m != 0 { run.saturating_add(1) } else { 0 };
            if usize::from(run) >= window {
                if let Some(d) = dst.get_mut(c - radius) {
                    *d = 1;
                }
            }
        }
    }
    // Vertical, in place in `out`: row r first holds the run of kept pixels
    // ending at row r; once row r is counted, row r − radius (whose count is
    // no longer needed) gets its result.
    for r in 0..height {
        for c in 0..width {
            let kept = scratch.get(r * width + c).copied().unwrap_or(0) != 0;
            let above = if r > 0 {
                out.get((r - 1) * width + c).copied().unwrap_or(0)
            } else {
                0
            };
            let run = if kept { above.saturating_add(1) } else { 0 };
            if let Some(o) = out.get_mut(r * width + c) {
                *o = run;
            }
            if r >= 2 * radius {
                if let Some(o) = out.get_mut((r - radius) * width + c) {
                    *o = if usize::from(run) >= window {
                        MASK_VALID
                    } else {
                        0
                    };
                }
            }
        }
    }
    // Rows that never got a result still hold counts: the top `radius` and
    // the bottom `radius` (all rows when the image is shorter than a window).
    let top = radius.min(height) * width;
    let bottom = height.saturating_sub(radius).max(radius.min(height)) * width;
    if let Some(rows) = out.get_mut(..top) {
        rows.fill(0);
    }
    if let Some(rows) = out.get_mut(bottom..) {
        rows.fill(0);
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    extern crate std;
    use std::vec;
    use std::vec::Vec;

    /// The definition, pixel by pixel.
    fn brute(mask: &[u8], w: usize, h: usize, r: usize) -> Vec<u8> {
        let mut out = vec![0u8; w * h];
        for y in 0..h {
            for x in 0..w {
                let inside = x >= r && y >= r && x + r < w && y + r < h;
                let all = inside
                    && (y - r..=y + r).all(|yy| (x - r..=x + r).all(|xx| mask[yy * w + xx] != 0));
                out[y * w + x] = if all { MASK_VALID } else { 0 };
            }
        }
        out
    }

    #[test]
    fn erosion_matches_its_definition() {
        // A deterministic pseudo-random mask with holes and a blocked region.
        let mut state = 0x2545_f491_u32;
        let (mut kept, mut removed) = (0, 0);
        for (w, h) in [(37, 23), (5, 40), (64, 64), (3, 3), (1, 9)] {
            let mut mask = vec![0u8; w * h];
            for (i, m) in mask.iter_mut().enumerate() {
                state ^= state << 13;
                state ^= state >> 17;
                state ^= state << 5;
                let hole = state % 29 == 0 || (i % w > w / 2 && i / w < h / 3);
                *m = if hole { 0 } else { 1 + (state % 200) as u8 };
            }
            for r in [0, 1, 2, 3, 7, 20] {
                let (mut scratch, mut out) = (vec![9u8; w * h], vec![9u8; w * h]);
                erode_mask(&mask, w, h, r, &mut scratch, &mut out).unwrap();
                assert_eq!(out, brute(&mask, w, h, r), "{w}×{h}, radius {r}");
                let k = out.iter().filter(|&&v| v == MASK_VALID).count();
                kept += k;
                removed += mask.iter().filter(|&&v| v != 0).count() - k;
            }
        }
        assert!(
            kept > 1000 && removed > 1000,
            "{kept} kept, {removed} removed"
        );
    }

    #[test]
    fn bad_input_is_a_typed_error() {
        let mask = vec![1u8; 100];
        let (mut s, mut o) = (vec![0u8; 100], vec![0u8; 100]);
        assert_eq!(
            erode_mask(&mask, 0, 10, 1, &mut s, &mut o),
            Err(HybridError::ZeroImageSize)
        );
        assert!(matches!(
            erode_mask(&mask, 10, 10, 128, &mut s, &mut o),
            Err(HybridError::OutOfRange {
                field: "radius",
                ..
            })
        ));
        assert_eq!(
            erode_mask(&mask[..99], 10, 10, 1, &mut s, &mut o),
            Err(HybridError::BufferTooSmall {
                buffer: "mask",
                needed: 100,
                got: 99
            })
        );
        assert!(matches!(
            erode_mask(&mask, 10, 10, 1, &mut s[..50], &mut o),
            Err(HybridError::BufferTooSmall {
                buffer: "scratch",
                ..
            })
        ));
        assert!(matches!(
            erode_mask(&mask, 10, 10, 1, &mut s, &mut o[..10]),
            Err(HybridError::BufferTooSmall {
                buffer: "eroded mask",
                ..
            })
        ));
        assert!(erode_mask(&mask, 10, 10, MAX_ERODE_RADIUS, &mut s, &mut o).is_ok());
        assert!(o.iter().all(|&v| v == 0));
    }
}
