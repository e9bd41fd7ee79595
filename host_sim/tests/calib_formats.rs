//! Writers and the three readers agree: the same `Rig` comes out of each.

use omnislam_core::camera::{Camera, CameraModel};
use omnislam_core::math::{Se3, Vector2, Vector3};
use omnislam_sim::calib::{self, ocamcalib, omnimvs, RigConfig};
use omnislam_sim::samples::sample;
use std::path::Path;

/// An emptied scratch folder `name` under cargo's `target/tmp` (so runs leave
/// nothing behind in the system temp folder).
fn temp_dir(name: &str) -> std::path::PathBuf {
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("omnislam-{name}"));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Both rigs map the same rig points to the same pixels (≤ 1e-9 px).
fn assert_same_projection(a: &RigConfig, b: &RigConfig) {
    let (ra, rb) = (a.rig().unwrap(), b.rig().unwrap());
    for k in 0..4 {
        for i in 0..200 {
            let t = f64::from(i) * 0.173;
            let p = Vector3::new(5.0 * t.sin(), 2.0 * (1.7 * t).cos(), 5.0 * t.cos());
            match (ra.project(k, &p), rb.project(k, &p)) {
                (Some(x), Some(y)) => assert!((x - y).norm() < 1e-9, "cam {k}: {x:?} vs {y:?}"),
                (None, None) => {}
                other => panic!("cam {k}: visibility differs for {p:?}: {other:?}"),
            }
        }
    }
}

#[test]
fn default_rig_writes_and_reads_back() {
    let dir = temp_dir("default");
    let path = dir.join("config.yaml");
    let rig = calib::default_rig();
    omnimvs::write_config(&rig, &path).unwrap();
    let back = omnimvs::read_config(&path).unwrap();
    assert_eq!(back.cameras.len(), 4);
    assert_eq!(back.min_depth, rig.min_depth);
    assert_same_projection(&rig, &back);
    // The built-in rig: 800×768, 220°, cameras 0.6 m out facing front, right, back, left.
    let r = rig.rig().unwrap();
    for (k, axis) in [Vector3::z(), Vector3::x(), -Vector3::z(), -Vector3::x()]
        .iter()
        .enumerate()
    {
        let pose = r.T_rig_cam(k).unwrap();
        assert!((pose.transform_vector(&Vector3::z()) - axis).norm() < 1e-12);
        assert!((pose.translation - axis * 0.6).norm() < 1e-12);
        let cam = r.camera(k).unwrap();
        assert_eq!(
            (cam.image_size().width, cam.image_size().height),
            (800, 768)
        );
        assert!((cam.max_fov().to_degrees() - 220.0).abs() < 1e-9);
    }
}

#[test]
fn default_lens_is_close_to_equidistant() {
    let rig = calib::default_rig();
    let cam = &rig.cameras[0].model;
    for deg in [5.0f64, 30.0, 60.0, 90.0, 109.0] {
        let a = deg.to_radians();
        let px = cam.project(&Vector3::new(a.sin(), 0.0, a.cos())).unwrap();
        let r = (px - Vector2::new(399.5, 383.5)).norm();
        // ρ = 190 px/rad · α within the fit's 0.24° (≈ 0.8 px).
        assert!(
            (r - 190.0 * a).abs() < 0.8,
            "{deg}°: {r} px vs {}",
            190.0 * a
        );
    }
    assert!(calib::quality::inv_poly_inconsistency(cam, 4.0).unwrap() < 0.01);
}

#[test]
fn ocamcalib_rig_file_gives_the_same_rig() {
    let Some(sunny) = sample("sunny_single") else {
        return;
    };
    let config = omnimvs::read_config(&sunny.join("config.yaml")).unwrap();
    let dir = temp_dir("ocamcalib");
    let mut rig_file =
        String::from("# OCamCalib rig: path rx ry rz tx ty tz max_fov\nmin_depth 1.65\n");
    for cam in &config.cameras {
        let Camera::Ocam(m) = &cam.model else {
            panic!("sunny is ocam")
        };
        let name = format!("calib_results_{}.txt", cam.cam_id);
        std::fs::write(dir.join(&name), ocamcalib::format_calib_results(m)).unwrap();
        let w = cam.T_rig_cam.rotation.log();
        let t = cam.T_rig_cam.translation;
        rig_file += &format!(
            "{name} {:?} {:?} {:?} {:?} {:?} {:?} 220\n",
            w.x, w.y, w.z, t.x, t.y, t.z
        );
    }
    let path = dir.join("rig.txt");
    std::fs::write(&path, rig_file).unwrap();
    let back = calib::read_rig_file(&path).unwrap();
    assert_eq!(back.min_depth, 1.65);
    assert_same_projection(&config, &back);
}

