//! Pixel-format conversions to 8-bit grey: GREY is used as is (a strided
//! view), Y16 keeps the high byte of each little-endian sample, YUYV keeps
//! the luma bytes.

use super::abi;

/// A pixel format the board layer turns into 8-bit grey.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum PixelFormat {
    /// `GREY`: 8 bits per pixel; no conversion.
    Grey,
    /// `Y16`: 16 bits per pixel, little-endian; converted to its high byte.
    Y16,
    /// `YUYV`: 4:2:2 `Y0 U Y1 V`; converted to its luma.
    Yuyv,
}

impl PixelFormat {
    /// The format of a FourCC code, if supported.
    pub fn from_fourcc(code: u32) -> Option<Self> {
        match code {
            abi::PIX_FMT_GREY => Some(Self::Grey),
            abi::PIX_FMT_Y16 => Some(Self::Y16),
            abi::PIX_FMT_YUYV => Some(Self::Yuyv),
            _ => None,
        }
    }

    /// The FourCC code.
    pub fn fourcc(self) -> u32 {
        match self {
            Self::Grey => abi::PIX_FMT_GREY,
            Self::Y16 => abi::PIX_FMT_Y16,
            Self::Yuyv => abi::PIX_FMT_YUYV,
        }
    }

    /// Parses `GREY`, `Y16` or `YUYV` (case-insensitive).
    pub fn parse(name: &str) -> Option<Self> {
        match name.trim().to_ascii_uppercase().as_str() {
            "GREY" | "GRAY" | "Y8" => Some(Self::Grey),
            "Y16" => Some(Self::Y16),
            "YUYV" => Some(Self::Yuyv),
            _ => None,
        }
    }

    /// Bytes per pixel of the source format.
    pub fn bytes_per_pixel(self) -> usize {
        match self {
            Self::Grey => 1,
            Self::Y16 | Self::Yuyv => 2,
        }
    }

    /// True when the grey image is the source buffer itself (no copy).
    pub fn is_zero_copy(self) -> bool {
        self == Self::Grey
    }
}

/// Why a buffer could not be converted. The strided buffer is the source of
/// [`to_grey`] and the destination of [`from_grey`]; the packed grey buffer
/// the other side.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum ConvertError {
    /// The strided source holds fewer bytes than `stride·(height−1) + width·bpp`.
    #[error("source buffer too small: {needed} bytes needed, {got} given")]
    SourceTooSmall {
        /// Bytes needed.
        needed: usize,
        /// Bytes given.
        got: usize,
    },
    /// The stride is smaller than a row.
    #[error("stride {stride} smaller than a row of {row} bytes")]
    StrideTooSmall {
        /// Stride in bytes.
        stride: usize,
        /// Row length in bytes.
        row: usize,
    },
    /// The packed grey destination is not `width·height` bytes.
    #[error("destination holds {got} bytes, {needed} needed")]
    DestinationSize {
        /// Bytes needed.
        needed: usize,
        /// Bytes given.
        got: usize,
    },
    /// The packed grey source is not `width·height` bytes.
    #[error("source holds {got} bytes, {needed} needed")]
    SourceSize {
        /// Bytes needed.
        needed: usize,
        /// Bytes given.
        got: usize,
    },
    /// The frame's byte count does not fit in `usize` (a 32-bit board with
    /// a driver reporting a huge stride or size).
    #[error("a {width}×{height} frame with stride {stride} overflows the address space")]
    TooLarge {
        /// Width in pixels.
        width: usize,
        /// Height in rows.
        height: usize,
        /// Stride in bytes.
        stride: usize,
    },
    /// The strided destination holds fewer bytes than
    /// `stride·(height−1) + width·bpp`.
    #[error("destination buffer too small: {needed} bytes needed, {got} given")]
    DestinationTooSmall {
        /// Bytes needed.
        needed: usize,
        /// Bytes given.
        got: usize,
    },
}

/// The layout of a strided `width × height` frame of a pixel format.
struct StridedLayout {
    /// Bytes of one row's pixels (`width·bpp`).
    row: usize,
    /// Bytes the buffer must hold at least: `stride·(height−1) + row`.
    needed: usize,
}

