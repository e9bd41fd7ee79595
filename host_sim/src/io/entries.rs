//! Removing a tool's own entries from an output folder before it writes
//! there again, so that nothing of a former run mixes with the new one.

use std::path::{Path, PathBuf};

/// Removes those of `names` (entries of `dir`: folders with their
/// contents, files) that exist; a link is removed, not followed. Returns
/// the paths removed, or the first path that could not be removed with
/// its error. Nothing else in `dir` is touched.
pub fn remove_entries<S: AsRef<str>>(
    dir: &Path,
    names: &[S],
) -> Result<Vec<PathBuf>, (PathBuf, std::io::Error)> {
    let mut removed = Vec::new();
    for name in names {
        let path = dir.join(name.as_ref());
        let Ok(meta) = std::fs::symlink_metadata(&path) else {
            continue;
        };
        let result = if meta.is_dir() {
            std::fs::remove_dir_all(&path)
        } else {
            std::fs::remove_file(&path)
        };
        match result {
            Ok(()) => removed.push(path),
            Err(e) => return Err((path, e)),
        }
    }
    Ok(removed)
}
