//! The shape and memory layout of the sweep's tensors, and the sweep's error.
//!
//! Every volume of the sweep (lookup tables, warped images, cost, aggregated
//! cost) is stored **hypothesis-major**: entry `(n, y, x)` of an
//! `N × H × W` volume sits at `n·H·W + y·W + x` (`x` fastest). A lookup table
//! holds two `f32` per entry, `(col, row)`, at `2·(n·H·W + y·W + x)`. The
//! Vulkan kernels use exactly the same layout for their buffers.
//!
//! The CPU host's fast path keeps its cost and aggregated volumes
//! **ray-major** instead: entry `(n, y, x)` at `(y·W + x)·N + n`
//! ([`VolumeDims::ray_index`]), so that one SGM step or one ray's regression
//! reads `N` contiguous floats ([`super::cost::cost_rows_ray_major`],
//! [`super::sgm::aggregate_half_ray_major`],
//! [`super::regression::regress_rays`]).

/// The shape of an `N × H × W` volume: `count` hypotheses over a
/// `width × height` equirectangular grid.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct VolumeDims {
    /// Grid columns `W` (longitude).
    pub width: usize,
    /// Grid rows `H` (latitude).
    pub height: usize,
    /// Hypotheses `N` (inverse-depth spheres).
    pub count: usize,
}

impl VolumeDims {
    /// A `count × height × width` volume.
    pub const fn new(width: usize, height: usize, count: usize) -> Self {
        Self {
            width,
            height,
            count,
        }
    }

    /// Entries of one hypothesis slice, `W·H`.
    pub const fn slice_len(&self) -> usize {
        self.width * self.height
    }

    /// Entries of the whole volume, `N·W·H`.
    pub const fn len(&self) -> usize {
        self.count * self.width * self.height
    }

    /// `true` when the volume has no entries.
    pub const fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Linear index of entry `(n, y, x)`.
    pub const fn index(&self, n: usize, y: usize, x: usize) -> usize {
        (n * self.height + y) * self.width + x
    }

    /// Linear index of entry `(n, y, x)` in the ray-major layout.
    pub const fn ray_index(&self, n: usize, y: usize, x: usize) -> usize {
        (y * self.width + x) * self.count + n
    }

    /// The half-resolution shape the networks use: `W/2 × H/2`, `N/2` spheres.
    pub const fn half(&self) -> Self {
        Self::new(self.width / 2, self.height / 2, self.count / 2)
    }

    /// `Err` unless `W ≥ 1`, `H ≥ 2`, `N ≥ 2` and `8·W·H·N` fits a `usize`.
    pub fn check(&self) -> Result<(), SweepError> {
        if self.width == 0 || self.height < 2 || self.count < 2 {
            return Err(SweepError::BadDims);
        }
        // Every length the stages derive (a lookup table is 2·W·H·N
        // floats, the padded GPU volumes up to 4·W·H·N) fits a usize.
        let fits = self
            .width
            .checked_mul(self.height)
            .and_then(|v| v.checked_mul(self.count))
            .and_then(|v| v.checked_mul(8));
        if fits.is_none() {
            return Err(SweepError::BadDims);
        }
        Ok(())
    }
}

/// Why a sweep stage refused its input.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum SweepError {
    /// A buffer's length does not fit the stage's shape.
    BufferSize {
        /// Which buffer.
        what: &'static str,
        /// Entries needed.
        needed: usize,
        /// Entries given.
        got: usize,
    },
    /// A hypothesis or row range reaches past the volume.
    Range {
        /// Which range.
        what: &'static str,
    },
    /// A volume shape with `W = 0`, `H < 2` or `N < 2`.
    BadDims,
    /// A parameter is NaN, infinite or out of its range.
    BadParameter {
        /// Which parameter.
        what: &'static str,
    },
    /// An input holds NaN or infinity where finite values are required.
    NonFinite {
        /// Which input.
        what: &'static str,
    },
}

impl core::fmt::Display for SweepError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::BufferSize { what, needed, got } => {
                write!(f, "{what}: buffer holds {got} entries, {needed} needed")
            }
            Self::Range { what } => write!(f, "{what}: range reaches past the volume"),
            Self::BadDims => write!(f, "volume shape needs W >= 1, H >= 2, N >= 2"),
            Self::BadParameter { what } => write!(f, "parameter `{what}` is out of range"),
            Self::NonFinite { what } => write!(f, "{what} holds NaN or infinity"),
        }
    }
}

impl core::error::Error for SweepError {}

/// `Err(BufferSize)` unless `got == needed`.
pub(crate) fn check_len(what: &'static str, got: usize, needed: usize) -> Result<(), SweepError> {
    if got != needed {
        return Err(SweepError::BufferSize { what, needed, got });
    }
    Ok(())
}