/// The one layout check of both conversions: the stride holds a row, and the
/// bytes a strided buffer of that frame must hold.
fn strided_layout(
    format: PixelFormat,
    width: usize,
    height: usize,
    stride: usize,
) -> Result<StridedLayout, ConvertError> {
    let too_large = ConvertError::TooLarge {
        width,
        height,
        stride,
    };
    let row = width
        .checked_mul(format.bytes_per_pixel())
        .ok_or(too_large)?;
    if stride < row {
        return Err(ConvertError::StrideTooSmall { stride, row });
    }
    width.checked_mul(height).ok_or(too_large)?;
    let needed = if height == 0 {
        0
    } else {
        stride
            .checked_mul(height - 1)
            .and_then(|n| n.checked_add(row))
            .ok_or(too_large)?
    };
    Ok(StridedLayout { row, needed })
}

/// Converts a `width × height` frame of `format` whose rows are `stride`
/// bytes apart into the tightly packed 8-bit grey `dst` (`width·height`
/// bytes). For [`PixelFormat::Grey`] this is a row copy.
pub fn to_grey(
    format: PixelFormat,
    src: &[u8],
    width: usize,
    height: usize,
    stride: usize,
    dst: &mut [u8],
) -> Result<(), ConvertError> {
    let StridedLayout { row, needed } = strided_layout(format, width, height, stride)?;
    if src.len() < needed {
        return Err(ConvertError::SourceTooSmall {
            needed,
            got: src.len(),
        });
    }
    if dst.len() != width * height {
        return Err(ConvertError::DestinationSize {
            needed: width * height,
            got: dst.len(),
        });
    }
    if width == 0 {
        return Ok(());
    }
    for (r, out) in dst.chunks_exact_mut(width).enumerate() {
        let line = &src[r * stride..r * stride + row];
        match format {
            PixelFormat::Grey => out.copy_from_slice(line),
            // Both take the second byte of each pair: Y16's high byte (LE),
            // and for YUYV the first byte of each pair (luma).
            PixelFormat::Y16 => {
                for (o, px) in out.iter_mut().zip(line.chunks_exact(2)) {
                    *o = px[1];
                }
            }
            PixelFormat::Yuyv => {
                for (o, px) in out.iter_mut().zip(line.chunks_exact(2)) {
                    *o = px[0];
                }
            }
        }
    }
    Ok(())
}

