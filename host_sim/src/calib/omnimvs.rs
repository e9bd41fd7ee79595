//! The OmniMVS `config.yaml` (the public OmniMVS datasets' rig files).
//!
//! ```yaml
//! config: { omnimvs_sweep_min_depth: 0.5 }
//! dataset: { img_fmt: cam%d/%05d.png, start: 1, step: 1, end: 3 }
//! cameras:
//!   - cam_id: 1
//!     img_dir: cam1
//!     model: ocam
//!     poly: [5, a0, a1, a2, a3, a4]        # leading count, then coefficients
//!     inv_poly: [13, b0, …, b12]
//!     center: [row, col]
//!     affine: [c, d, e]
//!     image_size: [height, width]
//!     invalid_mask: mask1.png
//!     pose: [rx, ry, rz, tx, ty, tz]      # cam→rig, axis-angle (rad), metres
//!     max_fov: 220.0                      # degrees
//! ```
//!
//! omnislam also reads and writes its other models in the same file, with
//! Kalibr's parameter order: `model: ds` with `intrinsics: [xi, alpha, fx,
//! fy, cx, cy]`, `model: eucm` with `intrinsics: [alpha, beta, fx, fy, cx,
//! cy]`, `model: kb` with `intrinsics: [fx, fy, cx, cy]` and
//! `distortion_coeffs: [k1, k2, k3, k4]`.

use super::error::{image_size, model_field, CalibError, FieldProblem};
use super::rig_config::{CameraConfig, RigConfig};
use super::yaml::{Document, Node};
use omnislam_core::camera::{
    Camera, CameraModel, DoubleSphere, Eucm, ImageSize, KannalaBrandt, Ocam,
};
use omnislam_core::math::{Se3, Vector3};
use std::fmt::Write as _;
use std::path::Path;

/// The image pattern used when a config names none (the OmniMVS default).
pub const DEFAULT_IMG_FMT: &str = "cam%d/%05d.png";

/// Reads an OmniMVS `config.yaml`.
pub fn read_config(path: &Path) -> Result<RigConfig, CalibError> {
    let text = std::fs::read_to_string(path).map_err(|source| CalibError::Io {
        file: path.to_owned(),
        source,
    })?;
    parse_config(&text, path)
}

/// Parses the text of an OmniMVS config; `path` names it in errors.
pub fn parse_config(text: &str, path: &Path) -> Result<RigConfig, CalibError> {
    from_document(&Document::parse(text, path)?)
}

pub(crate) fn from_document(doc: &Document) -> Result<RigConfig, CalibError> {
    let root = doc.root();
    let min_depth = root.get("config").get("omnimvs_sweep_min_depth").f64()?;
    let img_fmt = match root.get("dataset").optional("img_fmt") {
        Some(n) => n.str()?.to_owned(),
        None => DEFAULT_IMG_FMT.to_owned(),
    };
    let cameras = root
        .get("cameras")
        .seq()?
        .iter()
        .map(camera)
        .collect::<Result<Vec<_>, _>>()?;
    RigConfig {
        cameras,
        min_depth,
        img_fmt,
        source: Some(doc.file().to_owned()),
    }
    .validate(doc.file())
}

/// A polynomial stored as `[count, c0, c1, …]`.
fn counted_polynomial(node: &Node<'_>) -> Result<Vec<f64>, CalibError> {
    let values = node.f64_list(None)?;
    let Some((&count, coeffs)) = values.split_first() else {
        return Err(node.invalid(FieldProblem::WrongLength {
            expected: "a leading count".into(),
            found: 0,
        }));
    };
    if count.fract() != 0.0 || count < 1.0 || count as usize != coeffs.len() {
        return Err(node.invalid(FieldProblem::WrongLength {
            expected: format!("the leading count {count}"),
            found: coeffs.len(),
        }));
    }
    Ok(coeffs.to_vec())
}

