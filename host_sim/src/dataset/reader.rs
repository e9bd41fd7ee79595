//! Reading a dataset in the OmniMVS layout (real samples and simulator
//! output alike).

use super::error::DatasetError;
use super::grey::GreyImage;
use super::img_fmt::image_path;
use super::{GT_DEPTH_DIR, GT_TRAJECTORY, SCENE_JSON};
use crate::calib::{omnimvs, RigConfig};
use crate::io::{read_tiff_f32, read_tum, MapF32, TumPose};
use omnislam_core::camera::CameraModel;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// The frame numbers of a dataset: `start, start + step, …, ≤ end`
/// (OmniMVS `dataset.start/step/end`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct DatasetRange {
    /// First frame number.
    pub start: u64,
    /// Step between frame numbers (≥ 1).
    pub step: u64,
    /// Last frame number (inclusive).
    pub end: u64,
}

/// An opened dataset.
#[derive(Clone, Debug)]
pub struct Dataset {
    /// Its folder.
    pub dir: PathBuf,
    /// The rig, from `DIR/config.yaml`.
    pub config: RigConfig,
    /// Frame numbers, in order.
    pub frames: Vec<u64>,
    /// Where the frame numbers came from (`None`: found by scanning).
    pub range: Option<DatasetRange>,
}

fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> DatasetError + '_ {
    move |source| DatasetError::Io {
        path: path.to_owned(),
        source,
    }
}

/// `dataset.start`, `dataset.step` and `dataset.end` of a config, each optional.
type RangeFields = (Option<u64>, Option<u64>, Option<u64>);

/// Reads the [`RangeFields`] of the config at `path`.
fn read_range(path: &Path) -> Result<RangeFields, DatasetError> {
    let text = std::fs::read_to_string(path).map_err(io_err(path))?;
    let doc: serde_norway::Value =
        serde_norway::from_str(&text).map_err(|e| DatasetError::Format {
            path: path.to_owned(),
            message: e.to_string(),
        })?;
    let get = |key: &str| -> Result<Option<u64>, DatasetError> {
        match doc.get("dataset").and_then(|d| d.get(key)) {
            None | Some(serde_norway::Value::Null) => Ok(None),
            Some(v) => v.as_u64().map(Some).ok_or_else(|| DatasetError::Format {
                path: path.to_owned(),
                message: format!("dataset.{key} must be a non-negative integer"),
            }),
        }
    };
    Ok((get("start")?, get("step")?, get("end")?))
}

impl Dataset {
    /// Opens `dir`: reads `config.yaml` and determines the frames — from
    /// `dataset.start/step/end` when the config has them, else every frame
    /// number `start + k·step` (start default 1, step 1) that has an image
    /// for every camera, gaps skipped and incomplete frame sets dropped with
    /// a warning (see `scan_frames` in the source for why).
    pub fn open(dir: &Path) -> Result<Self, DatasetError> {
        let cfg_path = dir.join("config.yaml");
        let config = omnimvs::read_config(&cfg_path)?;
        let (start, step, end) = read_range(&cfg_path)?;
        let start = start.unwrap_or(1);
        let step = step.unwrap_or(1).max(1);
        let mut ds = Self {
            dir: dir.to_owned(),
            config,
            frames: Vec::new(),
            range: None,
        };
        match end {
            Some(end) => {
                let count = if end < start {
                    0
                } else {
                    (end - start) / step + 1
                };
                let listed = ds.entries_listing_frames(start, step)?;
                if count > listed {
                    return Err(DatasetError::Format {
                        path: cfg_path,
                        message: format!(
                            "dataset.start/step/end name {count} frames, but the folder \
                             listing camera {}'s images holds {listed} entries",
                            ds.config.cameras.first().map_or(1, |c| c.cam_id)
                        ),
                    });
                }
                ds.range = Some(DatasetRange { start, step, end });
                ds.frames = (start..=end).step_by(step as usize).collect();
            }
            None => ds.frames = ds.scan_frames(start, step)?,
        }
        Ok(ds)
    }

    /// The number of entries of the folder that lists the first camera's
    /// frames (the deepest folder holding both its image of `start` and of
    /// `start + step`), 0 when it does not exist. A `dataset.end` is checked
    /// against it before the frame numbers are allocated: every frame needs
    /// an entry there, so a range of more frames is wrong.
    fn entries_listing_frames(&self, start: u64, step: u64) -> Result<u64, DatasetError> {
        let first = self.image_path(0, start)?;
        let next = self.image_path(0, start.saturating_add(step))?;
        let mut folder = first.parent();
        while let Some(f) = folder {
            if next.starts_with(f) {
                break;
            }
            folder = f.parent();
        }
        let Some(folder) = folder else {
            return Ok(0);
        };
        Ok(std::fs::read_dir(folder).map_or(0, |entries| entries.count() as u64))
    }

