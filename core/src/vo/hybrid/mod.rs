//! The hybrid projection: each fisheye image resampled into an image that is
//! a pinhole camera in its centre and a cylinder towards its sides, joined
//! without a jump in value or slope, so that ORB and KLT see
//! little distortion over the whole field of view (ROVO, Seok & Lim 2019).
//!
//! * [`HybridProjection`] ([`HybridParams`]) is the geometry: the exact unit
//!   bearing of every hybrid pixel and the pixel of every bearing, both in
//!   closed form (the formula and its reasons are on [`HybridProjection`]
//!   and in `docs/vo-hybrid.md`). Features are found in hybrid pixels but
//!   carry bearings into the geometry.
//! * [`HybridLut`] is the resampling table of one camera, built once into a
//!   caller-lent slice of [`LutEntry`] through the camera model's
//!   `project`; its [`HybridLut::warp`] turns a fisheye frame into the
//!   hybrid image and its validity mask with integer arithmetic only.
//! * [`erode_mask`] shrinks that mask by a feature's patch radius, so that
//!   detectors keep off the edge between image and no image.

mod error;
mod lut;
mod mask;
mod projection;

pub use error::HybridError;
pub use lut::{HybridLut, LutEntry, MASK_VALID, WEIGHT_BITS};
pub use mask::{erode_mask, MAX_ERODE_RADIUS};
pub use projection::{
    HybridParams, HybridProjection, DEFAULT_FOCAL, DEFAULT_HEIGHT, DEFAULT_SEAM, DEFAULT_WIDTH,
    MAX_SEAM,
};
