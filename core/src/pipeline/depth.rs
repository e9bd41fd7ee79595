//! What the pipeline asks depth of: a 360° map per frame set, on request.

use crate::image::ImageView;
use crate::sweep::EquirectGrid;
use crate::tsdf::DepthEncoding;

/// A 360° depth map of a frame set as an estimator lends it: row-major
/// values on an equirectangular grid around the rig (rig frame), with an
/// optional per-ray confidence in `[0, 1]`.
#[derive(Clone, Copy, Debug)]
pub struct DepthMapRef<'a> {
    /// The ray grid (`W × H`, ±`max_latitude`).
    pub grid: EquirectGrid,
    /// One value per ray, row-major, decoded by `encoding`.
    pub values: &'a [f32],
    /// How a value decodes to inverse depth (1/m).
    pub encoding: DepthEncoding,
    /// Confidence per ray (`None`: every ray is trusted).
    pub confidence: Option<&'a [f32]>,
}

/// A source of 360° depth maps, asked frame set by frame set.
///
/// The pipeline calls [`request`](Self::request) for a frame set and later,
/// within the same [`super::Pipeline::process`] call,
/// [`receive`](Self::receive) for the same frame set; at most one request is
/// outstanding. An asynchronous implementation starts the work in
/// `request` and waits for it in `receive`; a synchronous one may do all of
/// it in either.
pub trait DepthEstimator<const CAMS: usize> {
    /// Why an estimate failed.
    type Error;

    /// Starts the estimate of frame set `frame` (its index in the run) from
    /// the cameras' fisheye images.
    fn request(&mut self, frame: u32, images: &[ImageView<'_>; CAMS]) -> Result<(), Self::Error>;

    /// The estimate of frame set `frame`, waiting for it if needed.
    fn receive(&mut self, frame: u32) -> Result<DepthMapRef<'_>, Self::Error>;
}
