//! A borrowed, row-strided 8-bit grey image.

/// Why an [`ImageView`] could not be made over a buffer.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum ImageError {
    /// Width or height is zero.
    ZeroSize,
    /// The row stride is smaller than the width.
    StrideTooSmall,
    /// `stride·(height−1) + width` does not fit in `usize` (no buffer can
    /// hold such an image).
    TooLarge,
    /// The buffer holds fewer than `stride·(height−1) + width` bytes.
    BufferTooSmall {
        /// Bytes needed.
        needed: usize,
        /// Bytes given.
        got: usize,
    },
}

/// An 8-bit grey image borrowed from a caller's buffer: pixel `(col, row)` is
/// `data[row·stride + col]`.
#[derive(Clone, Copy, Debug)]
pub struct ImageView<'a> {
    data: &'a [u8],
    width: usize,
    height: usize,
    stride: usize,
}

impl<'a> ImageView<'a> {
    /// A view of `width × height` pixels with rows `stride` bytes apart.
    pub fn new(
        data: &'a [u8],
        width: usize,
        height: usize,
        stride: usize,
    ) -> Result<Self, ImageError> {
        if width == 0 || height == 0 {
            return Err(ImageError::ZeroSize);
        }
        if stride < width {
            return Err(ImageError::StrideTooSmall);
        }
        let needed = stride
            .checked_mul(height - 1)
            .and_then(|n| n.checked_add(width))
            .ok_or(ImageError::TooLarge)?;
        if data.len() < needed {
            return Err(ImageError::BufferTooSmall {
                needed,
                got: data.len(),
            });
        }
        Ok(Self {
            data,
            width,
            height,
            stride,
        })
    }

    /// A view of a tightly packed buffer (`stride == width`).
    pub fn packed(data: &'a [u8], width: usize, height: usize) -> Result<Self, ImageError> {
        Self::new(data, width, height, width)
    }

    /// Width in pixels.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Height in pixels.
    pub fn height(&self) -> usize {
        self.height
    }

    /// Bytes between the starts of two rows.
    pub fn stride(&self) -> usize {
        self.stride
    }

    /// Row `row` (`width` bytes), or `None` outside the image.
    pub fn row(&self, row: usize) -> Option<&'a [u8]> {
        if row >= self.height {
            return None;
        }
        let start = row * self.stride;
        self.data.get(start..start + self.width)
    }

    /// Pixel `(col, row)`, or `None` outside the image.
    pub fn get(&self, col: usize, row: usize) -> Option<u8> {
        if col >= self.width {
            return None;
        }
        self.row(row).and_then(|r| r.get(col).copied())
    }

    /// Bilinear sample at the sub-pixel position `(col, row)` (pixel centres
    /// on integers); `None` unless all four neighbours are inside the image.
    pub fn bilinear(&self, col: f32, row: f32) -> Option<f32> {
        if !(col >= 0.0 && row >= 0.0) {
            return None;
        }
        let c0 = col as usize;
        let r0 = row as usize;
        let fc = col - c0 as f32;
        let fr = row - r0 as f32;
        let (c1, r1) = (c0 + usize::from(fc > 0.0), r0 + usize::from(fr > 0.0));
        let p00 = f32::from(self.get(c0, r0)?);
        let p01 = f32::from(self.get(c1, r0)?);
        let p10 = f32::from(self.get(c0, r1)?);
        let p11 = f32::from(self.get(c1, r1)?);
        let top = p00 + (p01 - p00) * fc;
        let bottom = p10 + (p11 - p10) * fc;
        Some(top + (bottom - top) * fr)
    }

    /// The underlying buffer.
    pub fn data(&self) -> &'a [u8] {
        self.data
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn strided_access_and_bounds() {
        let buf = [1u8, 2, 3, 99, 4, 5, 6, 99];
        let v = ImageView::new(&buf, 3, 2, 4).unwrap();
        assert_eq!(v.get(2, 1), Some(6));
        assert_eq!(v.get(3, 1), None);
        assert_eq!(v.get(0, 2), None);
        assert_eq!(v.row(1), Some(&buf[4..7]));
        assert_eq!(v.bilinear(0.5, 0.5), Some(3.0));
        assert_eq!(v.bilinear(2.0, 1.0), Some(6.0));
        assert_eq!(v.bilinear(2.5, 0.0), None);
        assert_eq!(v.bilinear(f32::NAN, 0.0), None);
    }

    #[test]
    fn rejects_bad_geometry() {
        let buf = [0u8; 10];
        assert_eq!(
            ImageView::new(&buf, 0, 2, 4).unwrap_err(),
            ImageError::ZeroSize
        );
        assert_eq!(
            ImageView::new(&buf, 5, 2, 4).unwrap_err(),
            ImageError::StrideTooSmall
        );
        assert_eq!(
            ImageView::new(&buf, 4, 3, 4).unwrap_err(),
            ImageError::BufferTooSmall {
                needed: 12,
                got: 10
            }
        );
        // A stride and height from a driver whose product wraps (found by
        // the v4l2-frame fuzz target).
        assert_eq!(
            ImageView::new(&buf, 4, 3, usize::MAX / 2 + 1).unwrap_err(),
            ImageError::TooLarge
        );
        assert_eq!(
            ImageView::new(&buf, usize::MAX, 2, usize::MAX).unwrap_err(),
            ImageError::TooLarge
        );
    }
}
