//! The rig description that every calibration reader produces.

use super::error::{CalibError, FieldProblem};
use omnislam_core::camera::{Camera, Rig};
use omnislam_core::math::Se3;
use std::path::{Path, PathBuf};

/// The number of cameras of an omnislam rig.
pub const RIG_CAMERAS: usize = 4;

/// One camera of a rig description.
#[derive(Clone, Debug, PartialEq)]
pub struct CameraConfig {
    /// The camera's id as the file numbers it (OmniMVS `cam_id`, 1-based).
    pub cam_id: u32,
    /// Folder of its images inside a dataset (`cam1`, …).
    pub img_dir: String,
    /// The camera model.
    pub model: Camera,
    /// Cam→rig pose: `p_rig = T_rig_cam · p_cam` (metres).
    pub T_rig_cam: Se3,
    /// Mask of invalid pixels (relative to the dataset), if the file names one.
    pub invalid_mask: Option<String>,
}

/// A rig description: cameras, sweep settings and where it came from.
#[derive(Clone, Debug, PartialEq)]
pub struct RigConfig {
    /// The cameras, in file order.
    pub cameras: Vec<CameraConfig>,
    /// Closest sweep depth, metres (OmniMVS `config.omnimvs_sweep_min_depth`).
    pub min_depth: f64,
    /// Image file pattern inside a dataset, e.g. `cam%d/%05d.png` (OmniMVS
    /// `dataset.img_fmt`).
    pub img_fmt: String,
    /// The file it was read from (`None` for the built-in rig).
    pub source: Option<PathBuf>,
}

impl RigConfig {
    /// The core rig of exactly [`RIG_CAMERAS`] cameras.
    pub fn rig(&self) -> Result<Rig<RIG_CAMERAS>, CalibError> {
        let file = self
            .source
            .clone()
            .unwrap_or_else(|| PathBuf::from("<built-in rig>"));
        if self.cameras.len() != RIG_CAMERAS {
            return Err(CalibError::CameraCount {
                file,
                expected: RIG_CAMERAS,
                found: self.cameras.len(),
            });
        }
        Rig::from_cameras(self.cameras.iter().map(|c| (c.model.clone(), c.T_rig_cam))).map_err(
            |_| CalibError::CameraCount {
                file,
                expected: RIG_CAMERAS,
                found: self.cameras.len(),
            },
        )
    }

    /// A display name: the source file, or `built-in default rig`.
    pub fn name(&self) -> String {
        self.source.as_deref().map_or_else(
            || "built-in default rig".to_owned(),
            |p| p.display().to_string(),
        )
    }

    /// Checks settings shared by all readers.
    pub(crate) fn validate(self, file: &Path) -> Result<Self, CalibError> {
        if !(self.min_depth.is_finite() && self.min_depth > 0.0) {
            return Err(CalibError::field(
                file,
                "config.omnimvs_sweep_min_depth",
                FieldProblem::Invalid("must be a positive number of metres".into()),
            ));
        }
        if self.cameras.len() != RIG_CAMERAS {
            return Err(CalibError::CameraCount {
                file: file.to_owned(),
                expected: RIG_CAMERAS,
                found: self.cameras.len(),
            });
        }
        for (k, cam) in self.cameras.iter().enumerate() {
            // Ids name the image folders and masks (`cam<id>/`): a repeated
            // one would write two cameras' images into one folder.
            if cam.cam_id == 0 || self.cameras[..k].iter().any(|c| c.cam_id == cam.cam_id) {
                return Err(CalibError::field(
                    file,
                    format!("cameras[{k}].cam_id"),
                    FieldProblem::Invalid(format!(
                        "{} must be at least 1 and differ from the other cameras' ids",
                        cam.cam_id
                    )),
                ));
            }
            // A pose whose rotation or translation overflowed to NaN/∞ (a
            // huge axis-angle) would project every point to NaN.
            let t = &cam.T_rig_cam;
            let finite = t.translation.iter().all(|v| v.is_finite())
                && t.rotation.matrix().iter().all(|v| v.is_finite())
                && t.translation.norm() <= 1.0e6;
            if !finite {
                return Err(CalibError::field(
                    file,
                    format!("cameras[{k}].pose"),
                    FieldProblem::Invalid(
                        "rotation and translation must be finite (translation within 1000 km)"
                            .into(),
                    ),
                ));
            }
        }
        Ok(self)
    }
}
