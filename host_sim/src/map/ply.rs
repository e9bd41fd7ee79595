//! PLY meshes: binary little-endian export, and a reader for ASCII and
//! binary little-endian files (vertex positions, optional normals, faces).

use std::io::{BufRead, Write};
use std::path::Path;

/// A triangle mesh in the world frame (metres).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Mesh {
    /// Vertex positions.
    pub vertices: Vec<[f32; 3]>,
    /// Unit vertex normals (same length as `vertices`, or empty).
    pub normals: Vec<[f32; 3]>,
    /// Triangles as vertex indices.
    pub triangles: Vec<[u32; 3]>,
}

/// Errors of PLY I/O.
#[derive(Debug, thiserror::Error)]
pub enum PlyError {
    /// Reading or writing failed.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The OS error.
        source: std::io::Error,
    },
    /// The file is not a PLY this reader understands.
    #[error("{path}: {what}")]
    Format {
        /// The file.
        path: String,
        /// What is wrong.
        what: String,
    },
}

/// The bytes of `mesh` as a binary little-endian PLY: `vertex` with float
/// `x y z` (and `nx ny nz` when the mesh has normals), `face` with a
/// `uchar`-counted `int` list `vertex_indices`.
pub fn ply_bytes(mesh: &Mesh) -> Vec<u8> {
    let with_normals = !mesh.normals.is_empty() && mesh.normals.len() == mesh.vertices.len();
    let mut out = Vec::with_capacity(256 + mesh.vertices.len() * 24 + mesh.triangles.len() * 13);
    let mut header = String::from(
        "ply\nformat binary_little_endian 1.0\ncomment omnislam TSDF mesh (metres, world frame)\n",
    );
    header.push_str(&format!("element vertex {}\n", mesh.vertices.len()));
    header.push_str("property float x\nproperty float y\nproperty float z\n");
    if with_normals {
        header.push_str("property float nx\nproperty float ny\nproperty float nz\n");
    }
    header.push_str(&format!("element face {}\n", mesh.triangles.len()));
    header.push_str("property list uchar int vertex_indices\nend_header\n");
    out.extend_from_slice(header.as_bytes());
    for (i, v) in mesh.vertices.iter().enumerate() {
        for c in v {
            out.extend_from_slice(&c.to_le_bytes());
        }
        if with_normals {
            for c in &mesh.normals[i] {
                out.extend_from_slice(&c.to_le_bytes());
            }
        }
    }
    for t in &mesh.triangles {
        out.push(3);
        for &i in t {
            out.extend_from_slice(&(i as i32).to_le_bytes());
        }
    }
    out
}

