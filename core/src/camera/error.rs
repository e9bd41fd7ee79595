//! Errors in camera parameters.

/// Why a camera model could not be built from its parameters. `field` names
/// the parameter (as the calibration files spell it) so that readers can
/// report the file and the field.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum CameraError {
    /// A parameter is NaN or infinite.
    NonFinite {
        /// The offending parameter.
        field: &'static str,
    },
    /// Image width or height is zero.
    ZeroImageSize,
    /// A polynomial has no coefficients, or more than the model holds.
    PolynomialLength {
        /// The offending polynomial.
        field: &'static str,
        /// Its number of coefficients.
        len: usize,
        /// The largest number the model holds.
        capacity: usize,
    },
    /// The OCam affine matrix `[[c, d], [e, 1]]` is singular (`c − d·e ≈ 0`).
    SingularAffine,
    /// A parameter is outside its valid range.
    OutOfRange {
        /// The offending parameter.
        field: &'static str,
        /// What the valid range is.
        expected: &'static str,
    },
}

impl core::fmt::Display for CameraError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::NonFinite { field } => write!(f, "`{field}` holds a NaN or infinite value"),
            Self::ZeroImageSize => write!(f, "image size has a zero width or height"),
            Self::PolynomialLength {
                field,
                len,
                capacity,
            } => write!(
                f,
                "`{field}` has {len} coefficients; between 1 and {capacity} are supported"
            ),
            Self::SingularAffine => write!(f, "`affine` [c, d, e] is not invertible (c − d·e ≈ 0)"),
            Self::OutOfRange { field, expected } => write!(f, "`{field}` must be {expected}"),
        }
    }
}

impl core::error::Error for CameraError {}

/// Checks that every value of `values` is finite.
pub(crate) fn check_finite(field: &'static str, values: &[f64]) -> Result<(), CameraError> {
    if values.iter().all(|v| v.is_finite()) {
        Ok(())
    } else {
        Err(CameraError::NonFinite { field })
    }
}

/// Checks a field of view (radians, full angle) for `(0, 2π]`.
pub(crate) fn check_fov(max_fov: f64) -> Result<(), CameraError> {
    check_finite("max_fov", &[max_fov])?;
    if max_fov > 0.0 && max_fov <= core::f64::consts::TAU {
        Ok(())
    } else {
        Err(CameraError::OutOfRange {
            field: "max_fov",
            expected: "in (0°, 360°]",
        })
    }
}
