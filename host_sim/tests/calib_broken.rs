//! Broken copies of the real calibration files give typed errors that name
//! the file and the field, a non-zero exit from the CLI, and no panic.

use omnislam_sim::calib::{self, CalibError, FieldProblem};
use omnislam_sim::samples::sample;
use std::path::{Path, PathBuf};
use std::process::Command;

/// An emptied scratch folder `name` under cargo's `target/tmp` (so runs leave
/// nothing behind in the system temp folder).
fn temp_dir(name: &str) -> PathBuf {
    let dir =
        std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("omnislam-broken-{name}"));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// `text` with the first `from` replaced by `to` (which must occur).
fn replaced(text: &str, from: &str, to: &str) -> String {
    assert!(
        text.contains(from),
        "test setup: {from:?} not in the sample"
    );
    text.replacen(from, to, 1)
}

/// Writes `text` as `name`, reads it, and returns the error (it must fail).
fn read_broken(dir: &Path, name: &str, text: &str) -> (PathBuf, CalibError) {
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    let err = calib::read_rig_file(&path).expect_err(name);
    // Every message names the file at fault: this one, or a calibration
    // file it refers to (all of them live in `dir`).
    assert!(
        err.to_string().contains(dir.to_str().unwrap()),
        "{name}: {err}"
    );
    (path, err)
}

fn assert_field(err: &CalibError, field: &str, check: impl Fn(&FieldProblem) -> bool) {
    match err {
        CalibError::Field {
            field: f, problem, ..
        } => {
            assert_eq!(f, field, "{err}");
            assert!(check(problem), "unexpected problem: {err}");
        }
        other => panic!("expected a field error on {field}, got {other}"),
    }
}

/// The CLI rejects the file with a non-zero exit, names file and field, and does not panic.
fn assert_cli_rejects(path: &Path, field: Option<&str>) {
    let out = Command::new(env!("CARGO_BIN_EXE_omnislam"))
        .args(["calib", "--config"])
        .arg(path)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{}: exit 0", path.display());
    assert!(!stderr.contains("panicked"), "{stderr}");
    assert!(stderr.contains(path.to_str().unwrap()), "{stderr}");
    if let Some(field) = field {
        assert!(stderr.contains(field), "{stderr}");
    }
}

#[test]
fn broken_sunny_configs() {
    let Some(dir) = sample("sunny_single") else {
        return;
    };
    let good = std::fs::read_to_string(dir.join("config.yaml")).unwrap();
    assert!(calib::omnimvs::parse_config(&good, Path::new("good.yaml")).is_ok());
    let tmp = temp_dir("sunny");
    type Check = fn(&FieldProblem) -> bool;
    let cases: [(&str, String, &str, Check); 11] = [
        (
            "poly_count.yaml",
            replaced(&good, "poly: [5, -1.952845e+02", "poly: [6, -1.952845e+02"),
            "cameras[1].poly",
            |p| matches!(p, FieldProblem::WrongLength { found: 5, .. }),
        ),
        (
            "poly_nan.yaml",
            replaced(&good, "-1.952845e+02", ".nan"),
            "cameras[1].poly",
            |p| *p == FieldProblem::NonFinite,
        ),
        (
            "poly_inf.yaml",
            replaced(&good, "3.144000e-03", "-.inf"),
            "cameras[1].poly",
            |p| *p == FieldProblem::NonFinite,
        ),
        (
            "affine_singular.yaml",
            replaced(
                &good,
                "affine: [1.000000, 0.000000, 0.000000]",
                "affine: [1.0, 1.0, 1.0]",
            ),
            "cameras[1].affine",
            |p| matches!(p, FieldProblem::Model(_)),
        ),
        (
            "image_size_zero.yaml",
            replaced(&good, "image_size: [768, 800]", "image_size: [0, 800]"),
            "cameras[1].image_size",
            |p| matches!(p, FieldProblem::Invalid(_)),
        ),
        (
            "center_missing.yaml",
            replaced(&good, "center: [383.000000, 399.000000]", ""),
            "cameras[1].center",
            |p| *p == FieldProblem::Missing,
        ),
        (
            "pose_short.yaml",
            replaced(
                &good,
                "3.141592653589793, 0.000000, 0.000000, 0.000000, -0.600000]",
                "3.141592653589793, 0.0, 0.0, 0.0]",
            ),
            "cameras[2].pose",
            |p| matches!(p, FieldProblem::WrongLength { found: 5, .. }),
        ),
        (
            "min_depth_missing.yaml",
            replaced(&good, "omnimvs_sweep_min_depth: 1.65", "other: 1"),
            "config.omnimvs_sweep_min_depth",
            |p| *p == FieldProblem::Missing,
        ),
        (
            "model_unknown.yaml",
            replaced(&good, "model: \"ocam\"", "model: \"fisheye9\""),
            "cameras[0].model",
            |p| matches!(p, FieldProblem::Invalid(_)),
        ),
        (
            "pose_text.yaml",
            replaced(
                &good,
                "pose: [0.000000, 1.570796326794897",
                "pose: [zero, 1.570796326794897",
            ),
            "cameras[1].pose",
            |p| matches!(p, FieldProblem::WrongType { .. }),
        ),
        (
            "max_fov_negative.yaml",
            replaced(&good, "max_fov: 220.0", "max_fov: -220.0"),
            "cameras[0].max_fov",
            |p| matches!(p, FieldProblem::Model(_)),
        ),
    ];
    for (name, text, field, check) in cases {
        let (path, err) = read_broken(&tmp, name, &text);
        assert_field(&err, field, check);
        assert_cli_rejects(&path, Some(field));
    }

    // Three cameras: the rig has four.
    let cut = good.find("  - cam_id: 4").unwrap();
    let (path, err) = read_broken(&tmp, "three_cameras.yaml", &good[..cut]);
    assert!(
        matches!(
            err,
            CalibError::CameraCount {
                expected: 4,
                found: 3,
                ..
            }
        ),
        "{err}"
    );
    assert_cli_rejects(&path, None);

    // Malformed YAML.
    let (path, err) = read_broken(
        &tmp,
        "malformed.yaml",
        &replaced(&good, "cameras:", "cameras: [\n  {"),
    );
    assert!(matches!(err, CalibError::Syntax { .. }), "{err}");
    assert_cli_rejects(&path, None);
    let (_, err) = read_broken(&tmp, "truncated.yaml", &good[..good.len() / 2]);
    assert!(
        matches!(
            err,
            CalibError::Syntax { .. } | CalibError::Field { .. } | CalibError::CameraCount { .. }
        ),
        "{err}"
    );
}

