//! The crate's error type.

use ash::vk;

/// Why a Vulkan step failed.
#[derive(Debug)]
pub enum VkError {
    /// No Vulkan loader (`libvulkan.so.1`), no driver, or no usable device:
    /// the message says which, and how to install lavapipe.
    NoVulkan(String),
    /// The device selected by `OMNISLAM_VULKAN_DEVICE` does not exist.
    NoSuchDevice(String),
    /// A Vulkan call failed.
    Call {
        /// What was being done.
        what: &'static str,
        /// The Vulkan result code.
        result: vk::Result,
    },
    /// A request the kernels do not support (a camera model without a GPU
    /// lookup kernel, a buffer beyond the device's limits, …).
    Unsupported(String),
    /// Input of the wrong size or content.
    BadInput(String),
}

impl core::fmt::Display for VkError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::NoVulkan(m) => write!(
                f,
                "no Vulkan driver available ({m}); on Debian install `libvulkan1 mesa-vulkan-drivers` for lavapipe"
            ),
            Self::NoSuchDevice(m) => write!(f, "{m}"),
            Self::Call { what, result } => write!(f, "{what} failed: {result}"),
            Self::Unsupported(m) => write!(f, "unsupported: {m}"),
            Self::BadInput(m) => write!(f, "bad input: {m}"),
        }
    }
}

impl std::error::Error for VkError {}

/// Maps a Vulkan result to [`VkError::Call`].
pub(crate) fn call<T>(what: &'static str, r: Result<T, vk::Result>) -> Result<T, VkError> {
    r.map_err(|result| VkError::Call { what, result })
}
