//! OCamCalib `calib_results.txt` files and the rig file that ties four of
//! them together.
//!
//! A `calib_results.txt` holds comment lines (starting with `#`), blank
//! lines, and five data lines:
//! `n a0 … a(n−1)` (poly), `m b0 … b(m−1)` (inv_poly), `xc yc` (centre:
//! row, col), `c d e` (affine), `height width`.
//!
//! The **rig file** is a text file with one line per camera (comments `#`):
//! `CALIB_RESULTS_PATH rx ry rz tx ty tz [max_fov_deg]` — the path relative
//! to the rig file, the cam→rig pose as in OmniMVS (axis-angle radians,
//! metres) and optionally the field of view (default 220°). A line
//! `min_depth D` sets the sweep's closest depth (default
//! [`super::DEFAULT_MIN_DEPTH`]).

use super::error::{image_size, model_field, CalibError, FieldProblem};
use super::omnimvs::DEFAULT_IMG_FMT;
use super::rig_config::{CameraConfig, RigConfig};
use super::DEFAULT_MIN_DEPTH;
use omnislam_core::camera::{Camera, Ocam};
use omnislam_core::math::{Se3, Vector3};
use std::path::Path;

/// The field of view assumed when a rig file names none, degrees.
pub const DEFAULT_MAX_FOV_DEG: f64 = 220.0;

const FIELDS: [&str; 5] = ["poly", "inv_poly", "center", "affine", "image_size"];

/// Parses numbers of one line; `field` names it in errors.
fn numbers(line: &str, file: &Path, field: &str) -> Result<Vec<f64>, CalibError> {
    line.split_whitespace()
        .map(|t| {
            let v: f64 = t.parse().map_err(|_| {
                CalibError::field(
                    file,
                    field,
                    FieldProblem::WrongType {
                        expected: "numbers",
                    },
                )
            })?;
            if v.is_finite() {
                Ok(v)
            } else {
                Err(CalibError::field(file, field, FieldProblem::NonFinite))
            }
        })
        .collect()
}

fn counted(values: &[f64], file: &Path, field: &str) -> Result<Vec<f64>, CalibError> {
    let Some((&n, coeffs)) = values.split_first() else {
        return Err(CalibError::field(file, field, FieldProblem::Missing));
    };
    if n.fract() != 0.0 || n < 1.0 || n as usize != coeffs.len() {
        return Err(CalibError::field(
            file,
            field,
            FieldProblem::WrongLength {
                expected: format!("the leading count {n}"),
                found: coeffs.len(),
            },
        ));
    }
    Ok(coeffs.to_vec())
}

fn exactly<const N: usize>(
    values: &[f64],
    file: &Path,
    field: &str,
) -> Result<[f64; N], CalibError> {
    <[f64; N]>::try_from(values).map_err(|_| {
        CalibError::field(
            file,
            field,
            FieldProblem::WrongLength {
                expected: N.to_string(),
                found: values.len(),
            },
        )
    })
}

/// Parses the text of one `calib_results.txt` into an OCam model with the
/// given field of view (radians).
pub fn parse_calib_results(text: &str, file: &Path, max_fov: f64) -> Result<Ocam, CalibError> {
    let lines: Vec<&str> = text
        .lines()
        .map(str::trim)
        .filter(|l| !l.is_empty() && !l.starts_with('#'))
        .collect();
    if lines.len() < FIELDS.len() {
        return Err(CalibError::field(
            file,
            FIELDS[lines.len()],
            FieldProblem::Missing,
        ));
    }
    if lines.len() > FIELDS.len() {
        return Err(CalibError::Syntax {
            file: file.to_owned(),
            message: format!("{} data lines, expected 5", lines.len()),
        });
    }
    let rows: Vec<Vec<f64>> = lines
        .iter()
        .zip(FIELDS)
        .map(|(l, f)| numbers(l, file, f))
        .collect::<Result<_, _>>()?;
    let poly = counted(&rows[0], file, "poly")?;
    let inv_poly = counted(&rows[1], file, "inv_poly")?;
    let center = exactly::<2>(&rows[2], file, "center")?;
    let affine = exactly::<3>(&rows[3], file, "affine")?;
    let [h, w] = exactly::<2>(&rows[4], file, "image_size")?;
    let size = image_size(w, h).map_err(|p| CalibError::field(file, "image_size", p))?;
    Ocam::new(&poly, &inv_poly, center, affine, size, max_fov)
        .map_err(|e| CalibError::field(file, model_field(e), FieldProblem::Model(e)))
}

