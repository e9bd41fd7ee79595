//! # omnislam-board
//!
//! The thin board layer: V4L2 capture of the rig's cameras (mmap streaming
//! by raw ioctls, [`v4l2`]), the trigger (a GPIO line through
//! `embedded-hal`, a V4L2 button control, or free running, [`trigger`]),
//! frame-set synchronisation with drop, duplicate and skew detection
//! ([`sync`]), device health ([`health`]) and the capture loop tying them
//! together ([`rig`]). Frame sets ([`FrameSet`]) are what `host_sim` and
//! `core` consume: zero-copy [`omnislam_core::image::ImageView`]s into the
//! driver's mmap buffers where the format allows.
//!
//! Logging goes through `log`; with the `defmt` feature, through `defmt`.

mod log;

pub mod frame_set;
pub mod health;
pub mod rig;
pub mod sync;
pub mod trigger;
pub mod v4l2;

pub use frame_set::{Frame, FrameMeta, FrameSet, Timestamped};
pub use rig::{CameraConfig, CaptureConfig, CaptureRig, CaptureRigError, DropFilter, FrameKey};
pub use sync::{FrameSync, SyncConfig, SyncMode, SyncStats};
pub use trigger::{
    CdevPin, ControlTrigger, FreeRunning, GpioTrigger, StdDelay, Trigger, TriggerRate,
};