#[test]
fn kalibr_camchain_gives_the_expected_rig() {
    // A DS cam0 at the rig origin; cam1 (EUCM) 0.3 m to the right turned
    // +90° about y; cam2 (KB) and cam3 (omni) chained on.
    // The fuzz target's seed (fuzz/src/targets.rs reads the same file).
    let text = include_str!("../../fuzz/corpus/kalibr-camchain/camchain.yaml");
    let dir = temp_dir("kalibr");
    let path = dir.join("camchain.yaml");
    // A rotation of cos/sin 30° written with 6 decimals (orthonormal to
    // ~1.5·10⁻⁶) is a rotation; one off by 10⁻³ is not.
    let turned = |c: &str, s: &str| {
        text.replacen(
            "  - [0.0, 0.0, -1.0, 0.0]\n  - [0.0, 1.0, 0.0, 0.0]\n  - [1.0, 0.0, 0.0, -0.3]",
            &format!(
                "  - [{c}, 0.0, -{s}, 0.0]\n  - [0.0, 1.0, 0.0, 0.0]\n  - [{s}, 0.0, {c}, -0.3]"
            ),
            1,
        )
    };
    std::fs::write(&path, turned("0.866025", "0.5")).unwrap();
    let rounded = calib::read_rig_file(&path).unwrap();
    let axis = rounded.cameras[1].T_rig_cam.transform_vector(&Vector3::z());
    assert!(
        (axis - Vector3::new(0.5, 0.0, 0.866025)).norm() < 1e-5,
        "{axis}"
    );
    std::fs::write(&path, turned("0.867", "0.5")).unwrap();
    let err = calib::read_rig_file(&path).unwrap_err();
    assert!(err.to_string().contains("rigid transform"), "{err}");
    // The format is known by content too: no or an upper-case extension.
    for name in ["camchain.YAML", "camchain"] {
        let other = dir.join(name);
        std::fs::write(&other, text).unwrap();
        assert_eq!(
            calib::read_rig_file(&other).unwrap().cameras.len(),
            4,
            "{name}"
        );
    }
    std::fs::write(&path, text).unwrap();
    let config = calib::read_rig_file(&path).unwrap();
    let rig = config.rig().unwrap();
    let names: Vec<_> = config
        .cameras
        .iter()
        .map(|c| c.model.model_name())
        .collect();
    assert_eq!(names, ["ds", "eucm", "kb", "eucm"]);
    // cam1 sits at (0.3, 0, 0) of cam0 and looks along cam0's +x.
    let pose1: &Se3 = rig.T_rig_cam(1).unwrap();
    assert!((pose1.translation - Vector3::new(0.3, 0.0, 0.0)).norm() < 1e-12);
    assert!((pose1.transform_vector(&Vector3::z()) - Vector3::x()).norm() < 1e-12);
    // Chained: cam2 0.3 m along cam1's +x (cam0's −z), looking along −z;
    // cam3 0.3 m along cam2's +x (cam0's −x), looking along −x.
    assert!((rig.T_rig_cam(2).unwrap().translation - Vector3::new(0.3, 0.0, -0.3)).norm() < 1e-12);
    assert!(
        (rig.T_rig_cam(2).unwrap().transform_vector(&Vector3::z()) + Vector3::z()).norm() < 1e-12
    );
    assert!((rig.T_rig_cam(3).unwrap().translation - Vector3::new(0.0, 0.0, -0.3)).norm() < 1e-12);
    assert!(
        (rig.T_rig_cam(3).unwrap().transform_vector(&Vector3::z()) + Vector3::x()).norm() < 1e-12
    );
    // The omni camera as EUCM matches the unified model u = γx/(z + ξ|p|) + c.
    let p = Vector3::new(0.3, -0.2, 1.0);
    let px = rig.camera(3).unwrap().project(&p).unwrap();
    let expected = 400.0 * 0.3 / (1.0 + 1.2 * p.norm()) + 399.5;
    assert!((px.x - expected).abs() < 1e-9);
    // Written as an OmniMVS config and read back: the same rig.
    let out = dir.join("config.yaml");
    omnimvs::write_config(&config, &out).unwrap();
    assert_same_projection(&config, &omnimvs::read_config(&out).unwrap());
}

#[test]
fn missing_file_is_an_io_error_naming_it() {
    let err = omnimvs::read_config(Path::new("/nonexistent/config.yaml")).unwrap_err();
    assert!(
        err.to_string().contains("/nonexistent/config.yaml"),
        "{err}"
    );
}
