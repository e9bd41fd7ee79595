//! The integrator's input: an equirectangular depth map and its ray table.

use super::error::TsdfError;
use crate::sweep::{EquirectGrid, InverseDepthHypotheses};

/// How the values of a depth map are encoded.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum DepthEncoding {
    /// Inverse-depth **index** `i` (fractional, 0…N−1) of the hypotheses:
    /// inverse depth `inv_min + i·step` (1/m). The sweep's output.
    InverseDepthIndex(InverseDepthHypotheses),
    /// Inverse depth in 1/m (the public datasets' ground truth).
    InverseDepth,
}

impl DepthEncoding {
    /// `(a, b)` with inverse depth `= a + b·value` (1/m).
    pub(crate) fn affine(&self) -> (f32, f32) {
        match self {
            DepthEncoding::InverseDepthIndex(h) => (h.inv_min as f32, h.step() as f32),
            DepthEncoding::InverseDepth => (0.0, 1.0),
        }
    }
}

/// One depth map: `width × height` values, row-major (`values[y·W + x]`),
/// NaN (or any non-finite value, or a negative inverse depth) marks an
/// invalid pixel; inverse depth 0 is a point at infinity. `confidence`,
/// when given, has the same layout.
#[derive(Clone, Copy, Debug)]
pub struct DepthFrame<'d> {
    /// The depth values.
    pub values: &'d [f32],
    /// Their encoding.
    pub encoding: DepthEncoding,
    /// Optional per-pixel confidence (same layout; compared with
    /// [`IntegratorConfig::min_confidence`](super::IntegratorConfig::min_confidence)).
    pub confidence: Option<&'d [f32]>,
}

/// Precomputed unit rays of an [`EquirectGrid`] in the rig frame, in `f32`:
/// per column `(sin λ, cos λ)`, per row `(sin φ, cos φ)`, so that
/// `ray(x, y) = (cos φ sin λ, sin φ, cos φ cos λ)`.
#[derive(Clone, Copy, Debug)]
pub struct RayTable<'r> {
    columns: &'r [[f32; 2]],
    rows: &'r [[f32; 2]],
    pixel_angle: f32,
}

impl<'r> RayTable<'r> {
    /// Fills `columns` (length `W`) and `rows` (length `H`) for `grid`;
    /// [`TsdfError::BadConfig`] for a grid without columns, with fewer than
    /// two rows or a latitude limit outside `(0, π/2)`.
    pub fn fill(
        grid: &EquirectGrid,
        columns: &'r mut [[f32; 2]],
        rows: &'r mut [[f32; 2]],
    ) -> Result<Self, TsdfError> {
        // One row has no latitude step (0/0 in the grid's formula), and a
        // latitude limit outside (0, π/2) folds the rows over the poles.
        let lat = grid.max_latitude;
        if grid.width == 0 || grid.height < 2 || !(lat > 0.0 && lat < core::f64::consts::FRAC_PI_2)
        {
            return Err(TsdfError::BadConfig("equirectangular grid"));
        }
        if columns.len() != grid.width {
            return Err(TsdfError::SizeMismatch {
                expected: grid.width,
                found: columns.len(),
            });
        }
        if rows.len() != grid.height {
            return Err(TsdfError::SizeMismatch {
                expected: grid.height,
                found: rows.len(),
            });
        }
        for (x, c) in columns.iter_mut().enumerate() {
            let l = grid.longitude(x as f64);
            *c = [libm::sin(l) as f32, libm::cos(l) as f32];
        }
        for (y, r) in rows.iter_mut().enumerate() {
            let p = grid.latitude(y as f64);
            *r = [libm::sin(p) as f32, libm::cos(p) as f32];
        }
        let dl = core::f64::consts::TAU / grid.width.max(1) as f64;
        let dp = if grid.height > 1 {
            2.0 * grid.max_latitude / (grid.height - 1) as f64
        } else {
            0.0
        };
        Ok(Self {
            columns,
            rows,
            pixel_angle: dl.max(dp) as f32,
        })
    }

    /// Angular pixel pitch, radians: the larger of the column step `2π/W`
    /// and the row step `2φmax/(H−1)`.
    #[inline]
    pub fn pixel_angle(&self) -> f32 {
        self.pixel_angle
    }

    /// Number of columns `W`.
    #[inline]
    pub fn width(&self) -> usize {
        self.columns.len()
    }

    /// Number of rows `H`.
    #[inline]
    pub fn height(&self) -> usize {
        self.rows.len()
    }

    /// Per-row `(sin φ, cos φ)` (what the Vulkan kernels upload).
    #[inline]
    pub fn rows(&self) -> &[[f32; 2]] {
        self.rows
    }

    /// Per-column `(sin λ, cos λ)` (what the Vulkan kernels upload).
    #[inline]
    pub fn columns(&self) -> &[[f32; 2]] {
        self.columns
    }

    /// Unit ray of pixel `(x, y)` in the rig frame (`None` outside the grid).
    #[inline]
    pub fn ray(&self, x: usize, y: usize) -> Option<[f32; 3]> {
        let [sl, cl] = *self.columns.get(x)?;
        let [sp, cp] = *self.rows.get(y)?;
        Some([cp * sl, sp, cp * cl])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_grid_without_rays_is_refused() {
        let (mut c, mut r) = ([[0.0; 2]; 8], [[0.0; 2]; 2]);
        for g in [
            EquirectGrid::new(8, 1, 0.7),
            EquirectGrid::new(0, 2, 0.7),
            EquirectGrid::new(8, 2, f64::NAN),
            EquirectGrid::new(8, 2, 2.0),
        ] {
            let (cw, rh) = (g.width, g.height);
            let e = RayTable::fill(&g, &mut c[..cw], &mut r[..rh]);
            assert_eq!(e.err(), Some(TsdfError::BadConfig("equirectangular grid")));
        }
    }

    #[test]
    fn table_matches_grid() {
        let g = EquirectGrid::new(64, 16, 0.7);
        let mut c = [[0.0; 2]; 64];
        let mut r = [[0.0; 2]; 16];
        let t = RayTable::fill(&g, &mut c, &mut r).unwrap();
        for (x, y) in [(0, 0), (13, 5), (63, 15), (32, 8)] {
            let a = t.ray(x, y).unwrap();
            let b = g.ray(x as f64, y as f64);
            for k in 0..3 {
                assert!((a[k] as f64 - b[k]).abs() < 1e-6);
            }
        }
        assert!(t.ray(64, 0).is_none());
    }
}
