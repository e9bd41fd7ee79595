//! An owned 8-bit grey image.

use omnislam_core::image::ImageView;

/// A `width × height` 8-bit grey image, row-major, packed.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct GreyImage {
    /// Columns.
    pub width: usize,
    /// Rows.
    pub height: usize,
    /// Pixels, `data[row·width + col]`.
    pub data: Vec<u8>,
}

impl GreyImage {
    /// The core's borrowed view of this image.
    pub fn view(&self) -> ImageView<'_> {
        ImageView::packed(&self.data, self.width, self.height)
            .expect("a packed image of its own size")
    }

    /// The pixel at `(col, row)`, `None` outside.
    pub fn get(&self, col: usize, row: usize) -> Option<u8> {
        (col < self.width && row < self.height).then(|| self.data[row * self.width + col])
    }
}