    /// The frame numbers `start + k·step` whose images exist for every
    /// camera, found by listing the cameras' folders (a config without
    /// `dataset.end`).
    ///
    /// Gaps are skipped, not the end of the scan: OmniMVS frame numbers are
    /// file names, and what is read or written per frame (ground-truth
    /// depth `NNNNN.tiff`, `omnidepth`'s outputs) is keyed by that number,
    /// so every frame after a gap keeps its identity. A user who deleted a
    /// few bad frames, or copied a subset of a public set, expects the rest
    /// to be processed rather than silently cut at the first hole. A frame
    /// set with some but not all cameras' images cannot be used and is
    /// dropped with a warning naming it and the missing cameras, so a broken
    /// copy does not go unnoticed. To require an exact set of frames, give
    /// `dataset.end` in the config: then a missing image is an error when
    /// the frame is loaded.
    fn scan_frames(&self, start: u64, step: u64) -> Result<Vec<u64>, DatasetError> {
        let cams = self.config.cameras.len();
        // frame number -> which cameras have an image
        let mut found: BTreeMap<u64, Vec<bool>> = BTreeMap::new();
        for cam in 0..cams {
            let first = self.image_path(cam, start)?;
            let folder = first.parent().map(Path::to_path_buf).unwrap_or_default();
            if self.image_path(cam, start.saturating_add(step))?.parent() != Some(&*folder) {
                // The number is in a folder name: walk the numbers instead,
                // up to the first frame set no camera has.
                return self.walk_frames(start, step);
            }
            let Ok(entries) = std::fs::read_dir(&folder) else {
                continue;
            };
            for entry in entries {
                let entry = entry.map_err(io_err(&folder))?;
                let name = entry.file_name();
                let Some(name) = name.to_str() else {
                    continue;
                };
                for number in digit_runs(name) {
                    if number < start || (number - start) % step != 0 {
                        continue;
                    }
                    let path = folder.join(name);
                    if self.image_path(cam, number)? == path && path.is_file() {
                        found.entry(number).or_insert_with(|| vec![false; cams])[cam] = true;
                    }
                }
            }
        }
        let mut frames = Vec::with_capacity(found.len());
        let mut incomplete = Vec::new();
        for (number, have) in found {
            if have.iter().all(|&h| h) {
                frames.push(number);
            } else {
                let missing: Vec<String> = have
                    .iter()
                    .enumerate()
                    .filter(|(_, &h)| !h)
                    .map(|(k, _)| {
                        self.image_path(k, number)
                            .map(|p| p.display().to_string())
                            .unwrap_or_default()
                    })
                    .collect();
                incomplete.push(format!("{number} (missing {})", missing.join(", ")));
            }
        }
        if !incomplete.is_empty() {
            const SHOWN: usize = 10;
            let more = incomplete.len().saturating_sub(SHOWN);
            log::warn!(
                "{}: skipping {} incomplete frame set(s) (not every camera has an image): {}{}",
                self.dir.display(),
                incomplete.len(),
                incomplete[..incomplete.len().min(SHOWN)].join("; "),
                if more > 0 {
                    format!("; and {more} more")
                } else {
                    String::new()
                }
            );
        }
        Ok(frames)
    }

    /// Frame numbers from `start` by `step` while any camera has an image,
    /// keeping the complete ones (for an `img_fmt` with the number in a
    /// folder name, where no single folder can be listed).
    fn walk_frames(&self, start: u64, step: u64) -> Result<Vec<u64>, DatasetError> {
        let mut frames = Vec::new();
        let mut n = start;
        loop {
            let mut have = 0;
            for cam in 0..self.config.cameras.len() {
                if self.image_path(cam, n)?.is_file() {
                    have += 1;
                }
            }
            if have == 0 {
                return Ok(frames);
            }
            if have == self.config.cameras.len() {
                frames.push(n);
            } else {
                log::warn!(
                    "{}: skipping incomplete frame set {n} ({have} of {} cameras)",
                    self.dir.display(),
                    self.config.cameras.len()
                );
            }
            n = match n.checked_add(step) {
                Some(n) => n,
                None => return Ok(frames),
            };
        }
    }

