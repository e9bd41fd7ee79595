//! Calibration I/O: the OmniMVS `config.yaml`, OCamCalib `calib_results.txt`
//! files with a rig pose file, Kalibr `camchain.yaml`, and the built-in
//! default rig. Every reader produces the same [`RigConfig`].
//!
//! Errors are [`CalibError`]s that name the file and the field
//! (`cameras[2].poly`), never panics.

mod default_rig;
mod error;
pub mod kalibr;
pub mod ocamcalib;
pub mod omnimvs;
pub mod quality;
mod rig_config;
pub mod rig_diff;
mod yaml;

pub use default_rig::{default_rig, DEFAULT_MIN_DEPTH};
pub use error::{CalibError, FieldProblem};
pub use rig_config::{CameraConfig, RigConfig, RIG_CAMERAS};

use std::path::Path;

/// The rig a command runs on: the rig file at `path` (any format
/// [`read_rig_file`] reads) or, without one, the built-in [`default_rig`].
pub fn load_rig(path: Option<&Path>) -> Result<RigConfig, CalibError> {
    match path {
        Some(path) => read_rig_file(path),
        None => Ok(default_rig()),
    }
}

/// Reads any supported rig description: a YAML file (extension `.yaml` or
/// `.yml` in any case, or any file with a top-level `cameras:` or `cam0:`
/// line) with `cameras:` is an OmniMVS config, one with `cam0:` a Kalibr
/// camchain; any other file is an OCamCalib rig file (see [`ocamcalib`]).
pub fn read_rig_file(path: &Path) -> Result<RigConfig, CalibError> {
    let text = std::fs::read_to_string(path).map_err(|source| CalibError::Io {
        file: path.to_owned(),
        source,
    })?;
    parse_rig_text(&text, path)
}

/// Parses the text of a rig file read from `path` (the extension and the
/// folder matter: see [`read_rig_file`]; an OCamCalib rig file's
/// `calib_results.txt` files are read relative to `path`).
pub fn parse_rig_text(text: &str, path: &Path) -> Result<RigConfig, CalibError> {
    let yaml_extension = path
        .extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case("yaml") || e.eq_ignore_ascii_case("yml"));
    let yaml_keys = text
        .lines()
        .any(|l| l.starts_with("cameras:") || l.starts_with("cam0:"));
    let is_yaml = yaml_extension || yaml_keys;
    if !is_yaml {
        return ocamcalib::parse_rig_file(text, path);
    }
    let doc = yaml::Document::parse(text, path)?;
    if doc.root().has("cameras") {
        omnimvs::from_document(&doc)
    } else if doc.root().has("cam0") {
        kalibr::from_document(&doc)
    } else {
        Err(CalibError::field(path, "cameras", FieldProblem::Missing))
    }
}