#[test]
fn broken_itbt_configs() {
    let Some(dir) = sample("itbt_sample") else {
        return;
    };
    let good = std::fs::read_to_string(dir.join("config.yaml")).unwrap();
    let tmp = temp_dir("itbt");
    let (path, err) = read_broken(
        &tmp,
        "affine.yaml",
        &replaced(
            &good,
            "affine: [0.999876, -2.91382E-4, -1.66556E-4]",
            "affine: [0.5, 0.5, 1.0]",
        ),
    );
    assert_field(&err, "cameras[0].affine", |p| {
        matches!(p, FieldProblem::Model(_))
    });
    assert_cli_rejects(&path, Some("cameras[0].affine"));
    let (_, err) = read_broken(
        &tmp,
        "inv_poly.yaml",
        &replaced(&good, "13.0,\n        611.433", "14.0,\n        611.433"),
    );
    assert_field(&err, "cameras[0].inv_poly", |p| {
        matches!(p, FieldProblem::WrongLength { found: 13, .. })
    });
    let (_, err) = read_broken(
        &tmp,
        "no_cameras.yaml",
        &replaced(&good, "cameras:", "lenses:"),
    );
    assert_field(&err, "cameras", |p| *p == FieldProblem::Missing);
}

#[test]
fn broken_ocamcalib_and_kalibr_files() {
    let tmp = temp_dir("formats");
    let model = match &calib::default_rig().cameras[0].model {
        omnislam_core::camera::Camera::Ocam(m) => m.clone(),
        _ => unreachable!("the default rig is OCam"),
    };
    let good = calib::ocamcalib::format_calib_results(&model);
    std::fs::write(tmp.join("cam.txt"), &good).unwrap();
    let rig_line = |name: &str| {
        format!("{name} 0 0 0 0 0 0.6\n{name} 0 1.5707963 0 0.6 0 0\n{name} 0 3.1415926 0 0 0 -0.6\n{name} 0 -1.5707963 0 -0.6 0 0\n")
    };
    std::fs::write(tmp.join("rig.txt"), rig_line("cam.txt")).unwrap();
    assert!(calib::read_rig_file(&tmp.join("rig.txt")).is_ok());

    // A calib_results.txt without its image-size line.
    let cut = good.rfind("\n768 800").unwrap();
    std::fs::write(tmp.join("short.txt"), &good[..cut]).unwrap();
    let (_, err) = read_broken(&tmp, "rig_short.txt", &rig_line("short.txt"));
    assert_field(&err, "image_size", |p| *p == FieldProblem::Missing);
    assert!(err.to_string().contains("short.txt"), "{err}");
    // Zero image size.
    std::fs::write(tmp.join("zero.txt"), good.replace("\n768 800", "\n0 800")).unwrap();
    let (_, err) = read_broken(&tmp, "rig_zero.txt", &rig_line("zero.txt"));
    assert_field(&err, "image_size", |p| {
        matches!(p, FieldProblem::Invalid(_))
    });
    // A pose with five numbers.
    let (_, err) = read_broken(&tmp, "rig_pose.txt", "cam.txt 0 0 0 0 0.6\n");
    assert_field(&err, "line 1", |p| {
        matches!(p, FieldProblem::WrongLength { found: 5, .. })
    });
    // Two cameras.
    let two: String = rig_line("cam.txt")
        .lines()
        .take(2)
        .map(|l| format!("{l}\n"))
        .collect();
    let (_, err) = read_broken(&tmp, "rig_two.txt", &two);
    assert!(
        matches!(err, CalibError::CameraCount { found: 2, .. }),
        "{err}"
    );

    // Kalibr: a non-rigid transform, and an unsupported distortion.
    let cam = "  camera_model: ds\n  distortion_model: none\n  intrinsics: [-0.2, 0.59, 220.0, 220.0, 399.5, 383.5]\n  resolution: [800, 768]\n";
    let bad_t = format!(
        "cam0:\n{cam}cam1:\n  T_cn_cnm1:\n  - [2.0, 0.0, 0.0, 0.0]\n  - [0.0, 1.0, 0.0, 0.0]\n  - [0.0, 0.0, 1.0, 0.0]\n  - [0.0, 0.0, 0.0, 1.0]\n{cam}"
    );
    let (_, err) = read_broken(&tmp, "camchain_t.yaml", &bad_t);
    assert_field(&err, "cam1.T_cn_cnm1", |p| {
        matches!(p, FieldProblem::Invalid(_))
    });
    let radtan = "cam0:\n  camera_model: omni\n  distortion_model: radtan\n  distortion_coeffs: [0.1, 0.0, 0.0, 0.0]\n  intrinsics: [1.2, 400.0, 400.0, 399.5, 383.5]\n  resolution: [800, 768]\n";
    let (_, err) = read_broken(&tmp, "camchain_radtan.yaml", radtan);
    assert_field(&err, "cam0.distortion_model", |p| {
        matches!(p, FieldProblem::Invalid(_))
    });
    let nan = cam.replace("220.0, 220.0", ".nan, 220.0");
    let (_, err) = read_broken(&tmp, "camchain_nan.yaml", &format!("cam0:\n{nan}"));
    assert_field(&err, "cam0.intrinsics", |p| *p == FieldProblem::NonFinite);
}