    /// Number of frame sets.
    pub fn len(&self) -> usize {
        self.frames.len()
    }

    /// `true` without frames.
    pub fn is_empty(&self) -> bool {
        self.frames.is_empty()
    }

    /// Path of camera `cam`'s (0-based, config order) image of frame number
    /// `number`, through the config's `img_fmt` and the camera's `cam_id`.
    pub fn image_path(&self, cam: usize, number: u64) -> Result<PathBuf, DatasetError> {
        image_path(&self.dir, &self.config, cam, number)
    }

    /// Camera `cam`'s image of the `index`-th frame set, as grey (colour
    /// images are converted), checked against the camera's size.
    pub fn load_image(&self, cam: usize, index: usize) -> Result<GreyImage, DatasetError> {
        let number = *self
            .frames
            .get(index)
            .ok_or(DatasetError::FrameOutOfRange {
                index,
                len: self.len(),
            })?;
        let path = self.image_path(cam, number)?;
        let img = load_grey(&path)?;
        if let Some(c) = self.config.cameras.get(cam) {
            let size = c.model.image_size();
            let expected = (size.width as usize, size.height as usize);
            if (img.width, img.height) != expected {
                return Err(DatasetError::Size {
                    path,
                    expected,
                    got: (img.width, img.height),
                });
            }
        }
        Ok(img)
    }

    /// All cameras' images of the `index`-th frame set.
    pub fn load_frame_set(&self, index: usize) -> Result<Vec<GreyImage>, DatasetError> {
        (0..self.config.cameras.len())
            .map(|k| self.load_image(k, index))
            .collect()
    }

    /// Camera `cam`'s invalid mask (non-zero = invalid), `None` when the
    /// config names none or the file is absent (as in `sunny_single`).
    pub fn load_mask(&self, cam: usize) -> Result<Option<GreyImage>, DatasetError> {
        let Some(name) = self
            .config
            .cameras
            .get(cam)
            .and_then(|c| c.invalid_mask.as_ref())
        else {
            return Ok(None);
        };
        let path = self.dir.join(name);
        if !path.is_file() {
            return Ok(None);
        }
        load_grey(&path).map(Some)
    }

    /// The ground-truth inverse depth (1/m) of the `index`-th frame set,
    /// `None` without ground truth.
    pub fn load_gt_inverse_depth(&self, index: usize) -> Result<Option<MapF32>, DatasetError> {
        let number = *self
            .frames
            .get(index)
            .ok_or(DatasetError::FrameOutOfRange {
                index,
                len: self.len(),
            })?;
        let path = self
            .dir
            .join(GT_DEPTH_DIR)
            .join(format!("{number:05}.tiff"));
        if !path.is_file() {
            return Ok(None);
        }
        Ok(Some(read_tiff_f32(&path)?))
    }

    /// The ground-truth trajectory (one pose per frame set), `None` without.
    pub fn load_gt_trajectory(&self) -> Result<Option<Vec<TumPose>>, DatasetError> {
        let path = self.dir.join(GT_TRAJECTORY);
        if !path.is_file() {
            return Ok(None);
        }
        Ok(Some(read_tum(&path)?))
    }

    /// The simulator's `scene.json`, `None` for other datasets.
    pub fn scene_json(&self) -> Result<Option<serde_json::Value>, DatasetError> {
        let path = self.dir.join(SCENE_JSON);
        if !path.is_file() {
            return Ok(None);
        }
        let text = std::fs::read_to_string(&path).map_err(io_err(&path))?;
        serde_json::from_str(&text)
            .map(Some)
            .map_err(|e| DatasetError::Format {
                path,
                message: e.to_string(),
            })
    }
}

/// The numbers written as maximal runs of ASCII digits in `name` (those
/// that fit a `u64`).
fn digit_runs(name: &str) -> Vec<u64> {
    name.split(|c: char| !c.is_ascii_digit())
        .filter(|r| !r.is_empty())
        .filter_map(|r| r.parse().ok())
        .collect()
}

/// The most bytes of pixels one byte of a compressed image can decode to
/// (TIFF's LZW, the worst of the codecs read: see
/// [`crate::io::tiff_f32::MAX_DECODE_RATIO`]; PNG's Deflate stops at 1 032).
/// An image whose pixels its file could not hold is refused before its
/// buffer is allocated.
pub const MAX_IMAGE_DECODE_RATIO: u64 = crate::io::tiff_f32::MAX_DECODE_RATIO;

