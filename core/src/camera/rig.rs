//! A rig of `N` cameras with their poses in the rig frame.

use super::model::{Camera, CameraModel};
use crate::math::Se3;
use nalgebra::{Vector2, Vector3};

/// Why a [`Rig`] could not be assembled.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum RigError {
    /// The number of cameras differs from the rig's `N`.
    CameraCount {
        /// The rig's camera count `N`.
        expected: usize,
        /// The number given.
        got: usize,
    },
}

impl core::fmt::Display for RigError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::CameraCount { expected, got } => {
                write!(f, "the rig has {expected} cameras but {got} were given")
            }
        }
    }
}

impl core::error::Error for RigError {}

/// `N` cameras rigidly mounted together. Camera `k` has the model
/// `cameras[k]` and the pose `T_rig_cam[k]` (cam→rig: `p_rig = T_rig_cam·p_cam`).
/// The rig frame has y down, like the cameras.
#[derive(Clone, Debug, PartialEq)]
pub struct Rig<const N: usize> {
    cameras: [Camera; N],
    T_rig_cam: [Se3; N],
}

impl<const N: usize> Rig<N> {
    /// A rig of the given cameras and their cam→rig poses.
    pub fn new(cameras: [Camera; N], T_rig_cam: [Se3; N]) -> Self {
        Self { cameras, T_rig_cam }
    }

    /// A rig from exactly `N` `(camera, T_rig_cam)` pairs.
    pub fn from_cameras<I: IntoIterator<Item = (Camera, Se3)>>(iter: I) -> Result<Self, RigError> {
        let mut cams: heapless::Vec<Camera, N> = heapless::Vec::new();
        let mut poses: heapless::Vec<Se3, N> = heapless::Vec::new();
        let mut got = 0;
        for (cam, pose) in iter {
            got += 1;
            // Past capacity keep counting, for the error message.
            if cams.push(cam).is_ok() {
                let _ = poses.push(pose);
            }
        }
        if got != N {
            return Err(RigError::CameraCount { expected: N, got });
        }
        match (cams.into_array(), poses.into_array()) {
            (Ok(cameras), Ok(T_rig_cam)) => Ok(Self { cameras, T_rig_cam }),
            _ => Err(RigError::CameraCount { expected: N, got }),
        }
    }

    /// The cameras.
    pub fn cameras(&self) -> &[Camera; N] {
        &self.cameras
    }

    /// The cam→rig poses.
    pub fn poses(&self) -> &[Se3; N] {
        &self.T_rig_cam
    }

    /// Camera `k`'s model.
    pub fn camera(&self, k: usize) -> Option<&Camera> {
        self.cameras.get(k)
    }

    /// Camera `k`'s pose `T_rig_cam`.
    pub fn T_rig_cam(&self, k: usize) -> Option<&Se3> {
        self.T_rig_cam.get(k)
    }

    /// Pixel of the rig-frame point `p_rig` (metres) in camera `k`.
    pub fn project(&self, k: usize, p_rig: &Vector3<f64>) -> Option<Vector2<f64>> {
        let p_cam = self.T_rig_cam.get(k)?.inverse().transform_point(p_rig);
        self.cameras.get(k)?.project(&p_cam)
    }

    /// The ray through pixel `(col, row)` of camera `k`, in the rig frame:
    /// `(origin, unit direction)`.
    pub fn unproject(
        &self,
        k: usize,
        pixel: &Vector2<f64>,
    ) -> Option<(Vector3<f64>, Vector3<f64>)> {
        let ray = self.cameras.get(k)?.unproject(pixel)?;
        let pose = self.T_rig_cam.get(k)?;
        Some((pose.translation, pose.transform_vector(&ray)))
    }

    /// Distance between the optical centres of cameras `i` and `j`, metres.
    pub fn baseline(&self, i: usize, j: usize) -> Option<f64> {
        Some((self.T_rig_cam.get(i)?.translation - self.T_rig_cam.get(j)?.translation).norm())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::{ImageSize, KannalaBrandt};

    fn cam() -> Camera {
        Camera::KannalaBrandt(
            KannalaBrandt::new(
                [190.0, 190.0],
                [399.5, 383.5],
                [0.0; 4],
                ImageSize {
                    width: 800,
                    height: 768,
                },
                3.8,
            )
            .unwrap(),
        )
    }

    #[test]
    fn camera_count_is_checked() {
        let pose = Se3::identity();
        assert_eq!(
            Rig::<4>::from_cameras([(cam(), pose), (cam(), pose)]).unwrap_err(),
            RigError::CameraCount {
                expected: 4,
                got: 2
            }
        );
        assert_eq!(
            Rig::<2>::from_cameras([(cam(), pose), (cam(), pose), (cam(), pose)]).unwrap_err(),
            RigError::CameraCount {
                expected: 2,
                got: 3
            }
        );
        assert!(Rig::<2>::from_cameras([(cam(), pose), (cam(), pose)]).is_ok());
    }

    #[test]
    fn rig_projection_goes_through_the_camera_pose() {
        // Camera 1 looks along the rig's +x (rotated +90° about y), 0.6 m out.
        let right = Se3::from_axis_angle_translation(
            &Vector3::new(0.0, core::f64::consts::FRAC_PI_2, 0.0),
            &Vector3::new(0.6, 0.0, 0.0),
        );
        let rig = Rig::<2>::from_cameras([(cam(), Se3::identity()), (cam(), right)]).unwrap();
        let p = Vector3::new(5.0, 0.0, 0.0);
        let px = rig.project(1, &p).unwrap();
        assert!((px - Vector2::new(399.5, 383.5)).norm() < 1e-9);
        let (o, d) = rig.unproject(1, &px).unwrap();
        assert!((o - Vector3::new(0.6, 0.0, 0.0)).norm() < 1e-12);
        assert!((d - Vector3::x()).norm() < 1e-9);
        assert!((rig.baseline(0, 1).unwrap() - 0.6).abs() < 1e-12);
        assert!(rig.project(2, &p).is_none());
    }
}
