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

/// An output folder that a tool owns some entries of: `marker` (a file in
/// it) says the folder is the tool's, `entries` are what the tool writes.
#[derive(Clone, Copy, Debug)]
pub struct OwnedDir<'a> {
    /// The tool's name for messages (`demo`, `run`).
    pub tool: &'a str,
    /// The marker file's name.
    pub marker: &'a str,
    /// The entries the tool writes there.
    pub entries: &'a [&'a str],
}

impl OwnedDir<'_> {
    /// Makes `out` ready for a run: a former run's entries are removed
    /// (their files would mix with this run's: more depth maps than poses,
    /// frames of another scene), other files are left alone, and a folder
    /// that is not the tool's but holds an entry of the same name as one is
    /// refused (it is somebody's). Then `out` is marked as the tool's.
    pub fn prepare(&self, out: &Path) -> anyhow::Result<()> {
        use anyhow::Context;
        let tool = self.tool;
        if out.exists() && !out.is_dir() {
            anyhow::bail!("--out {} exists and is not a folder", out.display());
        }
        if out.join(self.marker).is_file() {
            remove_entries(out, self.entries).map_err(|(path, e)| {
                anyhow::Error::new(e).context(format!("removing {}", path.display()))
            })?;
        } else if let Some(own) = self.entries.iter().find(|own| out.join(own).exists()) {
            anyhow::bail!(
                "--out {} holds `{own}` but is not a {tool}'s folder (no {}): \
                 choose another --out",
                out.display(),
                self.marker
            );
        }
        std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
        std::fs::write(
            out.join(self.marker),
            format!(
                "written by `omnislam {tool}`, which replaces its own entries here on its next run\n"
            ),
        )
        .with_context(|| format!("marking {}", out.display()))?;
        Ok(())
    }
}
