//! Single-page, single-channel float32 TIFF images (`W × H`), the layout of
//! the OmniMVS datasets' `omnidepth_gt_*/NNNNN.tiff` and of omnislam's depth
//! outputs.

use std::fs::File;
use std::io::BufWriter;
use std::path::Path;

/// A `width × height` float map, row-major (`data[y·width + x]`).
#[derive(Clone, Debug, PartialEq)]
pub struct MapF32 {
    /// Number of columns.
    pub width: usize,
    /// Number of rows.
    pub height: usize,
    /// The values, row-major.
    pub data: Vec<f32>,
}

impl MapF32 {
    /// A map of `width × height` values all equal to `value`.
    pub fn filled(width: usize, height: usize, value: f32) -> Self {
        Self {
            width,
            height,
            data: vec![value; width * height],
        }
    }

    /// The value at `(x, y)`, `None` outside.
    pub fn get(&self, x: usize, y: usize) -> Option<f32> {
        if x < self.width && y < self.height {
            self.data.get(y * self.width + x).copied()
        } else {
            None
        }
    }
}

/// Errors of float TIFF I/O.
#[derive(Debug, thiserror::Error)]
pub enum TiffF32Error {
    /// The file could not be opened or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The OS error.
        source: std::io::Error,
    },
    /// The TIFF decoder or encoder failed.
    #[error("{path}: {source}")]
    Tiff {
        /// The file.
        path: String,
        /// The TIFF error.
        source: tiff::TiffError,
    },
    /// The image is not one channel of 32- or 64-bit floats.
    #[error("{path}: not a single-channel float TIFF ({found})")]
    NotFloat {
        /// The file.
        path: String,
        /// What it is instead.
        found: String,
    },
    /// The image is larger than the file could hold (see [`MAX_DECODE_RATIO`]).
    #[error("{path}: a {width}×{height} float image cannot be in {len} bytes")]
    Truncated {
        /// The file.
        path: String,
        /// Columns claimed.
        width: u32,
        /// Rows claimed.
        height: u32,
        /// Bytes of the file.
        len: u64,
    },
    /// The file's structure claims more than its bytes hold.
    #[error("{path}: {what}")]
    Malformed {
        /// The file.
        path: String,
        /// What is wrong.
        what: String,
    },
    /// The map's data length does not match its size.
    #[error("map of {width}×{height} holds {len} values")]
    BadSize {
        /// Columns.
        width: usize,
        /// Rows.
        height: usize,
        /// Values held.
        len: usize,
    },
}

/// The most bytes of samples one byte of a compressed TIFF strip can decode
/// to: LZW with 12-bit codes emits at most ~2 560 bytes per code of 1.5
/// bytes once its table is full of one repeated byte, Deflate at most 1 032;
/// PackBits 64. A file whose size times this cannot hold its image is
/// refused before the image buffer is allocated.
pub const MAX_DECODE_RATIO: u64 = 4096;

/// Reads the first page of a single-channel float TIFF (32-bit; 64-bit is
/// converted).
pub fn read_tiff_f32(path: &Path) -> Result<MapF32, TiffF32Error> {
    let p = path.display().to_string();
    let bytes = std::fs::read(path).map_err(|source| TiffF32Error::Io {
        path: p.clone(),
        source,
    })?;
    decode_tiff_f32(&bytes, &p)
}

/// The bytes of one value of TIFF field type `t` (unknown types count 1).
fn field_type_size(t: u16) -> u64 {
    match t {
        3 | 8 => 2,
        4 | 9 | 11 | 13 => 4,
        5 | 10 | 12 | 16..=18 => 8,
        _ => 1,
    }
}