/// The built-in rig, broken where a rig can be wrong beyond one field's
/// syntax: a repeated or zero camera id (two cameras' images would share a
/// folder), a pose that overflows to NaN, an image no camera has.
#[test]
fn broken_default_rigs() {
    let tmp = temp_dir("default");
    let good_path = tmp.join("rig.yaml");
    let out = Command::new(env!("CARGO_BIN_EXE_omnislam"))
        .args(["calib", "--write-default"])
        .arg(&good_path)
        .output()
        .unwrap();
    assert!(out.status.success());
    let good = std::fs::read_to_string(&good_path).unwrap();
    calib::read_rig_file(&good_path).unwrap();
    let id_problem =
        |p: &FieldProblem| matches!(p, FieldProblem::Invalid(m) if m.contains("differ"));
    for (name, from, to, field) in [
        ("dup_id.yaml", "cam_id: 2", "cam_id: 1", "cameras[1].cam_id"),
        (
            "zero_id.yaml",
            "cam_id: 1",
            "cam_id: 0",
            "cameras[0].cam_id",
        ),
    ] {
        let (path, err) = read_broken(&tmp, name, &replaced(&good, from, to));
        assert_field(&err, field, id_problem);
        assert_cli_rejects(&path, Some(field));
    }
    let (path, err) = read_broken(
        &tmp,
        "huge_pose.yaml",
        &replaced(&good, "pose: [0.0, 0.0, 0.0,", "pose: [1e300, 0.0, 0.0,"),
    );
    assert_field(&err, "cameras[0].pose", |p| {
        matches!(p, FieldProblem::Invalid(_))
    });
    assert_cli_rejects(&path, Some("cameras[0].pose"));
    let (_, err) = read_broken(
        &tmp,
        "huge_image.yaml",
        &replaced(
            &good,
            "image_size: [768, 800]",
            "image_size: [100000, 100000]",
        ),
    );
    assert_field(
        &err,
        "cameras[0].image_size",
        |p| matches!(p, FieldProblem::Invalid(m) if m.contains("16384")),
    );
}
