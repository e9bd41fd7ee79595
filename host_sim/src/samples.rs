//! Locating the real rig samples (`../shared/data`) for tests, and making a
//! test that ran nothing for want of them (or of another resource, such as a
//! Vulkan driver) visible.
//!
//! Tests find the samples through the `OMNISLAM_SAMPLES` environment variable
//! or the `shared/data` folder beside the repository. Where neither exists (a
//! user's bare clone) a test is skipped: [`skip`] prints a `SKIPPED` line and
//! appends it to the skip list (see [`skips_file`]), which `scripts/test.sh`
//! clears before the tests and lists after them, since the test harness
//! captures what a passing test prints. Under `CI=true` a skip is a failure,
//! so CI can never pass without the samples.

use std::io::Write;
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

/// The sample `name` (e.g. `"itbt_sample"`), or `None` after [`skip`]
/// recorded the skip. Panics under `CI=true` when the sample is missing.
pub fn sample(name: &str) -> Option<PathBuf> {
    let found = samples_dir().map(|d| d.join(name)).filter(|d| d.is_dir());
    if found.is_none() {
        skip(&format!(
            "real sample `{name}` not found (set OMNISLAM_SAMPLES or put shared/data beside the repo)"
        ));
    }
    found
}

/// The file the skips are appended to: `OMNISLAM_SKIPS_FILE` when set, else
/// `omnislam-skips.txt` in `CARGO_TARGET_DIR` or the workspace's `target/`.
pub fn skips_file() -> PathBuf {
    if let Some(file) = std::env::var_os("OMNISLAM_SKIPS_FILE") {
        return PathBuf::from(file);
    }
    let target = std::env::var_os("CARGO_TARGET_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| {
            PathBuf::from(env!("CARGO_MANIFEST_DIR"))
                .join("..")
                .join("target")
        });
    target.join("omnislam-skips.txt")
}

/// Reports that the running test skips its checks because `reason` (a
/// missing sample, no Vulkan device): prints `SKIPPED: <test>: <reason>` and
/// appends that line to [`skips_file`]. Panics under `CI=true`, where a skip
/// is a failure.
pub fn skip(reason: &str) {
    if std::env::var("CI").is_ok_and(|v| v == "true") {
        panic!("{reason}: a skip fails under CI=true");
    }
    // libtest names each test's thread after the test.
    let thread = std::thread::current();
    let line = format!("SKIPPED: {}: {reason}", thread.name().unwrap_or("?"));
    eprintln!("{line}");
    let file = skips_file();
    let appended = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(&file)
        .and_then(|mut f| f.write_all(format!("{line}\n").as_bytes()));
    if let Err(e) = appended {
        eprintln!("(could not record the skip in {}: {e})", file.display());
    }
}
