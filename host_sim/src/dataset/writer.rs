//! Writing a dataset in the OmniMVS layout.

use super::error::DatasetError;
use super::img_fmt::image_path;
use super::{GT_DEPTH_DIR, GT_TRAJECTORY, SCENE_JSON, WRITER_IMG_FMT};
use crate::calib::{omnimvs, RigConfig};
use crate::io::{write_tiff_f32, write_tum, MapF32, TumPose};
use image::codecs::png::{CompressionType, FilterType, PngEncoder};
use image::{ExtendedColorType, ImageEncoder};
use std::path::{Path, PathBuf};

/// Writes one dataset folder.
#[derive(Clone, Debug)]
pub struct DatasetWriter {
    dir: PathBuf,
    config: RigConfig,
}

fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> DatasetError + '_ {
    move |source| DatasetError::Io {
        path: path.to_owned(),
        source,
    }
}

impl DatasetWriter {
    /// Creates `dir` with `config.yaml` (the rig `config` with
    /// `img_fmt: cam%d/%05d.png`, masks `mask<id>.png` and `dataset.start:
    /// 1, step: 1, end: frames`), the camera folders and the ground-truth
    /// folder.
    pub fn create(dir: &Path, config: &RigConfig, frames: usize) -> Result<Self, DatasetError> {
        let mut config = config.clone();
        config.img_fmt = WRITER_IMG_FMT.to_owned();
        for (k, cam) in config.cameras.iter_mut().enumerate() {
            if cam.img_dir.is_empty() {
                cam.img_dir = format!("cam{}", k + 1);
            }
            cam.invalid_mask = Some(format!("mask{}.png", cam.cam_id));
        }
        std::fs::create_dir_all(dir).map_err(io_err(dir))?;
        let w = Self {
            dir: dir.to_owned(),
            config,
        };
        for k in 0..w.config.cameras.len() {
            let img = w.image_path(k, 1)?;
            if let Some(parent) = img.parent() {
                std::fs::create_dir_all(parent).map_err(io_err(parent))?;
            }
        }
        let gt = dir.join(GT_DEPTH_DIR);
        std::fs::create_dir_all(&gt).map_err(io_err(&gt))?;
        let text = omnimvs::format_config(&w.config);
        let range = format!("  start: 1\n  step: 1\n  end: {frames}\n");
        let text = match text.find("\ncameras:") {
            Some(at) => format!(
                "{}\n{}{}",
                &text[..at],
                range.trim_end_matches('\n'),
                &text[at..]
            ),
            None => text,
        };
        let cfg = dir.join("config.yaml");
        std::fs::write(&cfg, text).map_err(io_err(&cfg))?;
        Ok(w)
    }

    /// The rig config as written.
    pub fn config(&self) -> &RigConfig {
        &self.config
    }

    /// The folder.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Path of camera `cam`'s (0-based) image of frame number `number`.
    pub fn image_path(&self, cam: usize, number: u64) -> Result<PathBuf, DatasetError> {
        image_path(&self.dir, &self.config, cam, number)
    }

    /// Writes camera `cam`'s image of frame number `number` (8-bit grey).
    pub fn write_image(
        &self,
        cam: usize,
        number: u64,
        data: &[u8],
        width: usize,
        height: usize,
    ) -> Result<(), DatasetError> {
        write_png(&self.image_path(cam, number)?, data, width, height)
    }

    /// Writes camera `cam`'s invalid mask (255 = outside the field of view).
    pub fn write_mask(
        &self,
        cam: usize,
        invalid: &[u8],
        width: usize,
        height: usize,
    ) -> Result<(), DatasetError> {
        let name = self.config.cameras[cam]
            .invalid_mask
            .clone()
            .unwrap_or_else(|| format!("mask{}.png", cam + 1));
        write_png(&self.dir.join(name), invalid, width, height)
    }

    /// Writes the ground-truth inverse depth of frame number `number`.
    pub fn write_gt_inverse_depth(&self, number: u64, map: &MapF32) -> Result<(), DatasetError> {
        Ok(write_tiff_f32(
            &self
                .dir
                .join(GT_DEPTH_DIR)
                .join(format!("{number:05}.tiff")),
            map,
        )?)
    }

    /// Writes the ground-truth trajectory.
    pub fn write_trajectory(&self, poses: &[TumPose]) -> Result<(), DatasetError> {
        Ok(write_tum(&self.dir.join(GT_TRAJECTORY), poses)?)
    }

    /// Writes `scene.json` (pretty-printed).
    pub fn write_scene_json(&self, value: &serde_json::Value) -> Result<(), DatasetError> {
        let path = self.dir.join(SCENE_JSON);
        let mut text = serde_json::to_string_pretty(value).map_err(|e| DatasetError::Format {
            path: path.clone(),
            message: e.to_string(),
        })?;
        text.push('\n');
        std::fs::write(&path, text).map_err(io_err(&path))
    }
}

/// Writes an 8-bit grey PNG (fast deflate, deterministic).
pub fn write_png(
    path: &Path,
    data: &[u8],
    width: usize,
    height: usize,
) -> Result<(), DatasetError> {
    let file = std::fs::File::create(path).map_err(io_err(path))?;
    let enc = PngEncoder::new_with_quality(
        std::io::BufWriter::new(file),
        CompressionType::Fast,
        FilterType::Sub,
    );
    enc.write_image(data, width as u32, height as u32, ExtendedColorType::L8)
        .map_err(|source| DatasetError::Image {
            path: path.to_owned(),
            source,
        })
}