fn camera(node: &Node<'_>) -> Result<CameraConfig, CalibError> {
    let cam_id = u32::try_from(node.get("cam_id").u64()?).map_err(|_| {
        node.get("cam_id")
            .invalid(FieldProblem::Invalid("too large".into()))
    })?;
    let img_dir = match node.optional("img_dir") {
        Some(n) => n.str()?.to_owned(),
        None => format!("cam{cam_id}"),
    };
    let invalid_mask = node
        .optional("invalid_mask")
        .map(|n| n.str().map(str::to_owned))
        .transpose()?;
    let pose = node.get("pose").f64_array::<6>()?;
    let T_rig_cam = Se3::from_axis_angle_translation(
        &Vector3::new(pose[0], pose[1], pose[2]),
        &Vector3::new(pose[3], pose[4], pose[5]),
    );
    let size = read_image_size(&node.get("image_size"))?;
    let max_fov_node = node.get("max_fov");
    let max_fov = max_fov_node.f64()?.to_radians();
    let model_node = node.get("model");
    let model = match model_node.str()? {
        "ocam" => {
            let poly = counted_polynomial(&node.get("poly"))?;
            let inv_poly = counted_polynomial(&node.get("inv_poly"))?;
            let center = node.get("center").f64_array::<2>()?;
            let affine = node.get("affine").f64_array::<3>()?;
            Ocam::new(&poly, &inv_poly, center, affine, size, max_fov).map(Camera::Ocam)
        }
        "ds" => {
            let [xi, alpha, fx, fy, cx, cy] = node.get("intrinsics").f64_array::<6>()?;
            DoubleSphere::new([fx, fy], [cx, cy], xi, alpha, size, max_fov)
                .map(Camera::DoubleSphere)
        }
        "eucm" => {
            let [alpha, beta, fx, fy, cx, cy] = node.get("intrinsics").f64_array::<6>()?;
            Eucm::new([fx, fy], [cx, cy], alpha, beta, size, max_fov).map(Camera::Eucm)
        }
        "kb" => {
            let [fx, fy, cx, cy] = node.get("intrinsics").f64_array::<4>()?;
            let k = node.get("distortion_coeffs").f64_array::<4>()?;
            KannalaBrandt::new([fx, fy], [cx, cy], k, size, max_fov).map(Camera::KannalaBrandt)
        }
        _ => {
            return Err(model_node.invalid(FieldProblem::Invalid(
                "must be one of ocam, ds, eucm, kb".into(),
            )))
        }
    }
    .map_err(|e| model_error(node, e))?;
    Ok(CameraConfig {
        cam_id,
        img_dir,
        model,
        T_rig_cam,
        invalid_mask,
    })
}

/// A camera-model error, attributed to the field it names.
pub(crate) fn model_error(node: &Node<'_>, e: omnislam_core::camera::CameraError) -> CalibError {
    node.get(model_field(e)).invalid(FieldProblem::Model(e))
}

/// The image size of `node` (`[height, width]` in OmniMVS files).
fn read_image_size(node: &Node<'_>) -> Result<ImageSize, CalibError> {
    let [height, width] = node.f64_array::<2>()?;
    image_size(width, height).map_err(|p| node.invalid(p))
}

/// Formats a list of numbers in YAML flow style, each with full precision.
fn flow(values: &[f64]) -> String {
    let items: Vec<String> = values.iter().map(|v| format!("{v:?}")).collect();
    format!("[{}]", items.join(", "))
}

/// Writes `config` as an OmniMVS `config.yaml` (every number with enough
/// digits to read back bit-identically).
pub fn write_config(config: &RigConfig, path: &Path) -> Result<(), CalibError> {
    std::fs::write(path, format_config(config)).map_err(|source| CalibError::Io {
        file: path.to_owned(),
        source,
    })
}

/// `text` as a YAML double-quoted scalar: `"` and `\\` escaped, and every
/// character outside YAML's printable set (controls, U+FEFF, U+FFFE/FFFF)
/// or that YAML 1.1 folds as a line break (U+0085, U+2028, U+2029)
/// written as an escape, so that any string read back is the same string.
fn yaml_quoted(text: &str) -> String {
    let mut out = String::with_capacity(text.len() + 2);
    out.push('"');
    for c in text.chars() {
        match c {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            ' '..='~' => out.push(c),
            '\u{a0}'..='\u{d7ff}' | '\u{e000}'..='\u{fffd}' | '\u{10000}'..
                if !matches!(c, '\u{feff}' | '\u{2028}' | '\u{2029}') =>
            {
                out.push(c)
            }
            _ if (c as u32) <= 0xffff => {
                let _ = write!(out, "\\u{:04x}", c as u32);
            }
            _ => {
                let _ = write!(out, "\\U{:08x}", c as u32);
            }
        }
    }
    out.push('"');
    out
}

