//! Frame-set synchronisation.

pub mod frame_sync;

pub use frame_sync::{FrameSync, PushOutcome, SyncConfig, SyncError, SyncMode, SyncStats};