/// Checks the first IFD of a TIFF (classic or BigTIFF) against the bytes:
/// the entries fit, and every entry's values (count × type size) fit the
/// file. The decoder allocates an entry's values from its count before
/// reading them, so a count the file cannot hold is refused here first.
fn check_first_ifd(bytes: &[u8]) -> Result<(), String> {
    let len = bytes.len() as u64;
    let little = match bytes.get(..2) {
        Some(b"II") => true,
        Some(b"MM") => false,
        _ => return Ok(()), // not a TIFF: the decoder says so
    };
    let at = |off: u64, n: usize| -> Result<u64, String> {
        let start = usize::try_from(off).map_err(|_| "offset beyond the file".to_string())?;
        let b = bytes
            .get(start..start.saturating_add(n))
            .filter(|b| b.len() == n)
            .ok_or_else(|| format!("the IFD runs past the end of the file ({len} bytes)"))?;
        let mut v = 0u64;
        for k in 0..n {
            let byte = if little { b[n - 1 - k] } else { b[k] };
            v = (v << 8) | u64::from(byte);
        }
        Ok(v)
    };
    let (big, ifd) = match at(2, 2)? {
        42 => (false, at(4, 4)?),
        43 => (true, at(8, 8)?),
        _ => return Ok(()),
    };
    let (count_bytes, entry_bytes, inline) = if big { (8, 20, 8) } else { (2, 12, 4) };
    let entries = at(ifd, count_bytes)?;
    let first = ifd.saturating_add(count_bytes as u64);
    if entries.saturating_mul(entry_bytes) > len.saturating_sub(first) {
        return Err(format!(
            "the first IFD claims {entries} entries; the file holds {len} bytes"
        ));
    }
    for e in 0..entries {
        let entry = first + e * entry_bytes;
        let t = at(entry + 2, 2)? as u16;
        let count = at(entry + 4, inline)?;
        let value_bytes = count.saturating_mul(field_type_size(t));
        if value_bytes > inline as u64 && value_bytes > len {
            return Err(format!(
                "tag {} claims {count} values; the file holds {len} bytes",
                at(entry, 2)?
            ));
        }
    }
    Ok(())
}

/// Decodes the bytes of a single-channel float TIFF; `path` names it in
/// errors. The first IFD's value counts and the image's size are checked
/// against the bytes before anything is allocated from them (uncompressed:
/// the samples must be in the file; compressed: at most
/// [`MAX_DECODE_RATIO`] times the file).
pub fn decode_tiff_f32(bytes: &[u8], path: &str) -> Result<MapF32, TiffF32Error> {
    let len = bytes.len() as u64;
    check_first_ifd(bytes).map_err(|what| TiffF32Error::Malformed {
        path: path.to_string(),
        what,
    })?;
    let reader = std::io::Cursor::new(bytes);
    let p = path.to_string();
    let tiff_err = |source| TiffF32Error::Tiff {
        path: p.clone(),
        source,
    };
    let mut limits = tiff::decoder::Limits::default();
    let most = usize::try_from(len.saturating_mul(MAX_DECODE_RATIO)).unwrap_or(usize::MAX);
    limits.decoding_buffer_size = limits.decoding_buffer_size.min(most.max(1 << 16));
    limits.intermediate_buffer_size = limits.intermediate_buffer_size.min(most.max(1 << 16));
    limits.ifd_value_size = limits
        .ifd_value_size
        .min(usize::try_from(len).unwrap_or(usize::MAX).max(1 << 12));
    let mut dec = tiff::decoder::Decoder::new(reader)
        .map_err(tiff_err)?
        .with_limits(limits);
    let (w, h) = dec.dimensions().map_err(tiff_err)?;
    let ct = dec.colortype().map_err(tiff_err)?;
    let sample_bytes = match ct {
        tiff::ColorType::Gray(32) => 4,
        tiff::ColorType::Gray(64) => 8,
        _ => {
            return Err(TiffF32Error::NotFloat {
                path: p,
                found: format!("{ct:?}"),
            })
        }
    };
    let compressed = dec
        .find_tag_unsigned::<u16>(tiff::tags::Tag::Compression)
        .map_err(tiff_err)?
        .is_some_and(|c| c != 1);
    let image_bytes = u64::from(w) * u64::from(h) * sample_bytes;
    let holds = if compressed {
        len.saturating_mul(MAX_DECODE_RATIO)
    } else {
        len
    };
    if image_bytes > holds {
        return Err(TiffF32Error::Truncated {
            path: p,
            width: w,
            height: h,
            len,
        });
    }
    let data = match dec.read_image().map_err(tiff_err)? {
        tiff::decoder::DecodingResult::F32(v) => v,
        tiff::decoder::DecodingResult::F64(v) => v.into_iter().map(|x| x as f32).collect(),
        _ => {
            return Err(TiffF32Error::NotFloat {
                path: p,
                found: format!("{ct:?} integer samples"),
            })
        }
    };
    let (width, height) = (w as usize, h as usize);
    if data.len() != width * height {
        return Err(TiffF32Error::BadSize {
            width,
            height,
            len: data.len(),
        });
    }
    Ok(MapF32 {
        width,
        height,
        data,
    })
}

