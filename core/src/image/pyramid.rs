//! Image pyramids in a caller-owned buffer: ORB's scale pyramid (factor 1.2)
//! and KLT's octave pyramid (factor 2) are the same construction with a
//! different factor.
//!
//! Level `k` is `round(W / s^k) × round(H / s^k)` pixels, resampled from
//! level `k − 1` by sampling it bilinearly at `(x + ½)·s' − ½` (`s'` the
//! exact ratio of the two levels' sizes), with 8-bit fixed-point weights as
//! OpenCV's `INTER_LINEAR` resize (which ORB-SLAM uses for its 1.2 pyramid);
//! an exact halving (KLT's factor 2 on even sizes) is the rounded mean of
//! each 2 × 2 block. Level 0 is the caller's image itself (not copied).

use super::{ImageError, ImageView};
use heapless::Vec;

/// Why a [`Pyramid`] could not be built.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum PyramidError {
    /// The scale factor is not a finite number above 1.
    BadScale,
    /// No level was asked for, or more than the capacity `L`.
    BadLevelCount {
        /// Levels asked for.
        levels: usize,
        /// The pyramid's capacity.
        capacity: usize,
    },
    /// A level would be smaller than 1 × 1.
    LevelTooSmall {
        /// The first level that vanishes.
        level: usize,
    },
    /// The storage holds fewer bytes than the levels above 0 need
    /// ([`Pyramid::storage_len`]).
    StorageTooSmall {
        /// Bytes needed.
        needed: usize,
        /// Bytes given.
        got: usize,
    },
    /// A level could not be viewed (cannot happen for sizes checked above).
    Image(ImageError),
}

/// Up to `L` levels of an image, level 0 the original, each level `scale`
/// times smaller than the one before. Levels above 0 live in a buffer the
/// caller lends ([`Pyramid::build`]).
#[derive(Clone, Debug)]
pub struct Pyramid<'a, const L: usize> {
    levels: Vec<ImageView<'a>, L>,
    scale: f32,
}

/// Size `(width, height)` of level `k` of a `width × height` image with
/// factor `scale` (`round(W / s^k)`, as ORB-SLAM and OpenCV compute it).
pub fn level_size(width: usize, height: usize, scale: f32, k: usize) -> (usize, usize) {
    let f = libm::powf(scale, k as f32);
    (
        libm::roundf(width as f32 / f) as usize,
        libm::roundf(height as f32 / f) as usize,
    )
}

impl<'a, const L: usize> Pyramid<'a, L> {
    /// Bytes of storage that levels `1 … levels − 1` of a `width × height`
    /// image take (packed rows).
    pub fn storage_len(width: usize, height: usize, scale: f32, levels: usize) -> usize {
        (1..levels)
            .map(|k| {
                let (w, h) = level_size(width, height, scale, k);
                w * h
            })
            .sum()
    }

    /// Builds `levels` levels of `base` with factor `scale` (> 1) into
    /// `storage` (at least [`Self::storage_len`] bytes; the levels are packed
    /// one after another from its start).
    pub fn build(
        base: ImageView<'a>,
        scale: f32,
        levels: usize,
        storage: &'a mut [u8],
    ) -> Result<Self, PyramidError> {
        Self::check(&base, scale, levels, storage.len())?;
        let mut out: Vec<ImageView<'a>, L> = Vec::new();
        // Capacity checked above: levels ≤ L.
        let _ = out.push(base);
        let mut rest: &'a mut [u8] = storage;
        let mut prev = base;
        for k in 1..levels {
            let (w, h) = level_size(base.width(), base.height(), scale, k);
            let (level, tail) = core::mem::take(&mut rest).split_at_mut(w * h);
            rest = tail;
            downsample(&prev, level, w, h);
            let view = ImageView::packed(level, w, h).map_err(PyramidError::Image)?;
            let _ = out.push(view);
            prev = view;
        }
        Ok(Self { levels: out, scale })
    }

    /// The pyramid that [`Self::build`] made earlier into `storage` from the
    /// same `base`, `scale` and `levels`, viewed again without resampling (a
    /// frame's pyramid is built once and read again as the previous frame's).
    /// The bytes are taken as they are: only sizes are checked.
    pub fn from_storage(
        base: ImageView<'a>,
        scale: f32,
        levels: usize,
        storage: &'a [u8],
    ) -> Result<Self, PyramidError> {
        Self::check(&base, scale, levels, storage.len())?;
        let mut out: Vec<ImageView<'a>, L> = Vec::new();
        let _ = out.push(base);
        let mut rest = storage;
        for k in 1..levels {
            let (w, h) = level_size(base.width(), base.height(), scale, k);
            let (level, tail) = rest.split_at(w * h);
            rest = tail;
            let _ = out.push(ImageView::packed(level, w, h).map_err(PyramidError::Image)?);
        }
        Ok(Self { levels: out, scale })
    }

