//! Reading and writing safetensors files, the networks' weights format.
//!
//! The format (<https://github.com/huggingface/safetensors>): an 8-byte
//! little-endian header length `n`, `n` bytes of JSON mapping each tensor's
//! name to `{"dtype", "shape", "data_offsets": [begin, end]}` (offsets into
//! the data that follows the header) plus an optional `"__metadata__"`
//! object of strings, then the tensors' little-endian bytes.
//!
//! A small reader of our own rather than the `safetensors` crate: the
//! format is those three fields, `serde_json` is already a dependency, and
//! the loader only needs `F32`, `F16` and `U8`.

use std::collections::BTreeMap;
use std::path::Path;

/// Why a safetensors file could not be read or written.
#[derive(Debug, thiserror::Error)]
pub enum SafetensorsError {
    /// Reading or writing the file failed.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The bytes are not a valid safetensors file.
    #[error("not a safetensors file: {0}")]
    Format(String),
    /// A tensor the caller asked for is missing.
    #[error("tensor `{0}` is missing")]
    Missing(String),
    /// A tensor has a dtype the caller cannot take.
    #[error("tensor `{name}` is {dtype}, wanted {wanted}")]
    Dtype {
        /// The tensor.
        name: String,
        /// Its dtype.
        dtype: String,
        /// The dtypes the caller takes.
        wanted: &'static str,
    },
}

/// One tensor's entry in the header.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct TensorInfo {
    /// `F32`, `F16`, `U8`, …
    pub dtype: String,
    /// The shape, outermost first.
    pub shape: Vec<usize>,
    /// Byte range in the data section.
    pub range: std::ops::Range<usize>,
}

impl TensorInfo {
    /// Entries, the product of the shape.
    pub fn len(&self) -> usize {
        self.shape.iter().product()
    }

    /// `true` for a tensor with no entries.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// A safetensors file held in memory.
#[derive(Clone, Debug)]
pub struct Safetensors {
    tensors: BTreeMap<String, TensorInfo>,
    metadata: BTreeMap<String, String>,
    data: Vec<u8>,
}

fn dtype_size(dtype: &str) -> Option<usize> {
    Some(match dtype {
        "F64" | "I64" | "U64" => 8,
        "F32" | "I32" | "U32" => 4,
        "F16" | "BF16" | "I16" | "U16" => 2,
        "U8" | "I8" | "BOOL" => 1,
        _ => return None,
    })
}

impl Safetensors {
    /// Reads and parses the file at `path`.
    pub fn read(path: &Path) -> Result<Self, SafetensorsError> {
        let bytes = std::fs::read(path).map_err(|source| SafetensorsError::Io {
            path: path.display().to_string(),
            source,
        })?;
        Self::parse(bytes)
    }

