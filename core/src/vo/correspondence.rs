//! A 2D–3D correspondence of the rig: one camera's bearing of a landmark.

use crate::math::Se3;
use nalgebra::Vector3;

/// One observation of a known landmark by one camera of the rig.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Correspondence {
    /// Index of the observing camera in the rig (`0 … N−1`).
    pub camera: usize,
    /// Unit bearing of the landmark in that camera's frame.
    pub bearing: Vector3<f64>,
    /// The landmark in the world frame (metres).
    pub point: Vector3<f64>,
}

/// Angle (radians, in `[0, π]`) between the observed `bearing` (camera
/// frame) and the direction to `point_world` from the camera at
/// `T_world_cam`; `π` when the point sits on the camera centre.
pub fn angular_error(T_world_cam: &Se3, bearing: &Vector3<f64>, point_world: &Vector3<f64>) -> f64 {
    let p_cam = T_world_cam.inverse().transform_point(point_world);
    let cross = bearing.cross(&p_cam).norm();
    let dot = bearing.dot(&p_cam);
    if cross == 0.0 && dot <= 0.0 {
        return core::f64::consts::PI;
    }
    libm::atan2(cross, dot)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn angular_error_is_the_angle_to_the_point() {
        let T = Se3::from_axis_angle_translation(
            &Vector3::new(0.0, 0.3, 0.0),
            &Vector3::new(1.0, 0.0, 0.0),
        );
        let p_cam = Vector3::new(0.5, -0.2, 3.0);
        let p_world = T.transform_point(&p_cam);
        let b = p_cam.normalize();
        assert!(angular_error(&T, &b, &p_world) < 1e-12);
        let off = (p_cam + Vector3::new(0.3, 0.0, 0.0)).normalize();
        let expect = libm::acos(off.dot(&b));
        assert!((angular_error(&T, &off, &p_world) - expect).abs() < 1e-12);
        assert_eq!(
            angular_error(&T, &b, &T.transform_point(&Vector3::zeros())),
            core::f64::consts::PI
        );
    }
}