/// Writes a packed 8-bit grey image into a `format` buffer (the inverse of
/// [`to_grey`]; chroma set to 128, Y16's low byte replicated from the high
/// byte). Used to feed output nodes in tests.
pub fn from_grey(
    format: PixelFormat,
    grey: &[u8],
    width: usize,
    height: usize,
    stride: usize,
    dst: &mut [u8],
) -> Result<(), ConvertError> {
    let StridedLayout { row, needed } = strided_layout(format, width, height, stride)?;
    if grey.len() != width * height {
        return Err(ConvertError::SourceSize {
            needed: width * height,
            got: grey.len(),
        });
    }
    if dst.len() < needed {
        return Err(ConvertError::DestinationTooSmall {
            needed,
            got: dst.len(),
        });
    }
    if width == 0 {
        return Ok(());
    }
    for (r, g) in grey.chunks_exact(width).enumerate() {
        let line = &mut dst[r * stride..r * stride + row];
        match format {
            PixelFormat::Grey => line.copy_from_slice(g),
            PixelFormat::Y16 => {
                for (px, &v) in line.chunks_exact_mut(2).zip(g) {
                    px[0] = v;
                    px[1] = v;
                }
            }
            PixelFormat::Yuyv => {
                for (px, &v) in line.chunks_exact_mut(2).zip(g) {
                    px[0] = v;
                    px[1] = 128;
                }
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Sizes whose byte counts overflow `usize` (as a 32-bit board can see
    /// from a driver) are typed errors, not wrapped arithmetic.
    #[test]
    fn sizes_overflowing_the_address_space_are_refused() {
        let mut dst = [0u8; 4];
        for (w, h, stride) in [
            (usize::MAX, 2, usize::MAX),
            (2, 2, usize::MAX),
            (usize::MAX / 2, 3, usize::MAX),
        ] {
            for f in [PixelFormat::Grey, PixelFormat::Y16, PixelFormat::Yuyv] {
                let r = to_grey(f, &[0; 16], w, h, stride, &mut dst);
                assert!(
                    matches!(r, Err(ConvertError::TooLarge { .. })),
                    "{f:?} {w}×{h}/{stride}: {r:?}"
                );
                let r = from_grey(f, &[0; 4], w, h, stride, &mut dst);
                assert!(
                    matches!(r, Err(ConvertError::TooLarge { .. })),
                    "{f:?} {w}×{h}/{stride}: {r:?}"
                );
            }
        }
    }

    #[test]
    fn yuyv_keeps_luma_and_skips_row_padding() {
        // 2×2 YUYV, stride 6 (2 bytes of padding per row).
        let src = [10, 99, 20, 98, 0xee, 0xee, 30, 97, 40, 96, 0xee, 0xee];
        let mut dst = [0u8; 4];
        to_grey(PixelFormat::Yuyv, &src, 2, 2, 6, &mut dst).unwrap();
        assert_eq!(dst, [10, 20, 30, 40]);
    }

    #[test]
    fn y16_keeps_high_byte() {
        let vals: [u16; 3] = [0x0000, 0x80ff, 0xff00];
        let src: Vec<u8> = vals.iter().flat_map(|v| v.to_le_bytes()).collect();
        let mut dst = [0u8; 3];
        to_grey(PixelFormat::Y16, &src, 3, 1, 6, &mut dst).unwrap();
        assert_eq!(dst, [0x00, 0x80, 0xff]);
    }

    #[test]
    fn grey_round_trips_through_every_format() {
        let grey: Vec<u8> = (0..12u8).map(|v| v * 21).collect();
        for f in [PixelFormat::Grey, PixelFormat::Y16, PixelFormat::Yuyv] {
            let stride = 4 * f.bytes_per_pixel() + 3;
            let mut buf = vec![0u8; stride * 3];
            from_grey(f, &grey, 4, 3, stride, &mut buf).unwrap();
            let mut back = vec![0u8; 12];
            to_grey(f, &buf, 4, 3, stride, &mut back).unwrap();
            assert_eq!(back, grey, "{f:?}");
        }
    }

    #[test]
    fn to_grey_reports_each_buffer_error() {
        let mut dst = [0u8; 4];
        assert_eq!(
            to_grey(PixelFormat::Yuyv, &[0; 7], 2, 2, 4, &mut dst),
            Err(ConvertError::SourceTooSmall { needed: 8, got: 7 })
        );
        assert_eq!(
            to_grey(PixelFormat::Yuyv, &[0; 8], 2, 2, 3, &mut dst),
            Err(ConvertError::StrideTooSmall { stride: 3, row: 4 })
        );
        assert_eq!(
            to_grey(PixelFormat::Grey, &[0; 8], 2, 2, 2, &mut dst[..3]),
            Err(ConvertError::DestinationSize { needed: 4, got: 3 })
        );
    }

    #[test]
    fn from_grey_reports_each_buffer_error() {
        let grey = [0u8; 4];
        let mut dst = [0u8; 8];
        // A short strided destination is the destination's error, not the source's.
        assert_eq!(
            from_grey(PixelFormat::Yuyv, &grey, 2, 2, 4, &mut dst[..7]),
            Err(ConvertError::DestinationTooSmall { needed: 8, got: 7 })
        );
        assert_eq!(
            from_grey(PixelFormat::Yuyv, &grey, 2, 2, 3, &mut dst),
            Err(ConvertError::StrideTooSmall { stride: 3, row: 4 })
        );
        assert_eq!(
            from_grey(PixelFormat::Grey, &grey[..3], 2, 2, 2, &mut dst),
            Err(ConvertError::SourceSize { needed: 4, got: 3 })
        );
        assert_eq!(
            from_grey(PixelFormat::Grey, &[0; 5], 2, 2, 2, &mut dst),
            Err(ConvertError::SourceSize { needed: 4, got: 5 })
        );
    }

    #[test]
    fn fourcc_round_trip() {
        for f in [PixelFormat::Grey, PixelFormat::Y16, PixelFormat::Yuyv] {
            assert_eq!(PixelFormat::from_fourcc(f.fourcc()), Some(f));
        }
        assert_eq!(PixelFormat::parse("yuyv"), Some(PixelFormat::Yuyv));
        assert_eq!(PixelFormat::parse("MJPG"), None);
    }
}
