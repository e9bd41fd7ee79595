//! The OmniMVS `img_fmt` patterns: a printf subset (`%d`, `%5d`, `%05d`,
//! `%%`), filled with the camera id first and the frame number second, e.g.
//! `cam%d/%04d.png` → `cam1/0001.png`.

use super::error::DatasetError;
use crate::calib::RigConfig;
use std::path::{Path, PathBuf};

/// Path under the dataset folder `dir` of camera `cam`'s (0-based, config
/// order) image of frame `number`, through the config's `img_fmt` and the
/// camera's `cam_id` (`cam + 1` for a camera the config does not list).
pub fn image_path(
    dir: &Path,
    config: &RigConfig,
    cam: usize,
    number: u64,
) -> Result<PathBuf, DatasetError> {
    let id = config
        .cameras
        .get(cam)
        .map_or(cam as u64 + 1, |c| u64::from(c.cam_id));
    let rel =
        format_path(&config.img_fmt, &[id, number]).map_err(|message| DatasetError::Format {
            path: dir.join("config.yaml"),
            message,
        })?;
    Ok(dir.join(rel))
}

/// The widest `%Nd` field accepted: a `u64` has at most 20 digits, and a
/// width read from a config must not size the path it makes.
pub const MAX_FIELD_WIDTH: usize = 64;

/// Fills `fmt` with `values` in order; `Err` names what is malformed.
pub fn format_path(fmt: &str, values: &[u64]) -> Result<String, String> {
    let mut out = String::new();
    let mut it = fmt.chars().peekable();
    let mut next = values.iter();
    while let Some(c) = it.next() {
        if c != '%' {
            out.push(c);
            continue;
        }
        if it.peek() == Some(&'%') {
            it.next();
            out.push('%');
            continue;
        }
        let zero = it.peek() == Some(&'0');
        if zero {
            it.next();
        }
        let mut width = 0usize;
        while let Some(d) = it.peek().and_then(|c| c.to_digit(10)) {
            width = width * 10 + d as usize;
            it.next();
            if width > MAX_FIELD_WIDTH {
                return Err(format!(
                    "field width above {MAX_FIELD_WIDTH} in `{fmt}` (a frame number has at most 20 digits)"
                ));
            }
        }
        match it.next() {
            Some('d' | 'i' | 'u') => {}
            other => {
                return Err(format!(
                    "unsupported conversion `%{}` in `{fmt}`",
                    other.map_or(String::new(), String::from)
                ))
            }
        }
        let v = next
            .next()
            .ok_or_else(|| format!("`{fmt}` has more conversions than values"))?;
        if zero {
            out.push_str(&format!("{v:0width$}"));
        } else {
            out.push_str(&format!("{v:width$}"));
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn patterns_of_the_public_sets() {
        assert_eq!(
            format_path("cam%d/%04d.png", &[1, 1]).unwrap(),
            "cam1/0001.png"
        );
        assert_eq!(
            format_path("cam%d/%05d.png", &[4, 123]).unwrap(),
            "cam4/00123.png"
        );
        assert_eq!(format_path("a%%%3d", &[7]).unwrap(), "a%  7");
        assert!(format_path("cam%d/%s.png", &[1, 2]).is_err());
        assert!(format_path("cam%d/%d/%d", &[1, 2]).is_err());
    }

    /// Found by fuzzing (`fuzz/regressions/dataset/img_fmt_width_overflow`):
    /// a field width of 20 digits overflowed the width (a panic), and a
    /// width of a billion made a path of a gigabyte.
    #[test]
    fn a_field_width_from_the_config_is_bounded() {
        assert_eq!(format_path("%064d", &[7]).unwrap().len(), MAX_FIELD_WIDTH);
        let e = format_path("cam%d/%099999999999999999999d.png", &[1, 2]).unwrap_err();
        assert!(e.contains("field width above"), "{e}");
        assert!(format_path("%1000000000d", &[1]).is_err());
    }
}
