//! A binary little-endian PLY point cloud (`x y z` float32 per vertex).

use std::io::Write;
use std::path::Path;

/// Writes `points` (metres) as a PLY point cloud.
pub fn write_points(path: &Path, points: &[[f32; 3]]) -> std::io::Result<()> {
    let mut buf = Vec::with_capacity(points.len() * 12 + 200);
    write!(
        buf,
        "ply\nformat binary_little_endian 1.0\ncomment omnislam sim ground-truth surface samples (world frame, metres, y down)\nelement vertex {}\nproperty float x\nproperty float y\nproperty float z\nend_header\n",
        points.len()
    )?;
    for p in points {
        for v in p {
            buf.extend_from_slice(&v.to_le_bytes());
        }
    }
    std::fs::write(path, buf)
}
