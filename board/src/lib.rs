//! # omnislam-board
//!
//! The thin board layer: V4L2 capture of the rig's cameras (mmap streaming
//! by raw ioctls), the trigger (a GPIO line through `embedded-hal`, a V4L2
//! button control, or free running), frame-set synchronisation with drop,
//! duplicate and skew detection, and device health.

pub mod v4l2;

mod log;

pub mod frame_set;
pub mod sync;

pub use frame_set::{Frame, FrameMeta, FrameSet, Timestamped};
pub use sync::{FrameSync, SyncConfig, SyncMode, SyncStats};
pub mod trigger;
pub use trigger::{ControlTrigger, FreeRunning, GpioTrigger, Trigger, TriggerRate};
