//! The equirectangular grid of rays around the rig centre.

use nalgebra::Vector3;

/// A `width × height` equirectangular map of rays in the rig frame, latitude
/// limited to `±max_latitude` radians.
///
/// Pixel `(x, y)` looks along
/// `λ = 2πx/W − π`, `φ = (y − (H−1)/2)/((H−1)/2)·φmax`,
/// `ray = (cos φ sin λ, sin φ, cos φ cos λ)`:
/// column `W/2` looks along the rig's +z, row 0 looks up (−y, rig y is down).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EquirectGrid {
    /// Number of columns (longitude samples).
    pub width: usize,
    /// Number of rows (latitude samples), at least 2.
    pub height: usize,
    /// Largest latitude `φmax`, radians.
    pub max_latitude: f64,
}

impl Default for EquirectGrid {
    /// The design's default: 640 × 160, ±45°.
    fn default() -> Self {
        Self {
            width: 640,
            height: 160,
            max_latitude: core::f64::consts::FRAC_PI_4,
        }
    }
}

impl EquirectGrid {
    /// A grid of `width × height` rays with latitude limit `max_latitude` (radians).
    pub fn new(width: usize, height: usize, max_latitude: f64) -> Self {
        Self {
            width,
            height,
            max_latitude,
        }
    }

    /// Longitude `λ` of (possibly fractional) column `x`, radians.
    pub fn longitude(&self, x: f64) -> f64 {
        core::f64::consts::TAU * x / self.width as f64 - core::f64::consts::PI
    }

    /// Latitude `φ` of (possibly fractional) row `y`, radians (negative is up).
    pub fn latitude(&self, y: f64) -> f64 {
        let half = (self.height as f64 - 1.0) / 2.0;
        (y - half) / half * self.max_latitude
    }

    /// Unit ray of pixel `(x, y)` in the rig frame.
    pub fn ray(&self, x: f64, y: f64) -> Vector3<f64> {
        let lambda = self.longitude(x);
        let phi = self.latitude(y);
        let (sl, cl) = (libm::sin(lambda), libm::cos(lambda));
        let (sp, cp) = (libm::sin(phi), libm::cos(phi));
        Vector3::new(cp * sl, sp, cp * cl)
    }

    /// The fractional pixel `(x, y)` whose ray points along `dir` (any
    /// length), `x ∈ [0, W)`; `None` for a zero or non-finite direction or
    /// one beyond `±max_latitude`.
    pub fn pixel_of(&self, dir: &Vector3<f64>) -> Option<(f64, f64)> {
        let n = dir.norm();
        if !(n > 0.0 && n.is_finite()) {
            return None;
        }
        let phi = libm::asin((dir.y / n).clamp(-1.0, 1.0));
        if phi.abs() > self.max_latitude * (1.0 + 1e-12) {
            return None;
        }
        let lambda = libm::atan2(dir.x, dir.z);
        let mut x = (lambda + core::f64::consts::PI) / core::f64::consts::TAU * self.width as f64;
        if x >= self.width as f64 {
            x -= self.width as f64;
        }
        let half = (self.height as f64 - 1.0) / 2.0;
        Some((x, phi / self.max_latitude * half + half))
    }

    /// Number of rays, `W·H`.
    pub fn len(&self) -> usize {
        self.width * self.height
    }

    /// `true` when the grid has no rays.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn design_conventions() {
        let g = EquirectGrid::default();
        // Column W/2, middle row: +z.
        let mid = (g.height as f64 - 1.0) / 2.0;
        assert_relative_eq!(
            g.ray(320.0, mid),
            Vector3::new(0.0, 0.0, 1.0),
            epsilon = 1e-12
        );
        // Row 0 looks up (−y) at 45°.
        let up = g.ray(320.0, 0.0);
        assert!(up.y < 0.0);
        assert_relative_eq!(
            up.y,
            -libm::sin(core::f64::consts::FRAC_PI_4),
            epsilon = 1e-12
        );
        // Column 0 looks along −z (λ = −π), column W/4 along −x.
        assert_relative_eq!(
            g.ray(0.0, mid),
            Vector3::new(0.0, 0.0, -1.0),
            epsilon = 1e-12
        );
        assert_relative_eq!(
            g.ray(160.0, mid),
            Vector3::new(-1.0, 0.0, 0.0),
            epsilon = 1e-12
        );
    }

    #[test]
    fn pixel_of_inverts_ray() {
        let g = EquirectGrid::default();
        for &(x, y) in &[(0.0, 0.0), (13.25, 100.5), (639.75, 159.0), (320.0, 79.5)] {
            let (px, py) = g.pixel_of(&(g.ray(x, y) * 3.0)).unwrap();
            assert_relative_eq!(px, x, epsilon = 1e-9);
            assert_relative_eq!(py, y, epsilon = 1e-9);
        }
        assert!(g.pixel_of(&Vector3::new(0.0, -1.0, 0.1)).is_none());
        assert!(g.pixel_of(&Vector3::zeros()).is_none());
    }
}
