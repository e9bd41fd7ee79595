//! V4L2 by raw ioctls: the kernel ABI (`abi`), the ioctl requests
//! (`ioctl`), a streaming node (`device`), its controls (`controls`) and
//! conversions of the supported pixel formats to grey (`format`).

pub mod abi;
pub mod controls;
pub mod device;
pub mod format;
pub mod ioctl;

pub use controls::{ControlInfo, ControlKind};
pub use device::{BufferLease, Dequeued, Device, DeviceInfo, FormatDesc, Port};
pub use format::{ConvertError, PixelFormat};

use std::path::PathBuf;

/// Why a V4L2 operation failed.
#[derive(Debug, thiserror::Error)]
pub enum V4l2Error {
    /// The node could not be opened.
    #[error("cannot open {path}: {source}")]
    Open {
        /// The node's path.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// An ioctl (or mmap/poll) failed.
    #[error("VIDIOC_{op} failed: {errno}")]
    Ioctl {
        /// The request's name without `VIDIOC_`.
        op: &'static str,
        /// The error number.
        errno: nix::errno::Errno,
    },
    /// The device is gone (`ENODEV`: unplugged or unregistered).
    #[error("device disconnected")]
    Disconnected,
    /// `poll` reported an error condition on the node.
    #[error("poll reported an error condition (revents {0:#x})")]
    PollError(i16),
    /// The node is neither a video capture nor a video output node.
    #[error("{0} is not a video capture or output node")]
    NotVideo(PathBuf),
    /// The node cannot stream.
    #[error("{0} does not support streaming I/O")]
    NoStreaming(PathBuf),
    /// The driver refused the pixel format.
    #[error("pixel format {0:#010x} not supported")]
    UnsupportedFormat(u32),
    /// No control of that name.
    #[error("no control named {0:?}")]
    NoSuchControl(String),
    /// No input/output of that name.
    #[error("no input/output named {0:?}")]
    NoSuchPort(String),
    /// The driver gave no buffers.
    #[error("the driver gave no buffers")]
    NoBuffers,
    /// A buffer index that is not the application's to use.
    #[error("buffer {0} is not held by the application")]
    BadBuffer(u32),
    /// No frame arrived in time.
    #[error("no frame within {0:?}")]
    Timeout(std::time::Duration),
}

impl V4l2Error {
    /// True when the node should be closed and opened again (it vanished,
    /// its descriptor went bad, or it stopped delivering frames).
    pub fn needs_reopen(&self) -> bool {
        use nix::errno::Errno;
        match self {
            Self::Disconnected | Self::PollError(_) | Self::Timeout(_) | Self::Open { .. } => true,
            Self::Ioctl { errno, .. } => matches!(
                errno,
                Errno::ENOTTY
                    | Errno::EBADF
                    | Errno::EIO
                    | Errno::ENODEV
                    | Errno::EPIPE
                    | Errno::EINVAL
            ),
            _ => false,
        }
    }
}
