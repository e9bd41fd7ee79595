//! The project's own four-camera rig, the one the binary uses when no
//! calibration is given (DESIGN.md "Defaults live in the binary"): 220°
//! OCam lenses on 800×768 sensors, [`BUILTIN_ARM`] metres from the rig
//! centre, facing front (+z), right (+x), back (−z) and left (−x) — a 1.2 m
//! vehicle-roof rig like the public urban sets'. Its constants live here, in
//! the crate every other one depends on, so that the host's calibration
//! layer and the GPU crate's examples build the same lens.

use super::{CameraError, ImageSize, Ocam};
use crate::math::{Se3, Vector3};

/// `poly` of the built-in lens: a least-squares OCam fit (constant,
/// quadratic, cubic, quartic terms; no linear term, as OCamCalib) to an
/// equidistant 220° lens with 190 px/rad, `ρ = 190·α`, over 0…112°. The
/// fit's angular error stays below 0.24°.
pub const BUILTIN_POLY: [f64; 5] = [
    -190.5284418218816,
    0.0,
    0.002082302690315261,
    -3.0951603341525747e-06,
    1.1044441970381183e-08,
];

/// `inv_poly` of the built-in lens: a degree-11 fit of the exact inverse of
/// [`BUILTIN_POLY`] (within 0.0005 px).
pub const BUILTIN_INV_POLY: [f64; 12] = [
    298.266214339383,
    187.78452426622457,
    2.6101541089456677,
    19.025515728639164,
    17.41592379611536,
    0.9804649347781632,
    2.3665096181686103,
    7.55752959071885,
    0.445514858984861,
    -4.720702555041986,
    -2.7297356414461222,
    -0.47625656652114734,
];

/// Image size of the built-in cameras.
pub const BUILTIN_SIZE: ImageSize = ImageSize {
    width: 800,
    height: 768,
};

/// Distance of each built-in camera from the rig centre, metres.
pub const BUILTIN_ARM: f64 = 0.6;

/// The built-in lens (every camera of the rig has it): [`BUILTIN_POLY`],
/// [`BUILTIN_INV_POLY`], centre `(383.5, 399.5)` in OCam's `(row, col)`
/// order, no affine distortion, 220° field of view, [`BUILTIN_SIZE`].
pub fn builtin_lens() -> Result<Ocam, CameraError> {
    Ocam::new(
        &BUILTIN_POLY,
        &BUILTIN_INV_POLY,
        [383.5, 399.5],
        [1.0, 0.0, 0.0],
        BUILTIN_SIZE,
        220f64.to_radians(),
    )
}

/// The built-in cameras' `T_rig_cam` (cam→rig), front, right, back, left:
/// each turned by its yaw about the rig's y axis and moved [`BUILTIN_ARM`]
/// out along its optical axis.
pub fn builtin_T_rig_cam() -> [Se3; 4] {
    let half_pi = core::f64::consts::FRAC_PI_2;
    let mounts = [
        (0.0, Vector3::new(0.0, 0.0, BUILTIN_ARM)),
        (half_pi, Vector3::new(BUILTIN_ARM, 0.0, 0.0)),
        (2.0 * half_pi, Vector3::new(0.0, 0.0, -BUILTIN_ARM)),
        (-half_pi, Vector3::new(-BUILTIN_ARM, 0.0, 0.0)),
    ];
    mounts.map(|(yaw, t)| Se3::from_axis_angle_translation(&Vector3::new(0.0, yaw, 0.0), &t))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::CameraModel;

    #[test]
    fn builtin_lens_is_valid_and_sees_220_degrees() {
        let lens = builtin_lens().unwrap();
        assert_eq!(lens.image_size(), BUILTIN_SIZE);
        // A ray 109° off the axis (inside the 220° view) projects, one at
        // 111° does not.
        let ray = |deg: f64| {
            let a = deg.to_radians();
            Vector3::new(libm::sin(a), 0.0, libm::cos(a))
        };
        assert!(lens.project(&ray(109.0)).is_some());
        assert!(lens.project(&ray(111.0)).is_none());
    }

    #[test]
    fn builtin_cameras_face_out_from_the_rig_centre() {
        for pose in builtin_T_rig_cam() {
            let centre = pose.translation;
            let axis = pose.transform_vector(&Vector3::new(0.0, 0.0, 1.0));
            assert!((centre.norm() - BUILTIN_ARM).abs() < 1e-12);
            assert!((axis - centre / BUILTIN_ARM).norm() < 1e-12);
        }
    }
}
