//! Fisheye camera models behind one trait, and the multi-camera rig.
//!
//! Every model implements [`CameraModel`]: `project` (with its Jacobian with
//! respect to the point) and `unproject`, both honouring the model's field of
//! view and the image bounds. One file per model, as in basalt-headers:
//! [`Ocam`] (Scaramuzza/OCamCalib as the OmniMVS configs store it),
//! [`DoubleSphere`], [`KannalaBrandt`] (atan2 form, valid beyond 180°) and
//! [`Eucm`]. [`Camera`] is the run-time variant over all of them (configs are
//! read at run time), and [`Rig`] holds `N` cameras with their `T_rig_cam`.
//!
//! Frames and units: camera frame x right, y down, z forward (metres); pixels
//! `(col, row)` 0-based with pixel centres on integers; a pixel is inside a
//! `W × H` image when `−0.5 ≤ col < W − 0.5` and `−0.5 ≤ row < H − 0.5`.

mod builtin;
mod double_sphere;
mod error;
mod eucm;
mod kannala_brandt;
mod model;
mod ocam;
mod polynomial;
mod rig;
#[cfg(test)]
mod testing;

pub use builtin::{
    builtin_T_rig_cam, builtin_lens, BUILTIN_ARM, BUILTIN_INV_POLY, BUILTIN_POLY, BUILTIN_SIZE,
};
pub use double_sphere::DoubleSphere;
pub use error::CameraError;
pub use eucm::Eucm;
pub use kannala_brandt::KannalaBrandt;
pub use model::{angle_from_axis, Camera, CameraModel, ImageSize};
pub use ocam::{Ocam, OCAM_MAX_COEFFS};
pub use rig::{Rig, RigError};
