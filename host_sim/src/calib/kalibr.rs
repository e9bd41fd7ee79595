//! Kalibr `camchain.yaml` files.
//!
//! Supported `camera_model` / `distortion_model` pairs: `ds`/`none`,
//! `eucm`/`none`, `omni`/`none` (the unified model, read as the equivalent
//! EUCM with `α = ξ/(1+ξ)`, `β = 1`, `f/(1+ξ)`) and `pinhole`/`equidistant`
//! (Kannala–Brandt). The rig frame is `cam0`'s frame; `camN`'s
//! `T_cn_cnm1` (maps `cam(N−1)` coordinates into `camN`'s) chains the rest.
//! Kalibr has no field-of-view entry: an optional `max_fov` (degrees) per
//! camera is read, else 220° is assumed.

use super::error::{image_size, model_field, CalibError, FieldProblem};
use super::omnimvs::DEFAULT_IMG_FMT;
use super::rig_config::{CameraConfig, RigConfig};
use super::yaml::{Document, Node};
use super::DEFAULT_MIN_DEPTH;
use omnislam_core::camera::{Camera, DoubleSphere, Eucm, KannalaBrandt};
use omnislam_core::math::{Matrix3, Se3, So3, Vector3};
use std::path::Path;

/// The field of view assumed when a camera names none, degrees.
pub const DEFAULT_MAX_FOV_DEG: f64 = 220.0;

/// Reads a Kalibr `camchain.yaml`.
pub fn read_camchain(path: &Path) -> Result<RigConfig, CalibError> {
    let text = std::fs::read_to_string(path).map_err(|source| CalibError::Io {
        file: path.to_owned(),
        source,
    })?;
    parse_camchain(&text, path)
}

/// Parses the text of a Kalibr camchain; `path` names it in errors.
pub fn parse_camchain(text: &str, path: &Path) -> Result<RigConfig, CalibError> {
    from_document(&Document::parse(text, path)?)
}

pub(crate) fn from_document(doc: &Document) -> Result<RigConfig, CalibError> {
    let root = doc.root();
    let mut cameras = Vec::new();
    // T_cn_c0 of the previous camera.
    let mut T_prev_c0 = Se3::identity();
    for n in 0.. {
        let Some(node) = root.optional(&format!("cam{n}")) else {
            break;
        };
        let T_cn_c0 = if n == 0 {
            Se3::identity()
        } else {
            transform(&node.get("T_cn_cnm1"))?.compose(&T_prev_c0)
        };
        T_prev_c0 = T_cn_c0;
        let model = camera(&node)?;
        cameras.push(CameraConfig {
            cam_id: n + 1,
            img_dir: format!("cam{}", n + 1),
            model,
            T_rig_cam: T_cn_c0.inverse(),
            invalid_mask: None,
        });
    }
    RigConfig {
        cameras,
        min_depth: DEFAULT_MIN_DEPTH,
        img_fmt: DEFAULT_IMG_FMT.to_owned(),
        source: Some(doc.file().to_owned()),
    }
    .validate(doc.file())
}

/// How far from orthonormal (Frobenius norm of `RᵀR − I`, and `|det R − 1|`)
/// a transform's rotation may be.
const ROTATION_TOLERANCE: f64 = 1e-4;

