//! Errors of dataset I/O.

use std::path::PathBuf;

/// Why a dataset could not be read or written.
#[derive(Debug, thiserror::Error)]
pub enum DatasetError {
    /// A file or folder could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The path.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// The rig config is invalid.
    #[error(transparent)]
    Calib(#[from] crate::calib::CalibError),
    /// An image could not be decoded or encoded.
    #[error("{path}: {source}")]
    Image {
        /// The image.
        path: PathBuf,
        /// The cause.
        source: image::ImageError,
    },
    /// A float TIFF could not be read or written.
    #[error(transparent)]
    Tiff(#[from] crate::io::TiffF32Error),
    /// A TUM trajectory could not be read or written.
    #[error(transparent)]
    Tum(#[from] crate::io::TumError),
    /// A `dataset:` entry of the config or an `img_fmt` is malformed.
    #[error("{path}: {message}")]
    Format {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// An image has another size than its camera.
    #[error("{path}: image is {got:?}, the camera expects {expected:?} (width, height)")]
    Size {
        /// The image.
        path: PathBuf,
        /// The camera's size.
        expected: (usize, usize),
        /// The file's size.
        got: (usize, usize),
    },
    /// A frame index beyond the dataset.
    #[error("frame {index} is out of range (the dataset has {len})")]
    FrameOutOfRange {
        /// The index asked for.
        index: usize,
        /// The number of frames.
        len: usize,
    },
}
