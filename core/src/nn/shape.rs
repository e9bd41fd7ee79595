//! Shapes of the networks' tensors and the output size of a convolution.
//!
//! Every tensor is stored channel-major as PyTorch stores one batch entry:
//! a 2D map `C × H × W` with entry `(c, y, x)` at `(c·H + y)·W + x`, a 3D
//! volume `C × D × H × W` with entry `(c, z, y, x)` at
//! `((c·D + z)·H + y)·W + x` (`x` fastest). A one-channel volume
//! `1 × N × H × W` is the sweep's hypothesis-major layout
//! ([`crate::sweep::VolumeDims`]).

use super::error::NnError;

/// A 2D feature map `channels × height × width`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Shape2d {
    /// Channels `C`.
    pub channels: usize,
    /// Rows `H`.
    pub height: usize,
    /// Columns `W`.
    pub width: usize,
}

impl Shape2d {
    /// A `channels × height × width` map.
    pub const fn new(channels: usize, height: usize, width: usize) -> Self {
        Self {
            channels,
            height,
            width,
        }
    }

    /// Entries of one channel, `H·W`.
    pub const fn plane(&self) -> usize {
        self.height * self.width
    }

    /// Entries of the map, `C·H·W`.
    pub const fn len(&self) -> usize {
        self.channels * self.height * self.width
    }

    /// `true` when the map has no entries.
    pub const fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// `Err` unless every size is at least 1 and `C·H·W` fits a `usize`.
    pub fn check(&self) -> Result<(), NnError> {
        checked_len(&[self.channels, self.height, self.width]).map(|_| ())
    }
}

/// A 3D volume `channels × depth × height × width` (depth = hypotheses).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Shape3d {
    /// Channels `C`.
    pub channels: usize,
    /// Depth `D` (inverse-depth hypotheses).
    pub depth: usize,
    /// Rows `H`.
    pub height: usize,
    /// Columns `W`.
    pub width: usize,
}

impl Shape3d {
    /// A `channels × depth × height × width` volume.
    pub const fn new(channels: usize, depth: usize, height: usize, width: usize) -> Self {
        Self {
            channels,
            depth,
            height,
            width,
        }
    }

    /// Entries of one channel, `D·H·W`.
    pub const fn channel_len(&self) -> usize {
        self.depth * self.height * self.width
    }

    /// Entries of the volume, `C·D·H·W`.
    pub const fn len(&self) -> usize {
        self.channels * self.channel_len()
    }

    /// `true` when the volume has no entries.
    pub const fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// `Err` unless every size is at least 1 and `C·D·H·W` fits a `usize`.
    pub fn check(&self) -> Result<(), NnError> {
        checked_len(&[self.channels, self.depth, self.height, self.width]).map(|_| ())
    }
}

/// The product of `sizes`, `Err` when one is 0 or the product overflows.
fn checked_len(sizes: &[usize]) -> Result<usize, NnError> {
    let mut n = 1usize;
    for &s in sizes {
        if s == 0 {
            return Err(NnError::BadShape { what: "zero size" });
        }
        n = n.checked_mul(s).ok_or(NnError::BadShape {
            what: "size overflows",
        })?;
    }
    Ok(n)
}

/// The output size of a convolution along one axis:
/// `⌊(n + 2p − d·(k − 1) − 1)/s⌋ + 1`, `Err` when it is below 1.
pub fn conv_output_size(
    n: usize,
    kernel: usize,
    stride: usize,
    padding: usize,
    dilation: usize,
) -> Result<usize, NnError> {
    if kernel == 0 || stride == 0 || dilation == 0 {
        return Err(NnError::BadShape {
            what: "kernel, stride and dilation must be >= 1",
        });
    }
    let span = dilation * (kernel - 1) + 1;
    let padded = n + 2 * padding;
    if padded < span {
        return Err(NnError::BadShape {
            what: "input smaller than the kernel",
        });
    }
    Ok((padded - span) / stride + 1)
}

/// The output size of a transposed convolution along one axis:
/// `(n − 1)·s − 2p + k + output_padding`, `Err` when it is below 1.
pub fn deconv_output_size(
    n: usize,
    kernel: usize,
    stride: usize,
    padding: usize,
    output_padding: usize,
) -> Result<usize, NnError> {
    if n == 0 || kernel == 0 || stride == 0 {
        return Err(NnError::BadShape {
            what: "size, kernel and stride must be >= 1",
        });
    }
    let full = (n - 1) * stride + kernel + output_padding;
    if full <= 2 * padding {
        return Err(NnError::BadShape {
            what: "padding leaves no output",
        });
    }
    Ok(full - 2 * padding)
}

/// The range `lo..hi` of output positions `o` whose input position
/// `o·stride + offset` lies in `0..n` (`offset` = tap offset − padding),
/// clipped to `0..out`.
#[inline]
pub(crate) fn valid_range(n: usize, out: usize, stride: usize, offset: isize) -> (usize, usize) {
    let s = stride as isize;
    // o·s + offset ≥ 0  ⇔  o ≥ ⌈−offset/s⌉
    let lo = if offset >= 0 {
        0
    } else {
        (-offset + s - 1) / s
    };
    // o·s + offset ≤ n − 1  ⇔  o ≤ ⌊(n − 1 − offset)/s⌋
    let top = n as isize - 1 - offset;
    let hi = if top < 0 { 0 } else { top / s + 1 };
    let lo = (lo as usize).min(out);
    let hi = (hi as usize).min(out);
    (lo, hi.max(lo))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn output_sizes_match_pytorch() {
        // Conv2d(k=5, s=2, p=2) on 96 → 48; 3×3 s2 p1 on 64 → 32; dilation 4.
        assert_eq!(conv_output_size(96, 5, 2, 2, 1), Ok(48));
        assert_eq!(conv_output_size(64, 3, 2, 1, 1), Ok(32));
        assert_eq!(conv_output_size(33, 3, 2, 1, 1), Ok(17));
        assert_eq!(conv_output_size(40, 3, 1, 4, 4), Ok(40));
        assert!(conv_output_size(1, 5, 1, 0, 1).is_err());
        // ConvTranspose3d(k=3, s=2, p=1, output_padding=1) doubles.
        assert_eq!(deconv_output_size(7, 3, 2, 1, 1), Ok(14));
        assert_eq!(deconv_output_size(1, 3, 2, 1, 1), Ok(2));
    }

    #[test]
    fn valid_ranges_are_exact() {
        for n in 1..9usize {
            for s in 1..4usize {
                for off in -5isize..5 {
                    let out = 10;
                    let (lo, hi) = valid_range(n, out, s, off);
                    for o in 0..out {
                        let i = o as isize * s as isize + off;
                        let inside = i >= 0 && i < n as isize;
                        assert_eq!(inside, o >= lo && o < hi, "n {n} s {s} off {off} o {o}");
                    }
                }
            }
        }
    }

    #[test]
    fn shapes_check_sizes() {
        assert!(Shape2d::new(2, 3, 4).check().is_ok());
        assert!(Shape2d::new(0, 3, 4).check().is_err());
        assert!(Shape3d::new(usize::MAX, 2, 2, 2).check().is_err());
        assert_eq!(Shape3d::new(2, 3, 4, 5).len(), 120);
    }
}