/// A 4×4 rigid transform given as four rows.
fn transform(node: &Node<'_>) -> Result<Se3, CalibError> {
    let rows = node.seq()?;
    if rows.len() != 4 {
        return Err(node.invalid(FieldProblem::WrongLength {
            expected: "4 rows".into(),
            found: rows.len(),
        }));
    }
    let mut m = [[0.0; 4]; 4];
    for (r, row) in rows.iter().enumerate() {
        m[r] = row.f64_array::<4>()?;
    }
    let rot = Matrix3::new(
        m[0][0], m[0][1], m[0][2], m[1][0], m[1][1], m[1][2], m[2][0], m[2][1], m[2][2],
    );
    // Camchains are written with 6 to 9 decimals: a rotation rounded to 6
    // is orthonormal to ~2·10⁻⁶. Within ROTATION_TOLERANCE it is taken as
    // a rotation, and `So3::from_matrix` puts it onto the nearest one.
    let orthonormal = (rot.transpose() * rot - Matrix3::identity()).norm() < ROTATION_TOLERANCE
        && (rot.determinant() - 1.0).abs() < ROTATION_TOLERANCE;
    if !orthonormal || m[3] != [0.0, 0.0, 0.0, 1.0] {
        return Err(node.invalid(FieldProblem::Invalid(
            "is not a rigid transform (rotation + translation, last row 0 0 0 1)".into(),
        )));
    }
    Ok(Se3::new(
        So3::from_matrix(&rot),
        Vector3::new(m[0][3], m[1][3], m[2][3]),
    ))
}

fn camera(node: &Node<'_>) -> Result<Camera, CalibError> {
    let [w, h] = node.get("resolution").f64_array::<2>()?;
    let size = image_size(w, h).map_err(|p| node.get("resolution").invalid(p))?;
    let max_fov = match node.optional("max_fov") {
        Some(n) => n.f64()?,
        None => DEFAULT_MAX_FOV_DEG,
    }
    .to_radians();
    let model_node = node.get("camera_model");
    let distortion_node = node.get("distortion_model");
    let distortion = match node.optional("distortion_model") {
        Some(n) => n.str()?,
        None => "none",
    };
    let coeffs = match node.optional("distortion_coeffs") {
        Some(n) => n.f64_list(None)?,
        None => Vec::new(),
    };
    let intr = node.get("intrinsics");
    let unsupported = || {
        distortion_node.invalid(FieldProblem::Invalid(format!(
            "`{distortion}` is not supported with this camera_model"
        )))
    };
    let no_distortion = |coeffs: &[f64]| {
        distortion == "none" || (distortion == "radtan" && coeffs.iter().all(|c| *c == 0.0))
    };
    let result = match model_node.str()? {
        "ds" if no_distortion(&coeffs) => {
            let [xi, alpha, fx, fy, cx, cy] = intr.f64_array::<6>()?;
            DoubleSphere::new([fx, fy], [cx, cy], xi, alpha, size, max_fov)
                .map(Camera::DoubleSphere)
        }
        "eucm" if no_distortion(&coeffs) => {
            let [alpha, beta, fx, fy, cx, cy] = intr.f64_array::<6>()?;
            Eucm::new([fx, fy], [cx, cy], alpha, beta, size, max_fov).map(Camera::Eucm)
        }
        "omni" if no_distortion(&coeffs) => {
            let [xi, fx, fy, cx, cy] = intr.f64_array::<5>()?;
            if !(xi >= 0.0) {
                return Err(intr.invalid(FieldProblem::Invalid("xi must be non-negative".into())));
            }
            let s = 1.0 / (1.0 + xi);
            Eucm::new([fx * s, fy * s], [cx, cy], xi * s, 1.0, size, max_fov).map(Camera::Eucm)
        }
        "pinhole" if distortion == "equidistant" => {
            let [fx, fy, cx, cy] = intr.f64_array::<4>()?;
            let k = node.get("distortion_coeffs").f64_array::<4>()?;
            KannalaBrandt::new([fx, fy], [cx, cy], k, size, max_fov).map(Camera::KannalaBrandt)
        }
        "ds" | "eucm" | "omni" | "pinhole" => return Err(unsupported()),
        _ => {
            return Err(model_node.invalid(FieldProblem::Invalid(
                "must be one of ds, eucm, omni, pinhole".into(),
            )))
        }
    };
    result.map_err(|e| {
        let field = match model_field(e) {
            "focal" | "principal" | "xi" | "alpha" | "beta" => "intrinsics",
            "image_size" => "resolution",
            other => other,
        };
        node.get(field).invalid(FieldProblem::Model(e))
    })
}