/// Loads any PNG as 8-bit grey (RGB by the usual luma weights).
pub fn load_grey(path: &Path) -> Result<GreyImage, DatasetError> {
    let bytes = std::fs::read(path).map_err(io_err(path))?;
    decode_grey(&bytes, path)
}

/// Decodes the bytes of the image file `path` (its extension gives the
/// format, as for [`load_grey`]) as 8-bit grey. The image's size is checked
/// against the bytes (see [`MAX_IMAGE_DECODE_RATIO`]) before its pixels are
/// allocated.
pub fn decode_grey(bytes: &[u8], path: &Path) -> Result<GreyImage, DatasetError> {
    let image_err = |source| DatasetError::Image {
        path: path.to_owned(),
        source,
    };
    let format = image::ImageFormat::from_path(path).map_err(image_err)?;
    let decoder = image::ImageReader::with_format(std::io::Cursor::new(bytes), format)
        .into_decoder()
        .map_err(image_err)?;
    let holds = (bytes.len() as u64).saturating_mul(MAX_IMAGE_DECODE_RATIO);
    let (w, h) = image::ImageDecoder::dimensions(&decoder);
    if image::ImageDecoder::total_bytes(&decoder) > holds {
        return Err(DatasetError::Format {
            path: path.to_owned(),
            message: format!(
                "a {w}×{h} image cannot be in {} bytes (at most {MAX_IMAGE_DECODE_RATIO}× decoded)",
                bytes.len()
            ),
        });
    }
    let img = image::DynamicImage::from_decoder(decoder)
        .map_err(image_err)?
        .into_luma8();
    let (w, h) = img.dimensions();
    Ok(GreyImage {
        width: w as usize,
        height: h as usize,
        data: img.into_raw(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dataset::DatasetWriter;

    /// Found by fuzzing (`fuzz/regressions/dataset/end_beyond_the_files`):
    /// `dataset.end: 10^15` made `open` allocate a frame list of 8 PB
    /// before anything was checked against the files.
    #[test]
    fn a_range_longer_than_the_folder_is_refused_before_allocating() {
        let dir = std::env::temp_dir().join(format!("omnislam-range-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let rig = crate::calib::default_rig();
        let w = DatasetWriter::create(&dir, &rig, 2).unwrap();
        for cam in 0..rig.cameras.len() {
            for number in 1..=2 {
                w.write_image(cam, number, &[0; 4], 2, 2).unwrap();
            }
        }
        let config = dir.join("config.yaml");
        let text = std::fs::read_to_string(&config).unwrap();
        let with_end = |end: &str| {
            let t: String = text
                .lines()
                .map(|l| match l.split_once("end:") {
                    Some((indent, _)) if indent.trim().is_empty() => {
                        format!("{indent}end: {end}\n")
                    }
                    _ => format!("{l}\n"),
                })
                .collect();
            assert!(t.contains(&format!("end: {end}\n")), "{t}");
            std::fs::write(&config, t).unwrap();
            Dataset::open(&dir)
        };
        assert_eq!(with_end("2").unwrap().frames, vec![1, 2]);
        let e = with_end("1000000000000000").unwrap_err().to_string();
        assert!(e.contains("name 1000000000000000 frames"), "{e}");
        assert!(e.contains("holds 2 entries"), "{e}");
        let _ = std::fs::remove_dir_all(&dir);
    }

    /// A PNG whose header claims more pixels than its bytes could inflate
    /// to is refused before its buffer is allocated.
    #[test]
    fn a_png_claiming_more_pixels_than_its_bytes_is_refused() {
        let mut png = Vec::new();
        image::GrayImage::new(4, 4)
            .write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
            .unwrap();
        assert!(decode_grey(&png, Path::new("a.png")).is_ok());
        // IHDR width and height (bytes 16..24) to 8000 × 8000 (64 MB, under
        // the image crate's own 512 MiB limit), CRC fixed.
        png[16..20].copy_from_slice(&8000u32.to_be_bytes());
        png[20..24].copy_from_slice(&8000u32.to_be_bytes());
        let crc = crc32(&png[12..29]);
        png[29..33].copy_from_slice(&crc.to_be_bytes());
        let e = decode_grey(&png, Path::new("a.png"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("cannot be in"), "{e}");
    }

    fn crc32(bytes: &[u8]) -> u32 {
        let mut c = 0xFFFF_FFFFu32;
        for &b in bytes {
            c ^= u32::from(b);
            for _ in 0..8 {
                c = if c & 1 != 0 {
                    0xEDB8_8320 ^ (c >> 1)
                } else {
                    c >> 1
                };
            }
        }
        !c
    }
}
