//! The built-in default rig (DESIGN.md "Defaults live in the binary").

use super::omnimvs::DEFAULT_IMG_FMT;
use super::rig_config::{CameraConfig, RigConfig};
use omnislam_core::camera::{Camera, ImageSize, Ocam};
use omnislam_core::math::{Se3, Vector3};

/// Closest sweep depth of the built-in rig and of files that name none, metres.
pub const DEFAULT_MIN_DEPTH: f64 = 1.0;

/// `poly` of the built-in lens: a least-squares OCam fit (constant,
/// quadratic, cubic, quartic terms; no linear term, as OCamCalib) to an
/// equidistant 220° lens with 190 px/rad, `ρ = 190·α`, over 0…112°. The
/// fit's angular error stays below 0.24°.
const POLY: [f64; 5] = [
    -190.5284418218816,
    0.0,
    0.002082302690315261,
    -3.0951603341525747e-06,
    1.1044441970381183e-08,
];

/// `inv_poly` of the built-in lens: a degree-11 fit of the exact inverse of
/// [`POLY`] (within 0.0005 px).
const INV_POLY: [f64; 12] = [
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
const SIZE: ImageSize = ImageSize {
    width: 800,
    height: 768,
};

/// Distance of each camera from the rig centre, metres.
const ARM: f64 = 0.6;

/// The project's own four-camera rig: 220° OCam lenses on 800×768 sensors,
/// 0.6 m from the rig centre, facing front (+z), right (+x), back (−z) and
/// left (−x) — a 1.2 m vehicle-roof rig like the public urban sets'.
pub fn default_rig() -> RigConfig {
    let half_pi = core::f64::consts::FRAC_PI_2;
    let mounts = [
        (0.0, Vector3::new(0.0, 0.0, ARM)),
        (half_pi, Vector3::new(ARM, 0.0, 0.0)),
        (2.0 * half_pi, Vector3::new(0.0, 0.0, -ARM)),
        (-half_pi, Vector3::new(-ARM, 0.0, 0.0)),
    ];
    let cameras = mounts
        .iter()
        .zip(1u32..)
        .map(|(&(yaw, t), cam_id)| {
            #[allow(clippy::expect_used)] // constant parameters, checked by a test
            let model = Ocam::new(
                &POLY,
                &INV_POLY,
                [383.5, 399.5],
                [1.0, 0.0, 0.0],
                SIZE,
                220f64.to_radians(),
            )
            .expect("the built-in lens is valid");
            CameraConfig {
                cam_id,
                img_dir: format!("cam{cam_id}"),
                model: Camera::Ocam(model),
                T_rig_cam: Se3::from_axis_angle_translation(&Vector3::new(0.0, yaw, 0.0), &t),
                invalid_mask: None,
            }
        })
        .collect();
    RigConfig {
        cameras,
        min_depth: DEFAULT_MIN_DEPTH,
        img_fmt: DEFAULT_IMG_FMT.to_owned(),
        source: None,
    }
}