    /// The checks shared by [`Self::build`] and [`Self::from_storage`].
    fn check(
        base: &ImageView<'_>,
        scale: f32,
        levels: usize,
        got: usize,
    ) -> Result<(), PyramidError> {
        if !(scale > 1.0) || !scale.is_finite() {
            return Err(PyramidError::BadScale);
        }
        if levels == 0 || levels > L {
            return Err(PyramidError::BadLevelCount {
                levels,
                capacity: L,
            });
        }
        for k in 1..levels {
            let (w, h) = level_size(base.width(), base.height(), scale, k);
            if w == 0 || h == 0 {
                return Err(PyramidError::LevelTooSmall { level: k });
            }
        }
        let needed = Self::storage_len(base.width(), base.height(), scale, levels);
        if got < needed {
            return Err(PyramidError::StorageTooSmall { needed, got });
        }
        Ok(())
    }

    /// Number of levels.
    pub fn len(&self) -> usize {
        self.levels.len()
    }

    /// `false`: a built pyramid has at least one level.
    pub fn is_empty(&self) -> bool {
        self.levels.is_empty()
    }

    /// Level `k` (0 = the original), or `None` past the last.
    pub fn level(&self, k: usize) -> Option<&ImageView<'a>> {
        self.levels.get(k)
    }

    /// All levels, finest first.
    pub fn levels(&self) -> &[ImageView<'a>] {
        &self.levels
    }

    /// The factor between consecutive levels.
    pub fn scale(&self) -> f32 {
        self.scale
    }

    /// Factor from level `k`'s pixel coordinates to level 0's: `scale^k`
    /// (approximately; sizes are rounded).
    pub fn level_scale(&self, k: usize) -> f32 {
        libm::powf(self.scale, k as f32)
    }
}

/// Resamples `src` into the packed `w × h` buffer `dst`: bilinear at the
/// mapped pixel centres, clamped to the image, in 16.16 fixed point with
/// 8-bit weights (a level is built for every frame of every camera, so no
/// float per pixel). An exact halving is the rounded mean of each 2 × 2
/// block.
fn downsample(src: &ImageView<'_>, dst: &mut [u8], w: usize, h: usize) {
    if src.width() == 2 * w && src.height() == 2 * h {
        halve(src, dst, w, h);
        return;
    }
    const ONE: i64 = 1 << 16;
    let sx = src.width() as f64 / w as f64;
    let sy = src.height() as f64 / h as f64;
    let (step_x, step_y) = ((sx * ONE as f64) as i64, (sy * ONE as f64) as i64);
    let (start_x, start_y) = (
        ((0.5 * sx - 0.5) * ONE as f64) as i64,
        ((0.5 * sy - 0.5) * ONE as f64) as i64,
    );
    let max_c = (src.width() - 1) as i64;
    let max_r = (src.height() - 1) as i64;
    let split = |v: i64, max: i64| -> (usize, usize, u32) {
        let v = v.clamp(0, max << 16);
        let i = (v >> 16) as usize;
        let frac = ((v >> 8) & 0xFF) as u32;
        (i, (i + 1).min(max as usize), frac)
    };
    for (r, row) in dst.chunks_exact_mut(w).take(h).enumerate() {
        let (y0, y1, fy) = split(start_y + step_y * r as i64, max_r);
        let (Some(a), Some(b)) = (src.row(y0), src.row(y1)) else {
            continue;
        };
        let mut x = start_x;
        for px in row.iter_mut() {
            let (x0, x1, fx) = split(x, max_c);
            x += step_x;
            let (p00, p01) = (u32::from(a[x0]), u32::from(a[x1]));
            let (p10, p11) = (u32::from(b[x0]), u32::from(b[x1]));
            let top = p00 * (256 - fx) + p01 * fx;
            let bottom = p10 * (256 - fx) + p11 * fx;
            *px = ((top * (256 - fy) + bottom * fy + (1 << 15)) >> 16) as u8;
        }
    }
}

