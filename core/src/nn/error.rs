//! Why a network layer refused its input.

use crate::sweep::SweepError;

/// Why a layer of [`super`] refused its input.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum NnError {
    /// A buffer's length does not fit the layer's shapes.
    BufferSize {
        /// Which buffer.
        what: &'static str,
        /// Entries needed.
        needed: usize,
        /// Entries given.
        got: usize,
    },
    /// A shape the layer cannot take: zero sizes, an output smaller than
    /// one entry, an output-channel range past the layer's channels, or
    /// lengths that overflow a `usize`.
    BadShape {
        /// What is wrong.
        what: &'static str,
    },
    /// A parameter (a BN variance, epsilon) is out of its range.
    BadParameter {
        /// Which parameter.
        what: &'static str,
    },
    /// The shared sweep stage (regression) refused its input.
    Sweep(SweepError),
}

impl From<SweepError> for NnError {
    fn from(e: SweepError) -> Self {
        Self::Sweep(e)
    }
}

impl core::fmt::Display for NnError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::BufferSize { what, needed, got } => {
                write!(f, "{what}: buffer holds {got} entries, {needed} needed")
            }
            Self::BadShape { what } => write!(f, "bad shape: {what}"),
            Self::BadParameter { what } => write!(f, "parameter `{what}` is out of range"),
            Self::Sweep(e) => write!(f, "sweep stage: {e}"),
        }
    }
}

impl core::error::Error for NnError {}

/// `Err(BufferSize)` unless `got == needed`.
pub(crate) fn check_len(what: &'static str, got: usize, needed: usize) -> Result<(), NnError> {
    if got != needed {
        return Err(NnError::BufferSize { what, needed, got });
    }
    Ok(())
}