    /// Parses a whole file's bytes.
    pub fn parse(bytes: Vec<u8>) -> Result<Self, SafetensorsError> {
        let bad = |m: &str| SafetensorsError::Format(m.to_owned());
        let n = bytes
            .get(..8)
            .map(|b| u64::from_le_bytes(b.try_into().unwrap_or([0; 8])))
            .ok_or_else(|| bad("shorter than its 8-byte header length"))?;
        let n = usize::try_from(n).map_err(|_| bad("header length overflows"))?;
        let end = n
            .checked_add(8)
            .ok_or_else(|| bad("header length overflows"))?;
        let header = bytes
            .get(8..end)
            .ok_or_else(|| bad("header longer than the file"))?;
        let json: serde_json::Value = serde_json::from_slice(header)
            .map_err(|e| SafetensorsError::Format(format!("header JSON: {e}")))?;
        let obj = json
            .as_object()
            .ok_or_else(|| bad("header is not a JSON object"))?;
        let data = bytes[end..].to_vec();
        let mut tensors = BTreeMap::new();
        let mut metadata = BTreeMap::new();
        for (name, v) in obj {
            if name == "__metadata__" {
                for (k, s) in v
                    .as_object()
                    .ok_or_else(|| bad("__metadata__ not an object"))?
                {
                    let s = s
                        .as_str()
                        .ok_or_else(|| bad("__metadata__ values must be strings"))?;
                    metadata.insert(k.clone(), s.to_owned());
                }
                continue;
            }
            let fmt = |m: &str| SafetensorsError::Format(format!("tensor `{name}`: {m}"));
            let dtype = v["dtype"]
                .as_str()
                .ok_or_else(|| fmt("no dtype"))?
                .to_owned();
            let size = dtype_size(&dtype).ok_or_else(|| fmt("unknown dtype"))?;
            let shape: Vec<usize> = v["shape"]
                .as_array()
                .ok_or_else(|| fmt("no shape"))?
                .iter()
                .map(|d| d.as_u64().and_then(|d| usize::try_from(d).ok()))
                .collect::<Option<_>>()
                .ok_or_else(|| fmt("bad shape"))?;
            let offs = v["data_offsets"]
                .as_array()
                .filter(|a| a.len() == 2)
                .ok_or_else(|| fmt("no data_offsets"))?;
            let (Some(b), Some(e)) = (offs[0].as_u64(), offs[1].as_u64()) else {
                return Err(fmt("bad data_offsets"));
            };
            let (b, e) = (b as usize, e as usize);
            let len = shape
                .iter()
                .try_fold(size, |a, &d| a.checked_mul(d))
                .ok_or_else(|| fmt("size overflows"))?;
            if e < b || e - b != len || e > data.len() {
                return Err(fmt("data_offsets do not fit its shape or the file"));
            }
            tensors.insert(
                name.clone(),
                TensorInfo {
                    dtype,
                    shape,
                    range: b..e,
                },
            );
        }
        Ok(Self {
            tensors,
            metadata,
            data,
        })
    }

    /// The tensors' names and entries, sorted by name.
    pub fn tensors(&self) -> &BTreeMap<String, TensorInfo> {
        &self.tensors
    }

    /// The `__metadata__` strings.
    pub fn metadata(&self) -> &BTreeMap<String, String> {
        &self.metadata
    }

    /// The entry of `name`.
    pub fn info(&self, name: &str) -> Result<&TensorInfo, SafetensorsError> {
        self.tensors
            .get(name)
            .ok_or_else(|| SafetensorsError::Missing(name.to_owned()))
    }

    /// Tensor `name` as `f32` (from `F32` or `F16`).
    pub fn f32s(&self, name: &str) -> Result<Vec<f32>, SafetensorsError> {
        let info = self.info(name)?;
        let bytes = &self.data[info.range.clone()];
        match info.dtype.as_str() {
            "F32" => Ok(bytes
                .chunks_exact(4)
                .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
                .collect()),
            "F16" => Ok(bytes
                .chunks_exact(2)
                .map(|b| f16_to_f32(u16::from_le_bytes([b[0], b[1]])))
                .collect()),
            other => Err(SafetensorsError::Dtype {
                name: name.to_owned(),
                dtype: other.to_owned(),
                wanted: "F32 or F16",
            }),
        }
    }

