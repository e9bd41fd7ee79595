//! The real rig samples load, and their cameras round-trip.

use omnislam_core::camera::{Camera, CameraModel};
use omnislam_core::math::Vector3;
use omnislam_sim::calib::{self, quality};
use omnislam_sim::samples::sample;

#[test]
fn real_configs_load_and_round_trip_within_1e3_px() {
    for (name, width, height) in [("itbt_sample", 1600, 1532), ("sunny_single", 800, 768)] {
        let Some(dir) = sample(name) else { continue };
        let config = calib::omnimvs::read_config(&dir.join("config.yaml")).unwrap();
        let rig = config.rig().unwrap();
        assert_eq!(config.cameras.len(), 4);
        for cam in &config.cameras {
            let size = cam.model.image_size();
            assert_eq!((size.width, size.height), (width, height));
            assert!(matches!(cam.model, Camera::Ocam(_)));
            let rt = quality::round_trip(&cam.model, 3.0);
            assert_eq!(rt.failures, 0, "{name} cam{}", cam.cam_id);
            assert!(
                rt.valid > rt.sampled / 3,
                "{name} cam{}: {rt:?}",
                cam.cam_id
            );
            assert!(
                rt.max_px <= 1e-3,
                "{name} cam{}: round trip {} px",
                cam.cam_id,
                rt.max_px
            );
            println!(
                "{name} cam{}: round trip max {:.2e} px over {} pixels",
                cam.cam_id, rt.max_px, rt.valid
            );
        }
        // Every camera sees a point 10 m along its own optical axis, near its centre.
        for k in 0..4 {
            let pose = rig.T_rig_cam(k).unwrap();
            let p = pose.transform_point(&Vector3::new(0.0, 0.0, 10.0));
            assert!(rig.project(k, &p).is_some());
        }
    }
}

#[test]
fn inv_poly_inconsistency_matches_the_measured_facts() {
    // NOTES.md: itbt's inv_poly is up to ~3.5 px off the inverse of its
    // poly; sunny's agrees to 0.006 px.
    if let Some(dir) = sample("itbt_sample") {
        let config = calib::omnimvs::read_config(&dir.join("config.yaml")).unwrap();
        let worst = config
            .cameras
            .iter()
            .map(|c| quality::inv_poly_inconsistency(&c.model, 4.0).unwrap())
            .fold(0.0, f64::max);
        assert!(
            (2.5..5.0).contains(&worst),
            "itbt inv_poly inconsistency {worst} px"
        );
    }
    if let Some(dir) = sample("sunny_single") {
        let config = calib::omnimvs::read_config(&dir.join("config.yaml")).unwrap();
        for c in &config.cameras {
            let worst = quality::inv_poly_inconsistency(&c.model, 4.0).unwrap();
            assert!(
                worst < 0.02,
                "sunny cam{} inv_poly inconsistency {worst} px",
                c.cam_id
            );
        }
    }
}

#[test]
fn sunny_rig_geometry_is_a_1_2_m_square() {
    let Some(dir) = sample("sunny_single") else {
        return;
    };
    let config = calib::omnimvs::read_config(&dir.join("config.yaml")).unwrap();
    let rig = config.rig().unwrap();
    assert!((rig.baseline(0, 2).unwrap() - 1.2).abs() < 1e-9);
    assert!((rig.baseline(0, 1).unwrap() - 0.6 * 2f64.sqrt()).abs() < 1e-9);
    assert_eq!(config.min_depth, 1.65);
    assert_eq!(config.img_fmt, "cam%d/%04d.png");
    // cam2 faces +x (right).
    let axis = rig.T_rig_cam(1).unwrap().transform_vector(&Vector3::z());
    assert!((axis - Vector3::x()).norm() < 1e-9);
}