/// The rounded mean of each 2 × 2 block of `src` into `dst` (`w × h`).
fn halve(src: &ImageView<'_>, dst: &mut [u8], w: usize, h: usize) {
    for (r, row) in dst.chunks_exact_mut(w).take(h).enumerate() {
        let (Some(a), Some(b)) = (src.row(2 * r), src.row(2 * r + 1)) else {
            continue;
        };
        for ((px, a), b) in row.iter_mut().zip(a.chunks_exact(2)).zip(b.chunks_exact(2)) {
            let sum = u16::from(a[0]) + u16::from(a[1]) + u16::from(b[0]) + u16::from(b[1]);
            *px = ((sum + 2) >> 2) as u8;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn octave_level_is_the_mean_of_each_two_by_two_block() {
        let data: [u8; 16] = [
            0, 2, 10, 12, //
            4, 6, 14, 16, //
            100, 100, 50, 52, //
            100, 100, 54, 56,
        ];
        let base = ImageView::packed(&data, 4, 4).unwrap();
        let mut storage = [0u8; 5];
        assert_eq!(Pyramid::<3>::storage_len(4, 4, 2.0, 3), 4 + 1);
        let p = Pyramid::<3>::build(base, 2.0, 3, &mut storage).unwrap();
        assert_eq!(p.len(), 3);
        let l1 = p.level(1).unwrap();
        assert_eq!((l1.width(), l1.height()), (2, 2));
        assert_eq!(l1.data(), &[3, 13, 100, 53]);
        assert_eq!(p.level(2).unwrap().data(), &[42]); // (3+13+100+53)/4 = 42.25
        drop(p); // heapless' Vec has a Drop, which would hold the borrow
        let again = Pyramid::<3>::from_storage(base, 2.0, 3, &storage).unwrap();
        assert_eq!(again.level(1).unwrap().data(), &[3, 13, 100, 53]);
        assert_eq!(again.level(2).unwrap().data(), &[42]);
        assert_eq!(
            Pyramid::<3>::from_storage(base, 2.0, 3, &storage[..4]).unwrap_err(),
            PyramidError::StorageTooSmall { needed: 5, got: 4 }
        );
    }

    #[test]
    fn fixed_point_resampling_matches_float_bilinear() {
        // A smooth ramp with a bump, 97 × 61, down by 1.2.
        let (w, h) = (97usize, 61usize);
        let data: [u8; 97 * 61] = core::array::from_fn(|i| {
            let (x, y) = ((i % w) as f32, (i / w) as f32);
            (x * 1.7 + y * 2.3 + 40.0 * libm::sinf(x * 0.3) * libm::cosf(y * 0.2)).clamp(0.0, 255.0)
                as u8
        });
        let base = ImageView::packed(&data, w, h).unwrap();
        let mut storage = [0u8; 97 * 61];
        let p = Pyramid::<2>::build(base, 1.2, 2, &mut storage).unwrap();
        let l1 = p.level(1).unwrap();
        let (sx, sy) = (w as f32 / l1.width() as f32, h as f32 / l1.height() as f32);
        for r in 0..l1.height() {
            for c in 0..l1.width() {
                let x = ((c as f32 + 0.5) * sx - 0.5).clamp(0.0, (w - 1) as f32);
                let y = ((r as f32 + 0.5) * sy - 0.5).clamp(0.0, (h - 1) as f32);
                let expect = base.bilinear(x, y).unwrap();
                let got = f32::from(l1.get(c, r).unwrap());
                assert!((got - expect).abs() <= 1.0, "({c}, {r}): {got} vs {expect}");
            }
        }
    }

    #[test]
    fn orb_sizes_follow_opencv_rounding() {
        assert_eq!(level_size(800, 768, 1.2, 1), (667, 640));
        assert_eq!(level_size(800, 768, 1.2, 7), (223, 214));
    }

    #[test]
    fn bad_requests_are_typed_errors() {
        let data = [0u8; 16];
        let base = ImageView::packed(&data, 4, 4).unwrap();
        let mut s = [0u8; 64];
        assert_eq!(
            Pyramid::<4>::build(base, 1.0, 2, &mut s).unwrap_err(),
            PyramidError::BadScale
        );
        assert_eq!(
            Pyramid::<4>::build(base, f32::NAN, 2, &mut s).unwrap_err(),
            PyramidError::BadScale
        );
        assert_eq!(
            Pyramid::<2>::build(base, 2.0, 3, &mut s).unwrap_err(),
            PyramidError::BadLevelCount {
                levels: 3,
                capacity: 2
            }
        );
        assert_eq!(
            Pyramid::<8>::build(base, 2.0, 5, &mut s).unwrap_err(),
            PyramidError::LevelTooSmall { level: 4 }
        );
        let mut small = [0u8; 3];
        assert_eq!(
            Pyramid::<4>::build(base, 2.0, 2, &mut small).unwrap_err(),
            PyramidError::StorageTooSmall { needed: 4, got: 3 }
        );
    }
}
