//! The camera-model trait and the run-time variant over all models.

use super::{DoubleSphere, Eucm, KannalaBrandt, Ocam};
use nalgebra::{Matrix2x3, Vector2, Vector3};

/// Image size in pixels.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct ImageSize {
    /// Number of columns.
    pub width: u32,
    /// Number of rows.
    pub height: u32,
}

impl ImageSize {
    /// `true` when the sub-pixel position `(col, row)` lies inside the image:
    /// `−0.5 ≤ col < W − 0.5`, `−0.5 ≤ row < H − 0.5` (pixel centres on integers).
    pub fn contains(&self, pixel: &Vector2<f64>) -> bool {
        pixel.x >= -0.5
            && pixel.y >= -0.5
            && pixel.x < f64::from(self.width) - 0.5
            && pixel.y < f64::from(self.height) - 0.5
    }
}

/// Angle (radians, in `[0, π]`) between the direction `p` and the optical
/// axis +z.
pub fn angle_from_axis(p: &Vector3<f64>) -> f64 {
    libm::atan2(libm::hypot(p.x, p.y), p.z)
}

/// A central camera model: maps points in the camera frame (metres) to pixels
/// `(col, row)` and pixels back to unit rays.
///
/// Both directions return `None` for what the camera cannot see: a point
/// farther than `max_fov / 2` from the optical axis, outside the image, where
/// the model itself is undefined, or non-finite input. They never return
/// garbage.
pub trait CameraModel {
    /// Image size.
    fn image_size(&self) -> ImageSize;

    /// Full field of view, radians (e.g. 220° for the rig's lenses): points
    /// more than half of it away from +z are not visible.
    fn max_fov(&self) -> f64;

    /// Pixel of the point `p_cam` (camera frame, any non-zero scale).
    ///
    /// The default drops the Jacobian of [`Self::project_with_jacobian`]; a
    /// model whose pixel alone is cheaper (OCam) overrides it.
    fn project(&self, p_cam: &Vector3<f64>) -> Option<Vector2<f64>> {
        self.project_with_jacobian(p_cam).map(|(px, _)| px)
    }

    /// Pixel of `p_cam` and the Jacobian `∂pixel/∂p_cam` (2×3, pixels per metre).
    fn project_with_jacobian(&self, p_cam: &Vector3<f64>)
        -> Option<(Vector2<f64>, Matrix2x3<f64>)>;

    /// Unit ray (camera frame) through the pixel `(col, row)`.
    fn unproject(&self, pixel: &Vector2<f64>) -> Option<Vector3<f64>>;

    /// `true` when `p_cam` lies within the field of view (not checking the image).
    fn in_fov(&self, p_cam: &Vector3<f64>) -> bool {
        p_cam.iter().all(|v| v.is_finite())
            && p_cam.norm_squared() > 0.0
            && angle_from_axis(p_cam) <= 0.5 * self.max_fov()
    }
}

/// Any of omnislam's camera models, chosen at run time (from a config file).
/// (No boxing in a no-alloc core: the OCam variant's fixed-capacity
/// polynomials make it the largest.)
#[allow(clippy::large_enum_variant)]
#[derive(Clone, Debug, PartialEq)]
pub enum Camera {
    /// Scaramuzza / OCamCalib.
    Ocam(Ocam),
    /// Double sphere (Usenko et al.).
    DoubleSphere(DoubleSphere),
    /// Kannala–Brandt (Kalibr "equidistant"), atan2 form.
    KannalaBrandt(KannalaBrandt),
    /// Extended unified camera model.
    Eucm(Eucm),
}

impl Camera {
    /// The model's name as configs spell it: `ocam`, `ds`, `kb`, `eucm`.
    pub fn model_name(&self) -> &'static str {
        match self {
            Self::Ocam(_) => "ocam",
            Self::DoubleSphere(_) => "ds",
            Self::KannalaBrandt(_) => "kb",
            Self::Eucm(_) => "eucm",
        }
    }
}

macro_rules! dispatch {
    ($self:ident, $m:ident => $e:expr) => {
        match $self {
            Camera::Ocam($m) => $e,
            Camera::DoubleSphere($m) => $e,
            Camera::KannalaBrandt($m) => $e,
            Camera::Eucm($m) => $e,
        }
    };
}

impl CameraModel for Camera {
    fn image_size(&self) -> ImageSize {
        dispatch!(self, m => m.image_size())
    }
    fn max_fov(&self) -> f64 {
        dispatch!(self, m => m.max_fov())
    }
    fn project(&self, p_cam: &Vector3<f64>) -> Option<Vector2<f64>> {
        dispatch!(self, m => m.project(p_cam))
    }
    fn project_with_jacobian(
        &self,
        p_cam: &Vector3<f64>,
    ) -> Option<(Vector2<f64>, Matrix2x3<f64>)> {
        dispatch!(self, m => m.project_with_jacobian(p_cam))
    }
    fn unproject(&self, pixel: &Vector2<f64>) -> Option<Vector3<f64>> {
        dispatch!(self, m => m.unproject(pixel))
    }
}

/// Compile-time check that every model offers the same interface.
const _: () = {
    const fn assert_model<T: CameraModel>() {}
    assert_model::<Ocam>();
    assert_model::<DoubleSphere>();
    assert_model::<KannalaBrandt>();
    assert_model::<Eucm>();
};
