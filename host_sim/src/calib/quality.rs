//! Measured quality of a calibration: projection round trips over each
//! camera's valid area and the consistency of OCam's `inv_poly` fit.

use omnislam_core::camera::{Camera, CameraModel};
use omnislam_core::math::Vector2;

/// Statistics of unproject → project over a grid of pixels.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RoundTrip {
    /// Pixels that unproject (inside the field of view).
    pub valid: usize,
    /// Pixels sampled.
    pub sampled: usize,
    /// Largest distance between a pixel and its round trip, pixels.
    pub max_px: f64,
    /// Mean distance, pixels.
    pub mean_px: f64,
    /// Valid pixels whose ray did not project back (must be 0).
    pub failures: usize,
}

/// Round trip over a grid of pixels `step` pixels apart covering the image.
pub fn round_trip(camera: &Camera, step: f64) -> RoundTrip {
    let size = camera.image_size();
    let mut stats = RoundTrip {
        valid: 0,
        sampled: 0,
        max_px: 0.0,
        mean_px: 0.0,
        failures: 0,
    };
    let mut sum = 0.0;
    let mut row = 0.0;
    while row <= f64::from(size.height) - 1.0 {
        let mut col = 0.0;
        while col <= f64::from(size.width) - 1.0 {
            let px = Vector2::new(col, row);
            stats.sampled += 1;
            if let Some(ray) = camera.unproject(&px) {
                stats.valid += 1;
                match camera.project(&ray) {
                    Some(back) => {
                        let e = (back - px).norm();
                        stats.max_px = stats.max_px.max(e);
                        sum += e;
                    }
                    None => stats.failures += 1,
                }
            }
            col += step;
        }
        row += step;
    }
    if stats.valid > 0 {
        stats.mean_px = sum / stats.valid as f64;
    }
    stats
}

/// For an OCam camera, the largest distance (pixels) between OCamCalib's
/// `inv_poly` projection and the exact inverse of `poly`, over a grid of
/// valid pixels `step` apart; `None` for other models.
pub fn inv_poly_inconsistency(camera: &Camera, step: f64) -> Option<f64> {
    let Camera::Ocam(ocam) = camera else {
        return None;
    };
    let size = camera.image_size();
    let mut worst = 0.0_f64;
    let mut row = 0.0;
    while row <= f64::from(size.height) - 1.0 {
        let mut col = 0.0;
        while col <= f64::from(size.width) - 1.0 {
            let px = Vector2::new(col, row);
            if let Some(ray) = ocam.unproject(&px) {
                if let Some(fit) = ocam.project_inv_poly(&ray) {
                    worst = worst.max((fit - px).norm());
                }
            }
            col += step;
        }
        row += step;
    }
    Some(worst)
}
