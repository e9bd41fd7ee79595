//! The built-in default rig (DESIGN.md "Defaults live in the binary").

use super::omnimvs::DEFAULT_IMG_FMT;
use super::rig_config::{CameraConfig, RigConfig};
use omnislam_core::camera::{builtin_T_rig_cam, builtin_lens, Camera};

/// Closest sweep depth of the built-in rig and of files that name none, metres.
pub const DEFAULT_MIN_DEPTH: f64 = 1.0;

/// The project's own four-camera rig: 220° OCam lenses on 800×768 sensors,
/// 0.6 m from the rig centre, facing front (+z), right (+x), back (−z) and
/// left (−x) — a 1.2 m vehicle-roof rig like the public urban sets'. Its
/// lens and mounts are `omnislam_core::camera`'s built-in ones.
pub fn default_rig() -> RigConfig {
    #[allow(clippy::expect_used)] // constant parameters, checked by a test
    let lens = builtin_lens().expect("the built-in lens is valid");
    let cameras = builtin_T_rig_cam()
        .into_iter()
        .zip(1u32..)
        .map(|(T_rig_cam, cam_id)| CameraConfig {
            cam_id,
            img_dir: format!("cam{cam_id}"),
            model: Camera::Ocam(lens.clone()),
            T_rig_cam,
            invalid_mask: None,
        })
        .collect();
    RigConfig {
        cameras,
        min_depth: DEFAULT_MIN_DEPTH,
        img_fmt: DEFAULT_IMG_FMT.to_owned(),
        source: None,
    }
}
