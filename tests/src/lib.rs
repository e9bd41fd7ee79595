//! # omnislam-tests
//!
//! End-to-end and cross-crate tests (in `tests/tests/`: the CPU–Vulkan
//! parity of every sweep stage, the pipeline sim → depth → map → eval
//! through the library calls) and the hardware-in-the-loop scripts (in
//! `tests/hil/`). This library holds the helpers they share.

use omnislam_sim::samples::skip;
use omnislam_vulkan::Context;
use std::path::PathBuf;

/// A Vulkan context on the default device (or `OMNISLAM_VULKAN_DEVICE`'s),
/// or `None` after a loud skip ([`skip`]: a failure under `CI=true`).
pub fn vulkan() -> Option<Context> {
    match Context::new(None) {
        Ok(c) => Some(c),
        Err(e) => {
            skip(&format!("no Vulkan device ({e})"));
            None
        }
    }
}

/// A fresh, empty folder for the test `name` under the system's temporary
/// folder (one per process, so that parallel runs do not meet).
pub fn scratch_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("omnislam-tests-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap_or_else(|e| panic!("creating {}: {e}", dir.display()));
    dir
}
