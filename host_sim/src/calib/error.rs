//! Typed calibration errors that name the file and the field.

use omnislam_core::camera::CameraError;
use std::path::PathBuf;

/// What is wrong with one field of a calibration file.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FieldProblem {
    /// The field is absent.
    #[error("missing")]
    Missing,
    /// The field has the wrong YAML/text type.
    #[error("expected {expected}")]
    WrongType {
        /// What was expected ("a number", "a list of 6 numbers", …).
        expected: &'static str,
    },
    /// A list has the wrong number of entries.
    #[error("expected {expected} entries, found {found}")]
    WrongLength {
        /// The number expected (as text: "6", "the leading count 5", …).
        expected: String,
        /// The number found.
        found: usize,
    },
    /// A NaN or infinite value.
    #[error("holds a NaN or infinite value")]
    NonFinite,
    /// A value outside its valid range.
    #[error("{0}")]
    Invalid(String),
    /// The camera model rejects the parameters.
    #[error("{0}")]
    Model(CameraError),
}

/// Why a calibration could not be read or written.
#[derive(Debug, thiserror::Error)]
pub enum CalibError {
    /// The file could not be read or written.
    #[error("{}: {source}", file.display())]
    Io {
        /// The file.
        file: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// The file is not well-formed YAML (or text of the expected layout).
    #[error("{}: malformed: {message}", file.display())]
    Syntax {
        /// The file.
        file: PathBuf,
        /// The parser's message, with its line and column.
        message: String,
    },
    /// One field is wrong.
    #[error("{}: field `{field}`: {problem}", file.display())]
    Field {
        /// The file.
        file: PathBuf,
        /// The field's path, e.g. `cameras[2].poly`.
        field: String,
        /// What is wrong with it.
        problem: FieldProblem,
    },
    /// The file describes a number of cameras other than the rig's.
    #[error("{}: {found} cameras, but the rig has {expected}", file.display())]
    CameraCount {
        /// The file.
        file: PathBuf,
        /// The rig's camera count.
        expected: usize,
        /// The number in the file.
        found: usize,
    },
}

impl CalibError {
    /// A [`CalibError::Field`].
    pub fn field(file: &std::path::Path, field: impl Into<String>, problem: FieldProblem) -> Self {
        Self::Field {
            file: file.to_owned(),
            field: field.into(),
            problem,
        }
    }

    /// The field path, when the error is about one field.
    pub fn field_name(&self) -> Option<&str> {
        match self {
            Self::Field { field, .. } => Some(field),
            _ => None,
        }
    }
}

/// The calibration field that a camera-model error is about.
pub(crate) fn model_field(e: CameraError) -> &'static str {
    match e {
        CameraError::NonFinite { field }
        | CameraError::PolynomialLength { field, .. }
        | CameraError::OutOfRange { field, .. } => field,
        CameraError::ZeroImageSize => "image_size",
        CameraError::SingularAffine => "affine",
    }
}

/// Largest image side a calibration may name (pixels).
pub const MAX_IMAGE_SIDE: u32 = 16384;

/// An image size from numbers as read (`width`, `height`): both positive
/// integers of at most [`MAX_IMAGE_SIDE`], else the problem to report.
pub(crate) fn image_size(
    width: f64,
    height: f64,
) -> Result<omnislam_core::camera::ImageSize, FieldProblem> {
    // At most MAX_IMAGE_SIDE: larger calibrations are no camera's and would
    // make every per-pixel table (masks, round trips) take minutes.
    let ok = |v: f64| v.fract() == 0.0 && v >= 1.0 && v <= f64::from(MAX_IMAGE_SIDE);
    if ok(width) && ok(height) {
        Ok(omnislam_core::camera::ImageSize {
            width: width as u32,
            height: height as u32,
        })
    } else {
        Err(FieldProblem::Invalid(format!(
            "must be two positive integers of at most {MAX_IMAGE_SIDE}"
        )))
    }
}
