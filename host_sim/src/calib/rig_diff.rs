//! How far one rig's extrinsics are from another's, camera by camera, and a
//! rig with one camera's extrinsics perturbed: the measure and the input of
//! the online extrinsics refinement (`omnislam calib compare`, `omnislam
//! calib perturb`).

use super::RigConfig;
use omnislam_core::math::{Se3, So3, Vector3};
use serde::Serialize;

/// The difference of one camera's `T_rig_cam` between two rigs.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct ExtrinsicsDifference {
    /// The camera's id (1-based, as the files number it).
    pub cam_id: u32,
    /// Distance between the two camera centres, metres.
    pub translation_m: f64,
    /// Angle of the relative rotation, degrees.
    pub rotation_deg: f64,
}

/// `T_rig_cam` of `b` against `a`, camera by camera (matched by id): the
/// centres' distance and the relative rotation's angle; an error names a
/// camera of `a` that `b` lacks.
pub fn extrinsics_difference(
    a: &RigConfig,
    b: &RigConfig,
) -> anyhow::Result<Vec<ExtrinsicsDifference>> {
    a.cameras
        .iter()
        .map(|ca| {
            let cb = b
                .cameras
                .iter()
                .find(|c| c.cam_id == ca.cam_id)
                .ok_or_else(|| anyhow::anyhow!("the second rig has no camera {}", ca.cam_id))?;
            Ok(difference(ca.cam_id, &ca.T_rig_cam, &cb.T_rig_cam))
        })
        .collect()
}

/// The difference of two poses of camera `cam_id`.
pub fn difference(cam_id: u32, a: &Se3, b: &Se3) -> ExtrinsicsDifference {
    let r = a.rotation.inverse().compose(&b.rotation).log();
    ExtrinsicsDifference {
        cam_id,
        translation_m: (a.translation - b.translation).norm(),
        rotation_deg: r.norm().to_degrees(),
    }
}

/// `config` with camera `cam_id`'s `T_rig_cam` rotated by `degrees` about
/// the unit axis `axis` of its own frame (`T_rig_cam · R`) and its centre
/// moved by `metres` along the unit direction `direction` of the rig frame.
pub fn perturbed(
    config: &RigConfig,
    cam_id: u32,
    degrees: f64,
    axis: &Vector3<f64>,
    metres: f64,
    direction: &Vector3<f64>,
) -> Option<RigConfig> {
    let mut out = config.clone();
    let cam = out.cameras.iter_mut().find(|c| c.cam_id == cam_id)?;
    let (axis, direction) = (axis.try_normalize(0.0)?, direction.try_normalize(0.0)?);
    let rotation = cam
        .T_rig_cam
        .rotation
        .compose(&So3::exp(&(axis * degrees.to_radians())));
    cam.T_rig_cam = Se3::new(rotation, cam.T_rig_cam.translation + direction * metres);
    Some(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::calib::default_rig;

    #[test]
    fn a_perturbation_is_measured_as_given() {
        let rig = default_rig();
        let axis = Vector3::new(1.0, 2.0, -0.5);
        let dir = Vector3::new(0.0, 1.0, 1.0);
        let moved = perturbed(&rig, 2, 1.0, &axis, 0.02, &dir).unwrap();
        let d = extrinsics_difference(&rig, &moved).unwrap();
        for e in &d {
            if e.cam_id == 2 {
                assert!((e.rotation_deg - 1.0).abs() < 1e-9, "{e:?}");
                assert!((e.translation_m - 0.02).abs() < 1e-12, "{e:?}");
            } else {
                assert_eq!((e.rotation_deg, e.translation_m), (0.0, 0.0), "{e:?}");
            }
        }
        assert!(perturbed(&rig, 9, 1.0, &axis, 0.02, &dir).is_none());
        assert!(perturbed(&rig, 2, 1.0, &Vector3::zeros(), 0.02, &dir).is_none());
    }
}
