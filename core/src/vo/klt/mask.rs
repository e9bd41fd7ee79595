//! A camera's validity mask prepared for the tracker: the mask itself plus
//! a summed-area table of its invalid blocks, so that "is this window's
//! whole footprint valid?" costs four lookups and only windows at the
//! mask's edge pay for per-pixel weights.

use super::KltError;
use crate::image::ImageView;

/// Side (pixels) of the blocks the summary counts.
pub const MASK_BLOCK: usize = 8;

/// A validity mask (`0` = no image, any other value = image) of one camera
/// with a summary of its invalid `MASK_BLOCK`² blocks. The mask of a hybrid
/// image is fixed by its projection: build this once per camera and pass it
/// to every [`super::KltTracker::track`] call of that camera.
#[derive(Clone, Copy, Debug)]
pub struct KltMask<'a> {
    mask: ImageView<'a>,
    /// `(bw + 1) × (bh + 1)` summed-area table of blocks holding a zero.
    integral: &'a [u32],
    blocks_w: usize,
    blocks_h: usize,
}

impl<'a> KltMask<'a> {
    /// `u32` values of storage [`KltMask::build`] needs for a
    /// `width × height` mask.
    pub fn storage_len(width: usize, height: usize) -> usize {
        (width.div_ceil(MASK_BLOCK) + 1) * (height.div_ceil(MASK_BLOCK) + 1)
    }

    /// Summarises `mask` into `storage` (at least [`KltMask::storage_len`]
    /// values).
    pub fn build(mask: ImageView<'a>, storage: &'a mut [u32]) -> Result<Self, KltError> {
        let (w, h) = (mask.width(), mask.height());
        let (bw, bh) = (w.div_ceil(MASK_BLOCK), h.div_ceil(MASK_BLOCK));
        let needed = Self::storage_len(w, h);
        let got = storage.len();
        let Some(table) = storage.get_mut(..needed) else {
            return Err(KltError::MaskStorageTooSmall { needed, got });
        };
        table.fill(0);
        let stride = bw + 1;
        for by in 0..bh {
            let mut row_sum = 0u32;
            for bx in 0..bw {
                let invalid = (by * MASK_BLOCK..((by + 1) * MASK_BLOCK).min(h)).any(|r| {
                    mask.row(r).is_none_or(|row| {
                        row.get(bx * MASK_BLOCK..((bx + 1) * MASK_BLOCK).min(w))
                            .is_none_or(|px| px.contains(&0))
                    })
                });
                row_sum += u32::from(invalid);
                let above = table[by * stride + bx + 1];
                table[(by + 1) * stride + bx + 1] = above + row_sum;
            }
        }
        Ok(Self {
            mask,
            integral: table,
            blocks_w: bw,
            blocks_h: bh,
        })
    }

    /// The mask.
    pub fn view(&self) -> &ImageView<'a> {
        &self.mask
    }

    /// Whether every pixel of the level-0 rectangle `c0 ..= c1` ×
    /// `r0 ..= r1` is valid (conservatively: every block it touches is).
    pub(super) fn rect_valid(&self, c0: usize, c1: usize, r0: usize, r1: usize) -> bool {
        let bx0 = (c0 / MASK_BLOCK).min(self.blocks_w);
        let bx1 = (c1 / MASK_BLOCK + 1).min(self.blocks_w);
        let by0 = (r0 / MASK_BLOCK).min(self.blocks_h);
        let by1 = (r1 / MASK_BLOCK + 1).min(self.blocks_h);
        let s = self.blocks_w + 1;
        let at = |y: usize, x: usize| self.integral.get(y * s + x).copied().unwrap_or(1);
        let invalid = (at(by1, bx1) + at(by0, bx0)).wrapping_sub(at(by0, bx1) + at(by1, bx0));
        invalid == 0
    }
}