/// The text of an OmniMVS `config.yaml` for `config`.
pub fn format_config(config: &RigConfig) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "# OmniMVS rig config, written by omnislam {}",
        env!("CARGO_PKG_VERSION")
    );
    let _ = writeln!(
        s,
        "config:\n  omnimvs_sweep_min_depth: {:?} # metres",
        config.min_depth
    );
    let _ = writeln!(s, "dataset:\n  img_fmt: {}", yaml_quoted(&config.img_fmt));
    let _ = writeln!(s, "cameras:");
    for cam in &config.cameras {
        let size = cam.model.image_size();
        let _ = writeln!(s, "  - cam_id: {}", cam.cam_id);
        let _ = writeln!(s, "    img_dir: {}", yaml_quoted(&cam.img_dir));
        let _ = writeln!(s, "    model: {}", cam.model.model_name());
        match &cam.model {
            Camera::Ocam(m) => {
                let counted = |c: &[f64]| {
                    let mut v = vec![c.len() as f64];
                    v.extend_from_slice(c);
                    flow(&v)
                };
                let _ = writeln!(s, "    poly: {}", counted(m.poly()));
                let _ = writeln!(s, "    inv_poly: {}", counted(m.inv_poly()));
                let _ = writeln!(s, "    center: {} # row, col", flow(&m.center()));
                let _ = writeln!(s, "    affine: {} # c, d, e", flow(&m.affine()));
            }
            Camera::DoubleSphere(m) => {
                let v = [
                    m.xi,
                    m.alpha,
                    m.focal[0],
                    m.focal[1],
                    m.principal[0],
                    m.principal[1],
                ];
                let _ = writeln!(
                    s,
                    "    intrinsics: {} # xi, alpha, fx, fy, cx, cy",
                    flow(&v)
                );
            }
            Camera::Eucm(m) => {
                let v = [
                    m.alpha,
                    m.beta,
                    m.focal[0],
                    m.focal[1],
                    m.principal[0],
                    m.principal[1],
                ];
                let _ = writeln!(
                    s,
                    "    intrinsics: {} # alpha, beta, fx, fy, cx, cy",
                    flow(&v)
                );
            }
            Camera::KannalaBrandt(m) => {
                let v = [m.focal[0], m.focal[1], m.principal[0], m.principal[1]];
                let _ = writeln!(s, "    intrinsics: {} # fx, fy, cx, cy", flow(&v));
                let _ = writeln!(s, "    distortion_coeffs: {}", flow(&m.k));
            }
        }
        let _ = writeln!(
            s,
            "    image_size: [{}, {}] # height, width",
            size.height, size.width
        );
        if let Some(mask) = &cam.invalid_mask {
            let _ = writeln!(s, "    invalid_mask: {}", yaml_quoted(mask));
        }
        let w = cam.T_rig_cam.rotation.log();
        let t = cam.T_rig_cam.translation;
        let _ = writeln!(
            s,
            "    pose: {} # cam->rig: axis-angle (rad), metres",
            flow(&[w.x, w.y, w.z, t.x, t.y, t.z])
        );
        let _ = writeln!(
            s,
            "    max_fov: {:?} # degrees",
            cam.model.max_fov().to_degrees()
        );
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Found by fuzzing (`fuzz/regressions/omnimvs-config/quote_in_img_dir`):
    /// a name with a `"` was written between quotes unescaped, so the
    /// config the project wrote did not read back.
    #[test]
    fn names_with_quotes_and_controls_read_back_unchanged() {
        let mut rig = crate::calib::default_rig();
        let names = [
            "Dcam1\"",
            "back\\slash",
            "new\nline\ttab",
            "nel\u{85}ls\u{2028}bom\u{feff}del\u{7f}",
            "ünï\u{1f600}",
        ];
        for (cam, name) in rig.cameras.iter_mut().zip(names) {
            cam.img_dir = name.to_string();
            cam.invalid_mask = Some(format!("{name}.png"));
        }
        rig.img_fmt = names[4].to_string() + "%d/%05d.png";
        let back = parse_config(&format_config(&rig), Path::new("config.yaml")).unwrap();
        assert_eq!(back.img_fmt, rig.img_fmt);
        for (a, b) in back.cameras.iter().zip(&rig.cameras) {
            assert_eq!(a.img_dir, b.img_dir);
            assert_eq!(a.invalid_mask, b.invalid_mask);
        }
    }
}