/// Writes `map` as an uncompressed single-page float32 grey TIFF.
pub fn write_tiff_f32(path: &Path, map: &MapF32) -> Result<(), TiffF32Error> {
    if map.data.len() != map.width * map.height {
        return Err(TiffF32Error::BadSize {
            width: map.width,
            height: map.height,
            len: map.data.len(),
        });
    }
    let p = path.display().to_string();
    let file = File::create(path).map_err(|source| TiffF32Error::Io {
        path: p.clone(),
        source,
    })?;
    let tiff_err = |source| TiffF32Error::Tiff {
        path: p.clone(),
        source,
    };
    let mut enc = tiff::encoder::TiffEncoder::new(BufWriter::new(file)).map_err(tiff_err)?;
    enc.write_image::<tiff::encoder::colortype::Gray32Float>(
        map.width as u32,
        map.height as u32,
        &map.data,
    )
    .map_err(tiff_err)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_keeps_bits_and_nan() {
        let dir = std::env::temp_dir().join(format!("omnislam-tiff-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("m.tiff");
        let mut m = MapF32::filled(7, 3, 0.0);
        for (i, v) in m.data.iter_mut().enumerate() {
            *v = i as f32 * 0.37 - 2.0;
        }
        m.data[4] = f32::NAN;
        write_tiff_f32(&path, &m).unwrap();
        let r = read_tiff_f32(&path).unwrap();
        assert_eq!((r.width, r.height), (7, 3));
        for (a, b) in m.data.iter().zip(&r.data) {
            assert!(a.to_bits() == b.to_bits());
        }
        assert!(read_tiff_f32(&dir.join("missing.tiff")).is_err());
        std::fs::remove_dir_all(&dir).ok();
    }

    fn written(map: &MapF32) -> Vec<u8> {
        let dir = std::env::temp_dir().join(format!("omnislam-tiff-b-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("m.tiff");
        write_tiff_f32(&path, map).unwrap();
        let bytes = std::fs::read(&path).unwrap();
        std::fs::remove_dir_all(&dir).ok();
        bytes
    }

    /// Found by fuzzing (`fuzz/regressions/tiff-f32/ifd_count_*`): a tag
    /// claiming millions of values made the decoder allocate up to 256 MiB
    /// for a file of 263 bytes before reading them.
    #[test]
    fn a_tag_count_beyond_the_file_is_refused_before_decoding() {
        let mut bytes = written(&MapF32::filled(3, 2, 1.5));
        assert_eq!(
            decode_tiff_f32(&bytes, "m.tiff").unwrap().data,
            vec![1.5; 6]
        );
        assert_eq!(&bytes[..4], b"II*\0");
        let ifd = u32::from_le_bytes([bytes[4], bytes[5], bytes[6], bytes[7]]) as usize;
        // Entry 0's count (bytes 4..8 of the entry) to 2^28, its type to LONG.
        let entry = ifd + 2;
        bytes[entry + 2..entry + 4].copy_from_slice(&4u16.to_le_bytes());
        bytes[entry + 4..entry + 8].copy_from_slice(&(1u32 << 28).to_le_bytes());
        let e = decode_tiff_f32(&bytes, "m.tiff").unwrap_err();
        assert!(matches!(e, TiffF32Error::Malformed { .. }), "{e}");
    }

    /// An uncompressed image larger than its file is refused before its
    /// buffer is allocated.
    #[test]
    fn an_image_larger_than_its_file_is_refused() {
        let bytes = written(&MapF32::filled(3, 2, 1.5));
        let ifd = u32::from_le_bytes([bytes[4], bytes[5], bytes[6], bytes[7]]) as usize;
        let n = u16::from_le_bytes([bytes[ifd], bytes[ifd + 1]]) as usize;
        let mut big = bytes.clone();
        for k in 0..n {
            let e = ifd + 2 + 12 * k;
            let tag = u16::from_le_bytes([big[e], big[e + 1]]);
            if tag == 256 || tag == 257 {
                // ImageWidth / ImageLength, SHORT or LONG inline.
                big[e + 8..e + 12].copy_from_slice(&[0x30, 0x75, 0, 0]);
            }
        }
        let e = decode_tiff_f32(&big, "m.tiff").unwrap_err();
        assert!(matches!(e, TiffF32Error::Truncated { .. }), "{e}");
    }
}
