//! Locating the real rig samples (`../shared/data`) for tests.
//!
//! Tests find the samples through the `OMNISLAM_SAMPLES` environment variable
//! or the `shared/data` folder beside the repository. Where neither exists (a
//! user's bare clone) a test says loudly that it was skipped; under `CI=true`
//! a missing sample is a failure, so CI can never pass without them.

use std::path::PathBuf;

/// The folder holding the real samples, if it can be found.
pub fn samples_dir() -> Option<PathBuf> {
    if let Some(dir) = std::env::var_os("OMNISLAM_SAMPLES") {
        let dir = PathBuf::from(dir);
        return dir.is_dir().then_some(dir);
    }
    // host_sim/ → repository root → its parent, which holds shared/.
    let here = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let dir = here.parent()?.parent()?.join("shared").join("data");
    dir.is_dir().then_some(dir)
}

/// The sample `name` (e.g. `"itbt_sample"`), or `None` after printing a loud
/// skip notice. Panics under `CI=true` when the sample is missing.
pub fn sample(name: &str) -> Option<PathBuf> {
    let found = samples_dir().map(|d| d.join(name)).filter(|d| d.is_dir());
    if found.is_none() {
        let msg = format!(
            "real sample `{name}` not found (set OMNISLAM_SAMPLES or put shared/data beside the repo)"
        );
        if std::env::var("CI").is_ok_and(|v| v == "true") {
            panic!("{msg}: a missing sample fails under CI=true");
        }
        eprintln!("SKIPPED: {msg}");
    }
    found
}
