//! Rig helpers for the simulator: a rig at a reduced image size (for fast
//! tests and previews), with the same lenses, poses and field of view.

use crate::calib::RigConfig;
use omnislam_core::camera::{Camera, CameraModel, ImageSize, Ocam};

/// Why a rig could not be scaled.
#[derive(Debug, thiserror::Error)]
pub enum ScaleError {
    /// The factor is not in `(0, 4]`, or the image would shrink below 8×8.
    #[error("scale factor {0} must be in (0, 4] and keep at least 8×8 pixels")]
    Factor(f64),
    /// Only OCam cameras can be scaled.
    #[error("camera {0} is a {1} model; only ocam cameras can be scaled")]
    Model(u32, &'static str),
    /// The scaled model was rejected.
    #[error("camera {0}: {1:?}")]
    Camera(u32, omnislam_core::camera::CameraError),
}

/// `config` with every camera's image scaled by `factor` (e.g. 0.25: 800×768
/// → 200×192). Pixel positions scale about the image's corner (`(p + ½)·s −
/// ½`), so a pixel's ray in the scaled rig is the ray of the same relative
/// image position in the original: `poly'(ρ) = s·poly(ρ/s)` (coefficient
/// `k` times `s^(1−k)`), `inv_poly' = s·inv_poly`. Poses, field of view and
/// sweep depth are kept.
pub fn scaled(config: &RigConfig, factor: f64) -> Result<RigConfig, ScaleError> {
    if !(factor > 0.0 && factor <= 4.0) {
        return Err(ScaleError::Factor(factor));
    }
    let mut out = config.clone();
    for cam in &mut out.cameras {
        let Camera::Ocam(m) = &cam.model else {
            return Err(ScaleError::Model(cam.cam_id, cam.model.model_name()));
        };
        let poly: Vec<f64> = m
            .poly()
            .iter()
            .enumerate()
            .map(|(k, a)| a * factor.powi(1 - k as i32))
            .collect();
        let inv: Vec<f64> = m.inv_poly().iter().map(|a| a * factor).collect();
        let c = m.center();
        let center = [(c[0] + 0.5) * factor - 0.5, (c[1] + 0.5) * factor - 0.5];
        let size = m.image_size();
        let w = (f64::from(size.width) * factor).round();
        let h = (f64::from(size.height) * factor).round();
        if w < 8.0 || h < 8.0 {
            return Err(ScaleError::Factor(factor));
        }
        let size = ImageSize {
            width: w as u32,
            height: h as u32,
        };
        let model = Ocam::new(&poly, &inv, center, m.affine(), size, m.max_fov())
            .map_err(|e| ScaleError::Camera(cam.cam_id, e))?;
        cam.model = Camera::Ocam(model);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector2;

    #[test]
    fn a_scaled_pixel_keeps_its_ray() {
        let rig = crate::calib::default_rig();
        let small = scaled(&rig, 0.25).unwrap();
        let (a, b) = (&rig.cameras[0].model, &small.cameras[0].model);
        assert_eq!(b.image_size().width, 200);
        assert_eq!(b.image_size().height, 192);
        for (c, r) in [(100.0, 96.0), (20.0, 50.0), (150.3, 10.7)] {
            let big = Vector2::new((c + 0.5) * 4.0 - 0.5, (r + 0.5) * 4.0 - 0.5);
            let (da, db) = (a.unproject(&big), b.unproject(&Vector2::new(c, r)));
            match (da, db) {
                (Some(da), Some(db)) => assert!((da - db).norm() < 1e-9, "{da} vs {db}"),
                (None, None) => {}
                other => panic!("validity differs at ({c}, {r}): {other:?}"),
            }
        }
        assert!(scaled(&rig, 0.0).is_err());
        assert!(scaled(&rig, 0.001).is_err());
    }
}