    /// Tensor `name` as bytes (`U8`).
    pub fn u8s(&self, name: &str) -> Result<&[u8], SafetensorsError> {
        let info = self.info(name)?;
        if info.dtype != "U8" {
            return Err(SafetensorsError::Dtype {
                name: name.to_owned(),
                dtype: info.dtype.clone(),
                wanted: "U8",
            });
        }
        Ok(&self.data[info.range.clone()])
    }
}

/// IEEE half to single precision (exact: every half is a float).
pub fn f16_to_f32(h: u16) -> f32 {
    let sign = u32::from(h >> 15) << 31;
    let exp = u32::from((h >> 10) & 0x1f);
    let man = u32::from(h & 0x3ff);
    let bits = match (exp, man) {
        (0, 0) => sign,
        (0, m) => {
            // Subnormal: m·2⁻²⁴.
            let v = m as f32 * f32::from_bits(0x3380_0000);
            return if sign != 0 { -v } else { v };
        }
        (31, 0) => sign | 0x7f80_0000,
        (31, m) => sign | 0x7fc0_0000 | (m << 13),
        (e, m) => sign | ((e + 112) << 23) | (m << 13),
    };
    f32::from_bits(bits)
}

/// Writes `tensors` (name, shape, `f32` entries) and `metadata` to `path`
/// as a safetensors file of `F32` tensors.
pub fn write_f32(
    path: &Path,
    tensors: &[(String, Vec<usize>, &[f32])],
    metadata: &BTreeMap<String, String>,
) -> Result<(), SafetensorsError> {
    let mut header = serde_json::Map::new();
    if !metadata.is_empty() {
        header.insert("__metadata__".into(), serde_json::json!(metadata));
    }
    let mut offset = 0usize;
    for (name, shape, data) in tensors {
        if shape.iter().product::<usize>() != data.len() {
            return Err(SafetensorsError::Format(format!(
                "tensor `{name}`: shape {shape:?} does not hold {} entries",
                data.len()
            )));
        }
        let end = offset + 4 * data.len();
        header.insert(
            name.clone(),
            serde_json::json!({"dtype": "F32", "shape": shape, "data_offsets": [offset, end]}),
        );
        offset = end;
    }
    let mut json = serde_json::to_vec(&serde_json::Value::Object(header))
        .map_err(|e| SafetensorsError::Format(e.to_string()))?;
    while json.len() % 8 != 0 {
        json.push(b' ');
    }
    let mut bytes = Vec::with_capacity(8 + json.len() + offset);
    bytes.extend_from_slice(&(json.len() as u64).to_le_bytes());
    bytes.extend_from_slice(&json);
    for (_, _, data) in tensors {
        for v in *data {
            bytes.extend_from_slice(&v.to_le_bytes());
        }
    }
    std::fs::write(path, bytes).map_err(|source| SafetensorsError::Io {
        path: path.display().to_string(),
        source,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_and_errors() {
        let dir = std::env::temp_dir().join(format!("omnislam-st-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("t.safetensors");
        let a = [1.0f32, -2.5, 3.25, 0.0, 7.0, -1e-3];
        let b = [42.0f32];
        let meta = BTreeMap::from([("format".to_owned(), "x".to_owned())]);
        write_f32(
            &path,
            &[
                ("a".into(), vec![2, 3], &a[..]),
                ("b.c".into(), vec![1], &b[..]),
            ],
            &meta,
        )
        .unwrap();
        let st = Safetensors::read(&path).unwrap();
        assert_eq!(st.f32s("a").unwrap(), a);
        assert_eq!(st.info("a").unwrap().shape, vec![2, 3]);
        assert_eq!(st.f32s("b.c").unwrap(), b);
        assert_eq!(st.metadata()["format"], "x");
        assert!(matches!(st.f32s("z"), Err(SafetensorsError::Missing(_))));
        assert!(matches!(st.u8s("a"), Err(SafetensorsError::Dtype { .. })));
        // Truncated data section.
        let mut bytes = std::fs::read(&path).unwrap();
        bytes.truncate(bytes.len() - 1);
        assert!(Safetensors::parse(bytes).is_err());
        assert!(Safetensors::parse(vec![1, 2, 3]).is_err());
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn halves_convert_exactly() {
        assert_eq!(f16_to_f32(0x3c00), 1.0);
        assert_eq!(f16_to_f32(0xc000), -2.0);
        assert_eq!(f16_to_f32(0x3555), 0.333_251_95);
        assert_eq!(f16_to_f32(0x0001), 5.960_464_5e-8);
        assert_eq!(f16_to_f32(0x7bff), 65504.0);
        assert!(f16_to_f32(0x7c00).is_infinite());
        assert!(f16_to_f32(0x7e00).is_nan());
    }
}
