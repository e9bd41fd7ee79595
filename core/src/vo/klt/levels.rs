//! Views of a factor-2 pyramid already built into a caller's buffer, so a
//! frame loop can keep each frame's levels for the next call without
//! rebuilding them and without holding the buffer's mutable borrow.

use crate::image::{level_size, ImageView, Pyramid, PyramidError};
use heapless::Vec;

/// The `levels` views (finest first, level 0 = `base`) of the octave pyramid
/// that `Pyramid::build(base, 2.0, levels, storage)` wrote into `storage`
/// earlier (levels packed one after another from its start). Only reads
/// `storage`: build a frame's pyramid once, drop the [`Pyramid`], and view
/// it here as `next` in one [`super::KltTracker::track`] call and as `prev`
/// in the following one.
pub fn octave_levels<'a, const L: usize>(
    base: ImageView<'a>,
    storage: &'a [u8],
    levels: usize,
) -> Result<Vec<ImageView<'a>, L>, PyramidError> {
    if levels == 0 || levels > L {
        return Err(PyramidError::BadLevelCount {
            levels,
            capacity: L,
        });
    }
    let needed = Pyramid::<L>::storage_len(base.width(), base.height(), 2.0, levels);
    if storage.len() < needed {
        return Err(PyramidError::StorageTooSmall {
            needed,
            got: storage.len(),
        });
    }
    let mut out: Vec<ImageView<'a>, L> = Vec::new();
    let mut rest = storage;
    let full = |_| PyramidError::BadLevelCount {
        levels,
        capacity: L,
    };
    out.push(base).map_err(full)?;
    for k in 1..levels {
        let (w, h) = level_size(base.width(), base.height(), 2.0, k);
        if w == 0 || h == 0 {
            return Err(PyramidError::LevelTooSmall { level: k });
        }
        let (level, tail) = rest
            .split_at_checked(w * h)
            .ok_or(PyramidError::StorageTooSmall {
                needed,
                got: storage.len(),
            })?;
        rest = tail;
        out.push(ImageView::packed(level, w, h).map_err(PyramidError::Image)?)
            .map_err(full)?;
    }
    Ok(out)
}
