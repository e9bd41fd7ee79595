//! Shared checks that every camera model must pass (test builds only).

// std for printing the measured figures; this module exists in test builds
// only (`#[cfg(test)] mod testing`), the core itself stays no_std.
extern crate std;

use super::model::{angle_from_axis, CameraModel};
use nalgebra::{Matrix2x3, Vector2, Vector3};

/// Round trip unproject → project over a grid of pixels covering the whole
/// image, and project → unproject over directions covering the whole field
/// of view. Asserts the worst pixel error ≤ `tol_px` and that the valid area
/// is not trivially small. Returns the worst error in pixels.
pub(crate) fn check_round_trip<C: CameraModel>(cam: &C, tol_px: f64) -> f64 {
    let size = cam.image_size();
    let (w, h) = (f64::from(size.width), f64::from(size.height));
    let steps = 120;
    let mut worst = 0.0_f64;
    let mut valid = 0;
    for i in 0..=steps {
        for j in 0..=steps {
            // Stay 0.01 px inside the image edges, where rounding decides.
            let fx = f64::from(i) / f64::from(steps);
            let fy = f64::from(j) / f64::from(steps);
            let px = Vector2::new(-0.49 + (w - 0.02) * fx, -0.49 + (h - 0.02) * fy);
            let Some(ray) = cam.unproject(&px) else {
                continue;
            };
            assert!((ray.norm() - 1.0).abs() < 1e-12);
            let back = cam
                .project(&(ray * 3.7))
                .unwrap_or_else(|| panic!("pixel {px:?} unprojects but its ray does not project"));
            worst = worst.max((back - px).norm());
            valid += 1;
        }
    }
    assert!(valid > steps * steps / 4, "only {valid} valid pixels");
    // Directions over the whole field of view, up to its edge.
    let half = 0.5 * cam.max_fov();
    let mut projected = 0;
    for i in 0..=90 {
        let alpha = half * f64::from(i) / 90.0 * (1.0 - 1e-9);
        for k in 0..36 {
            let az = core::f64::consts::TAU * f64::from(k) / 36.0;
            let dir = Vector3::new(
                libm::sin(alpha) * libm::cos(az),
                libm::sin(alpha) * libm::sin(az),
                libm::cos(alpha),
            );
            let Some(px) = cam.project(&(dir * 2.0)) else {
                continue;
            };
            projected += 1;
            let ray = cam
                .unproject(&px)
                .unwrap_or_else(|| panic!("{dir:?} projects to {px:?} which does not unproject"));
            let back = cam
                .project(&ray)
                .unwrap_or_else(|| panic!("ray {ray:?} does not project"));
            worst = worst.max((back - px).norm());
            assert!(
                (ray - dir).norm() < 1e-6,
                "direction {dir:?} came back as {ray:?}"
            );
        }
    }
    assert!(
        projected > 91 * 36 / 2,
        "only {projected} directions project"
    );
    std::println!(
        "{}: round trip worst {worst:.2e} px over {valid} pixels and {projected} directions",
        core::any::type_name::<C>()
    );
    assert!(worst <= tol_px, "round-trip error {worst} px > {tol_px} px");
    worst
}

/// Compares `project_with_jacobian` against central finite differences over
/// points spread over the field of view; asserts the worst relative error
/// (Frobenius norm) ≤ `tol`. Returns it.
pub(crate) fn check_jacobians<C: CameraModel>(cam: &C, tol: f64) -> f64 {
    let half = 0.5 * cam.max_fov();
    let mut worst = 0.0_f64;
    let mut checked = 0;
    for i in 0..40 {
        // Stay off the exact FOV edge, where the finite-difference stencil
        // leaves the valid set.
        let alpha = (half - 1e-3) * (f64::from(i) + 0.5) / 40.0;
        for k in 0..12 {
            let az = core::f64::consts::TAU * (f64::from(k) + 0.3) / 12.0;
            let depth = 0.5 + 0.7 * f64::from(k % 4);
            let p = Vector3::new(
                libm::sin(alpha) * libm::cos(az),
                libm::sin(alpha) * libm::sin(az),
                libm::cos(alpha),
            ) * depth;
            let Some((px, j)) = cam.project_with_jacobian(&p) else {
                continue;
            };
            let plain = cam
                .project(&p)
                .expect("project agrees with project_with_jacobian");
            assert!((plain - px).norm() < 1e-9);
            let step = 1e-5 * p.norm();
            let mut fd = Matrix2x3::zeros();
            let mut ok = true;
            for c in 0..3 {
                let mut dp = Vector3::zeros();
                dp[c] = step;
                match (cam.project(&(p + dp)), cam.project(&(p - dp))) {
                    (Some(a), Some(b)) => fd.set_column(c, &((a - b) / (2.0 * step))),
                    _ => ok = false,
                }
            }
            if !ok {
                continue;
            }
            let rel = (j - fd).norm() / j.norm().max(1e-12);
            worst = worst.max(rel);
            checked += 1;
        }
    }
    assert!(checked > 40 * 12 / 2, "only {checked} points checked");
    // The figure the foundation issue asks for: `cargo test -p omnislam-core camera -- --nocapture`.
    std::println!(
        "{}: Jacobian worst relative error {worst:.2e} over {checked} points",
        core::any::type_name::<C>()
    );
    assert!(worst <= tol, "Jacobian relative error {worst} > {tol}");
    worst
}

/// Points the camera cannot see give `None`, never garbage.
pub(crate) fn check_rejects_invisible<C: CameraModel>(cam: &C) {
    let half = 0.5 * cam.max_fov();
    for k in 0..24 {
        let az = core::f64::consts::TAU * f64::from(k) / 24.0;
        for extra in [1e-4, 0.1, 0.5] {
            let alpha = half + extra;
            if alpha >= core::f64::consts::PI {
                continue;
            }
            let p = Vector3::new(
                libm::sin(alpha) * libm::cos(az),
                libm::sin(alpha) * libm::sin(az),
                libm::cos(alpha),
            );
            assert!(angle_from_axis(&p) > half);
            assert!(cam.project(&p).is_none(), "{p:?} beyond the FOV projects");
            assert!(cam.project_with_jacobian(&p).is_none());
        }
    }
    assert!(cam.project(&Vector3::zeros()).is_none());
    assert!(cam.project(&Vector3::new(f64::NAN, 0.0, 1.0)).is_none());
    assert!(cam
        .project(&Vector3::new(0.0, 0.0, f64::INFINITY))
        .is_none());
    let size = cam.image_size();
    let (w, h) = (f64::from(size.width), f64::from(size.height));
    for px in [
        Vector2::new(-0.6, h / 2.0),
        Vector2::new(w - 0.5, h / 2.0),
        Vector2::new(w / 2.0, -1.0),
        Vector2::new(w / 2.0, h + 10.0),
        Vector2::new(f64::NAN, 1.0),
        Vector2::new(1e30, 1e30),
    ] {
        assert!(
            cam.unproject(&px).is_none(),
            "{px:?} outside the image unprojects"
        );
    }
    // Pixels in the image corners lie beyond the field of view of a fisheye
    // whose image circle fits the sensor: every ray that comes back must be
    // within the FOV.
    for px in [Vector2::new(0.0, 0.0), Vector2::new(w - 1.0, h - 1.0)] {
        if let Some(ray) = cam.unproject(&px) {
            assert!(angle_from_axis(&ray) <= half + 1e-12);
        }
    }
}