/// Writes `mesh` to `path` as binary little-endian PLY (see [`ply_bytes`]).
pub fn write_ply(path: &Path, mesh: &Mesh) -> Result<(), PlyError> {
    let p = path.display().to_string();
    let mut f = std::fs::File::create(path).map_err(|source| PlyError::Io {
        path: p.clone(),
        source,
    })?;
    f.write_all(&ply_bytes(mesh))
        .map_err(|source| PlyError::Io { path: p, source })
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum Scalar {
    I8,
    U8,
    I16,
    U16,
    I32,
    U32,
    F32,
    F64,
}

impl Scalar {
    fn parse(s: &str) -> Option<Self> {
        Some(match s {
            "char" | "int8" => Scalar::I8,
            "uchar" | "uint8" => Scalar::U8,
            "short" | "int16" => Scalar::I16,
            "ushort" | "uint16" => Scalar::U16,
            "int" | "int32" => Scalar::I32,
            "uint" | "uint32" => Scalar::U32,
            "float" | "float32" => Scalar::F32,
            "double" | "float64" => Scalar::F64,
            _ => return None,
        })
    }

    fn size(self) -> usize {
        match self {
            Scalar::I8 | Scalar::U8 => 1,
            Scalar::I16 | Scalar::U16 => 2,
            Scalar::I32 | Scalar::U32 | Scalar::F32 => 4,
            Scalar::F64 => 8,
        }
    }

    fn read_le(self, b: &[u8]) -> f64 {
        match self {
            Scalar::I8 => b[0] as i8 as f64,
            Scalar::U8 => b[0] as f64,
            Scalar::I16 => i16::from_le_bytes([b[0], b[1]]) as f64,
            Scalar::U16 => u16::from_le_bytes([b[0], b[1]]) as f64,
            Scalar::I32 => i32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64,
            Scalar::U32 => u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64,
            Scalar::F32 => f32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64,
            Scalar::F64 => f64::from_le_bytes([b[0], b[1], b[2], b[3], b[4], b[5], b[6], b[7]]),
        }
    }
}

#[derive(Clone, Debug)]
enum Property {
    Scalar(String, Scalar),
    List(String, Scalar, Scalar),
}

#[derive(Clone, Debug)]
struct Element {
    name: String,
    count: usize,
    props: Vec<Property>,
}

/// Refuses element counts the data cannot hold: in a binary body every item
/// takes at least the bytes of its scalars and list counts, in an ASCII body
/// at least one token per property.
fn check_counts(elements: &[Element], body: &[u8], binary: bool) -> Result<(), String> {
    let available = if binary {
        body.len()
    } else {
        body.split(|b| b.is_ascii_whitespace())
            .filter(|t| !t.is_empty())
            .count()
    };
    let mut needed = 0usize;
    for el in elements {
        let per_item: usize = el
            .props
            .iter()
            .map(|p| match (p, binary) {
                (Property::Scalar(_, t) | Property::List(_, t, _), true) => t.size(),
                (_, false) => 1,
            })
            .sum();
        let unit = if binary { "bytes" } else { "values" };
        needed = el
            .count
            .checked_mul(per_item)
            .and_then(|n| n.checked_add(needed))
            .filter(|&n| n <= available)
            .ok_or_else(|| {
                format!(
                    "element {} claims {} items of at least {per_item} {unit} each, \
                     but the data holds only {available} {unit}",
                    el.name, el.count
                )
            })?;
    }
    Ok(())
}

/// Reads a PLY file (ASCII or binary little-endian): positions `x y z`,
/// normals `nx ny nz` when present, and faces from the `face` element's
/// list (`vertex_indices` or `vertex_index`; polygons are fanned into
/// triangles). Other elements and properties are skipped. Errors: a count
/// the data cannot hold (see the element checks), a `vertex` element
/// without `x y z`, a vertex coordinate that is NaN or infinite as float32,
/// a face index out of range.
pub fn read_ply(path: &Path) -> Result<Mesh, PlyError> {
    let p = path.display().to_string();
    let bytes = std::fs::read(path).map_err(|source| PlyError::Io {
        path: p.clone(),
        source,
    })?;
    parse_ply(&bytes).map_err(|what| PlyError::Format { path: p, what })
}

/// Parses PLY bytes (see [`read_ply`]).
pub fn parse_ply(bytes: &[u8]) -> Result<Mesh, String> {
    let mut cur = std::io::Cursor::new(bytes);
    let mut line = String::new();
    let mut read_line = |cur: &mut std::io::Cursor<&[u8]>| -> Result<String, String> {
        line.clear();
        cur.read_line(&mut line).map_err(|e| e.to_string())?;
        if line.is_empty() {
            return Err("unexpected end of header".into());
        }
        Ok(line.trim().to_string())
    };
    if read_line(&mut cur)? != "ply" {
        return Err("not a PLY file".into());
    }
    let mut binary = None;
    let mut elements: Vec<Element> = Vec::new();
    loop {
        let l = read_line(&mut cur)?;
        let w: Vec<&str> = l.split_whitespace().collect();
        match w.first().copied() {
            Some("format") => {
                binary = Some(match w.get(1).copied() {
                    Some("ascii") => false,
                    Some("binary_little_endian") => true,
                    other => return Err(format!("unsupported PLY format {other:?}")),
                })
            }
            Some("element") => {
                let name = w.get(1).ok_or("element without name")?.to_string();
                let count = w
                    .get(2)
                    .and_then(|c| c.parse().ok())
                    .ok_or("element without count")?;
                elements.push(Element {
                    name,
                    count,
                    props: Vec::new(),
                });
            }
            Some("property") => {
                let el = elements.last_mut().ok_or("property before element")?;
                if w.get(1) == Some(&"list") {
                    let c = w
                        .get(2)
                        .and_then(|s| Scalar::parse(s))
                        .ok_or("bad list count type")?;
                    let t = w
                        .get(3)
                        .and_then(|s| Scalar::parse(s))
                        .ok_or("bad list item type")?;
                    let n = w.get(4).ok_or("list without name")?;
                    el.props.push(Property::List(n.to_string(), c, t));
                } else {
                    let t = w
                        .get(1)
                        .and_then(|s| Scalar::parse(s))
                        .ok_or("bad property type")?;
                    let n = w.get(2).ok_or("property without name")?;
                    el.props.push(Property::Scalar(n.to_string(), t));
                }
            }
            Some("end_header") => break,
            _ => {}
        }
    }
    let binary = binary.ok_or("missing format line")?;
    let body = &bytes[cur.position() as usize..];
    let mut mesh = Mesh::default();
    let mut pos = 0usize;
    let mut ascii_tokens = if binary {
        None
    } else {
        Some(
            std::str::from_utf8(body)
                .map_err(|e| e.to_string())?
                .split_whitespace(),
        )
    };
    let mut next_value = |t: Scalar, pos: &mut usize| -> Result<f64, String> {
        if let Some(tok) = ascii_tokens.as_mut() {
            tok.next()
                .ok_or("unexpected end of data")?
                .parse::<f64>()
                .map_err(|e| e.to_string())
        } else {
            let s = t.size();
            let b = body.get(*pos..*pos + s).ok_or("unexpected end of data")?;
            *pos += s;
            Ok(t.read_le(b))
        }
    };
    check_counts(&elements, body, binary)?;
    for el in &elements {
        let idx = |n: &str| {
            el.props
                .iter()
                .position(|p| matches!(p, Property::Scalar(name, _) if name == n))
        };
        let xyz = [idx("x"), idx("y"), idx("z")];
        let nxyz = [idx("nx"), idx("ny"), idx("nz")];
        if el.name == "vertex" && el.count > 0 {
            if let Some(k) = xyz.iter().position(Option::is_none) {
                return Err(format!(
                    "element vertex ({} items) has no property {}",
                    el.count,
                    ["x", "y", "z"][k]
                ));
            }
        }
        if el.props.is_empty() {
            // Nothing to read: the items take no bytes (and a huge count
            // must not be looped over).
            continue;
        }
        let mut vals = vec![0.0f64; el.props.len()];
        for _ in 0..el.count {
            let mut face: Vec<u32> = Vec::new();
            for (k, prop) in el.props.iter().enumerate() {
                match prop {
                    Property::Scalar(_, t) => vals[k] = next_value(*t, &mut pos)?,
                    Property::List(name, ct, it) => {
                        let n = next_value(*ct, &mut pos)?;
                        if !(0.0..=1.0e6).contains(&n) {
                            return Err(format!("bad list length {n}"));
                        }
                        let take = name == "vertex_indices" || name == "vertex_index";
                        for _ in 0..n as usize {
                            let v = next_value(*it, &mut pos)?;
                            if take {
                                if !(v >= 0.0 && v <= u32::MAX as f64) {
                                    return Err(format!("bad vertex index {v}"));
                                }
                                face.push(v as u32);
                            }
                        }
                    }
                }
            }
            if el.name == "vertex" {
                if let [Some(x), Some(y), Some(z)] = xyz {
                    let v = [vals[x] as f32, vals[y] as f32, vals[z] as f32];
                    if !v.iter().all(|c| c.is_finite()) {
                        return Err(format!(
                            "vertex {} has a non-finite coordinate {v:?} (as float32)",
                            mesh.vertices.len()
                        ));
                    }
                    mesh.vertices.push(v);
                }
                if let [Some(x), Some(y), Some(z)] = nxyz {
                    mesh.normals
                        .push([vals[x] as f32, vals[y] as f32, vals[z] as f32]);
                }
            } else if el.name == "face" && face.len() >= 3 {
                for i in 1..face.len() - 1 {
                    mesh.triangles.push([face[0], face[i], face[i + 1]]);
                }
            }
        }
    }
    let nv = mesh.vertices.len() as u32;
    if mesh.triangles.iter().flatten().any(|&i| i >= nv) {
        return Err("face index out of range".into());
    }
    if !mesh.normals.is_empty() && mesh.normals.len() != mesh.vertices.len() {
        // Two `vertex` elements, one with normals and one without.
        return Err(format!(
            "normals for {} of {} vertices",
            mesh.normals.len(),
            mesh.vertices.len()
        ));
    }
    Ok(mesh)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> Mesh {
        Mesh {
            vertices: vec![
                [0.0, 0.0, 0.0],
                [1.0, 0.0, 0.0],
                [0.0, 1.0, 0.5],
                [1.0, 1.0, -2.0],
            ],
            normals: vec![[0.0, 0.0, 1.0]; 4],
            triangles: vec![[0, 1, 2], [2, 1, 3]],
        }
    }

    /// Found by fuzzing (`fuzz/regressions/ply/normals_for_some_vertices`):
    /// a second `vertex` element without normals gave a mesh whose normals
    /// did not match its vertices.
    #[test]
    fn normals_of_only_some_vertices_are_refused() {
        let text = "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\n\
                    property float z\nproperty float nx\nproperty float ny\nproperty float nz\n\
                    element vertex 1\nproperty float x\nproperty float y\nproperty float z\n\
                    end_header\n0 0 0 0 0 1\n1 1 1\n";
        let e = parse_ply(text.as_bytes()).unwrap_err();
        assert!(e.contains("normals for 1 of 2 vertices"), "{e}");
    }

    #[test]
    fn binary_round_trip() {
        let m = sample();
        let back = parse_ply(&ply_bytes(&m)).unwrap();
        assert_eq!(back, m);
    }

    #[test]
    fn ascii_with_quads_and_extra_properties() {
        let text = "ply\nformat ascii 1.0\nelement vertex 4\nproperty double x\nproperty double y\nproperty double z\nproperty uchar red\nelement face 1\nproperty list uchar uint vertex_index\nend_header\n0 0 0 255\n1 0 0 0\n1 1 0 0\n0 1 0 9\n4 0 1 2 3\n";
        let m = parse_ply(text.as_bytes()).unwrap();
        assert_eq!(m.vertices.len(), 4);
        assert!(m.normals.is_empty());
        assert_eq!(m.triangles, vec![[0, 1, 2], [0, 2, 3]]);
        assert!(parse_ply(
            b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nend_header\n"
        )
        .is_err());
        assert!(parse_ply(b"obj\n").is_err());
    }

    #[test]
    fn property_less_elements_are_not_looped_over() {
        // A vertex element without x y z (the count fits no data) is an error.
        let err =
            parse_ply(b"ply\nformat ascii 1.0\nelement vertex 18446744073709551615\nend_header\n")
                .unwrap_err();
        assert!(err.contains("no property x"), "{err}");
        // Another property-less element takes no bytes and is skipped.
        let text = "ply\nformat ascii 1.0\nelement junk 18446744073709551615\nelement vertex 1\nproperty float x\nproperty float y\nproperty float z\nend_header\n1 2 3\n";
        let m = parse_ply(text.as_bytes()).unwrap();
        assert_eq!(m.vertices, vec![[1.0, 2.0, 3.0]]);
    }

    #[test]
    fn counts_beyond_the_data_are_refused() {
        let mut bytes = ply_bytes(&sample());
        let header_end = bytes
            .windows(11)
            .position(|w| w == b"end_header\n")
            .unwrap();
        let text = String::from_utf8(bytes[..header_end].to_vec()).unwrap();
        let huge = text.replace("element face 2", "element face 4611686018427387904");
        let mut crafted = huge.into_bytes();
        crafted.extend_from_slice(&bytes.split_off(header_end));
        let err = parse_ply(&crafted).unwrap_err();
        assert!(err.contains("claims 4611686018427387904 items"), "{err}");
        let err = parse_ply(b"ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\nproperty float z\nend_header\n0 0 0 1 1\n").unwrap_err();
        assert!(err.contains("claims 2 items"), "{err}");
    }

    #[test]
    fn non_finite_vertices_are_errors() {
        for bad in ["nan", "inf", "-inf", "1e39"] {
            let text = format!("ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\nproperty float z\nend_header\n0 0 0\n1 {bad} 0\n");
            let err = parse_ply(text.as_bytes()).unwrap_err();
            assert!(
                err.contains("vertex 1 has a non-finite coordinate"),
                "{bad}: {err}"
            );
        }
        let mut m = sample();
        m.vertices[2][0] = f32::NAN;
        assert!(parse_ply(&ply_bytes(&m)).is_err());
    }
}
