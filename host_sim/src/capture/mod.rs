//! Capture from the rig's V4L2 cameras into a dataset: the trigger a
//! session fires ([`trigger`]) and the session itself ([`session`]: open,
//! run, health, close), on the board layer ([`omnislam_board`]).
//! `omnislam capture` is a session with its options parsed.

pub mod session;
pub mod trigger;

pub use session::{CaptureParams, CaptureReport, CaptureSession};
pub use trigger::TriggerSpec;
