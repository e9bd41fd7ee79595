//! Single-page, single-channel float32 TIFF images (`W × H`), the layout of
//! the OmniMVS datasets' `omnidepth_gt_*/NNNNN.tiff` and of omnislam's depth
//! outputs.

use std::fs::File;
use std::io::{BufReader, BufWriter};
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

/// Reads the first page of a single-channel float TIFF (32-bit; 64-bit is
/// converted).
pub fn read_tiff_f32(path: &Path) -> Result<MapF32, TiffF32Error> {
    let p = path.display().to_string();
    let file = File::open(path).map_err(|source| TiffF32Error::Io {
        path: p.clone(),
        source,
    })?;
    let tiff_err = |source| TiffF32Error::Tiff {
        path: p.clone(),
        source,
    };
    let mut dec = tiff::decoder::Decoder::new(BufReader::new(file)).map_err(tiff_err)?;
    let (w, h) = dec.dimensions().map_err(tiff_err)?;
    let ct = dec.colortype().map_err(tiff_err)?;
    if !matches!(ct, tiff::ColorType::Gray(32) | tiff::ColorType::Gray(64)) {
        return Err(TiffF32Error::NotFloat {
            path: p,
            found: format!("{ct:?}"),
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
}