/// Reads one `calib_results.txt`.
pub fn read_calib_results(path: &Path, max_fov: f64) -> Result<Ocam, CalibError> {
    let text = std::fs::read_to_string(path).map_err(|source| CalibError::Io {
        file: path.to_owned(),
        source,
    })?;
    parse_calib_results(&text, path, max_fov)
}

/// Parses an OCamCalib rig file (see the module docs), reading the
/// `calib_results.txt` files it names relative to `file`'s folder.
pub fn parse_rig_file(text: &str, file: &Path) -> Result<RigConfig, CalibError> {
    let base = file.parent().unwrap_or(Path::new("."));
    let mut cameras = Vec::new();
    let mut min_depth = DEFAULT_MIN_DEPTH;
    for (no, line) in text.lines().enumerate().map(|(i, l)| (i + 1, l.trim())) {
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let mut parts = line.split_whitespace();
        let head = parts.next().unwrap_or_default();
        let rest: Vec<&str> = parts.collect();
        let field = format!("line {no}");
        let values = numbers(&rest.join(" "), file, &field)?;
        if head == "min_depth" {
            min_depth = exactly::<1>(&values, file, &field)?[0];
            continue;
        }
        let (pose, fov_deg) = match values.len() {
            6 => (&values[..6], DEFAULT_MAX_FOV_DEG),
            7 => (&values[..6], values[6]),
            n => {
                return Err(CalibError::field(
                    file,
                    field,
                    FieldProblem::WrongLength {
                        expected: "6 or 7 numbers after the path".into(),
                        found: n,
                    },
                ))
            }
        };
        let model = read_calib_results(&base.join(head), fov_deg.to_radians())?;
        let cam_id = cameras.len() as u32 + 1;
        cameras.push(CameraConfig {
            cam_id,
            img_dir: format!("cam{cam_id}"),
            model: Camera::Ocam(model),
            T_rig_cam: Se3::from_axis_angle_translation(
                &Vector3::new(pose[0], pose[1], pose[2]),
                &Vector3::new(pose[3], pose[4], pose[5]),
            ),
            invalid_mask: None,
        });
    }
    RigConfig {
        cameras,
        min_depth,
        img_fmt: DEFAULT_IMG_FMT.to_owned(),
        source: Some(file.to_owned()),
    }
    .validate(file)
}

/// Formats `model` as a `calib_results.txt`.
pub fn format_calib_results(model: &Ocam) -> String {
    let list = |c: &[f64]| {
        c.iter()
            .map(|v| format!("{v:?}"))
            .collect::<Vec<_>>()
            .join(" ")
    };
    let size = omnislam_core::camera::CameraModel::image_size(model);
    format!(
        "#polynomial coefficients for the DIRECT mapping function (ocam_model.ss in MATLAB). These are used by cam2world\n\n{} {}\n\n\
         #polynomial coefficients for the inverse mapping function (ocam_model.invpol in MATLAB). These are used by world2cam\n\n{} {}\n\n\
         #center: \"row\" and \"column\", starting from 0 (C convention)\n\n{}\n\n\
         #affine parameters \"c\", \"d\", \"e\"\n\n{}\n\n\
         #image size: \"height\" and \"width\"\n\n{} {}\n",
        model.poly().len(),
        list(model.poly()),
        model.inv_poly().len(),
        list(model.inv_poly()),
        list(&model.center()),
        list(&model.affine()),
        size.height,
        size.width
    )
}
