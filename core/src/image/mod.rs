//! Borrowed 8-bit grey image views: the currency between capture, features
//! and sweep. The pixel buffers belong to the caller (a V4L2 mmap buffer, a
//! decoded PNG, a caller-provided slice); views never copy. [`Pyramid`]
//! builds scale pyramids (ORB, KLT) into a caller-lent buffer.

mod pyramid;
mod view;

pub use pyramid::{level_size, Pyramid, PyramidError};
pub use view::{ImageError, ImageView};
