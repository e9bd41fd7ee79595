//! Marching cubes on one cell: eight corner distances in, triangles of
//! edge crossings out.

use super::tables::{CASES, EDGES};

/// The inside/outside pattern of a cell: bit `i` set when corner `i` has a
/// negative distance (behind the surface).
#[inline]
pub fn cell_pattern(d: &[f32; 8]) -> usize {
    let mut p = 0usize;
    for (i, &di) in d.iter().enumerate() {
        if di < 0.0 {
            p |= 1 << i;
        }
    }
    p
}

/// Position along edge `e` (0 at its `lo` corner, 1 at its `hi` corner)
/// where the linearly interpolated distance is zero.
#[inline]
pub fn edge_crossing(d: &[f32; 8], e: usize) -> f32 {
    let (lo, hi, _) = EDGES[e];
    let (a, b) = (d[lo as usize], d[hi as usize]);
    let den = a - b;
    if den != 0.0 {
        (a / den).clamp(0.0, 1.0)
    } else {
        0.5
    }
}

/// Gradient of the trilinear interpolant of the corner distances at the
/// cell centre, in distance per voxel (points towards free space).
#[inline]
pub fn cell_gradient(d: &[f32; 8]) -> [f32; 3] {
    let mut g = [0.0f32; 3];
    for (i, &di) in d.iter().enumerate() {
        for (k, gk) in g.iter_mut().enumerate() {
            if (i >> k) & 1 == 1 {
                *gk += di;
            } else {
                *gk -= di;
            }
        }
    }
    g.map(|x| x * 0.25)
}

/// The triangles (edge indices) of `pattern`.
#[inline]
pub fn cell_triangles(pattern: usize) -> &'static [[u8; 3]] {
    let n = CASES.count[pattern & 255] as usize;
    &CASES.triangles[pattern & 255][..n]
}
