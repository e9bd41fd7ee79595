//! Errors of the hybrid projection, its lookup table and its warp.

/// Why a [`HybridProjection`](super::HybridProjection) could not be made, or
/// why a lookup table could not be built or a warp could not run. `field`
/// and `buffer` name the offending parameter or slice so that callers can
/// report it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum HybridError {
    /// A parameter is NaN or infinite.
    NonFinite {
        /// The offending parameter.
        field: &'static str,
    },
    /// The hybrid image has a zero width or height.
    ZeroImageSize,
    /// A parameter is outside its valid range.
    OutOfRange {
        /// The offending parameter.
        field: &'static str,
        /// What the valid range is.
        expected: &'static str,
    },
    /// A caller-provided slice is shorter than the image it must hold.
    BufferTooSmall {
        /// Which slice: `"table"`, `"hybrid image"` or `"mask"`.
        buffer: &'static str,
        /// Elements needed.
        needed: usize,
        /// Elements given.
        got: usize,
    },
    /// A fisheye image (or invalid-pixel mask) does not have the size of the
    /// camera the table was built for.
    SourceSizeMismatch {
        /// Width × height the table expects, pixels.
        expected: (usize, usize),
        /// Width × height given, pixels.
        got: (usize, usize),
    },
}

impl core::fmt::Display for HybridError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::NonFinite { field } => write!(f, "`{field}` holds a NaN or infinite value"),
            Self::ZeroImageSize => write!(f, "hybrid image size has a zero width or height"),
            Self::OutOfRange { field, expected } => write!(f, "`{field}` must be {expected}"),
            Self::BufferTooSmall {
                buffer,
                needed,
                got,
            } => write!(
                f,
                "the {buffer} buffer holds {got} elements; {needed} are needed"
            ),
            Self::SourceSizeMismatch { expected, got } => write!(
                f,
                "the fisheye image is {}×{} pixels; the table was built for {}×{}",
                got.0, got.1, expected.0, expected.1
            ),
        }
    }
}

impl core::error::Error for HybridError {}
