//! `omnislam calib project` / `unproject` through the binary: the output
//! format, round trips in both frames, `nan` for points a camera cannot see,
//! and a clear error on lines that are not numbers.

use omnislam_core::camera::CameraModel;
use omnislam_sim::calib;
use std::io::Write;
use std::process::{Command, Output, Stdio};

/// Runs `omnislam calib ARGS` with `input` on stdin.
fn calib_cli(args: &[&str], input: &str) -> Output {
    let mut child = Command::new(env!("CARGO_BIN_EXE_omnislam"))
        .arg("calib")
        .args(args)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // The tool may reject its arguments before it reads stdin: a broken
    // pipe here is then expected, and the exit status tells the rest.
    let _ = child.stdin.take().unwrap().write_all(input.as_bytes());
    child.wait_with_output().unwrap()
}

/// The numbers of each output line.
fn numbers(out: &Output) -> Vec<Vec<f64>> {
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout)
        .lines()
        .map(|l| l.split_whitespace().map(|v| v.parse().unwrap()).collect())
        .collect()
}

#[test]
fn project_then_unproject_in_the_rig_frame_returns_the_points_ray() {
    // Points around the built-in rig, 1–20 m away, many seen by camera 2.
    let points: Vec<[f64; 3]> = (0..60)
        .map(|i| {
            let a = i as f64 * 0.37;
            let r = 1.0 + (i % 7) as f64 * 3.0;
            [r * a.cos(), 0.3 * (i % 5) as f64 - 0.6, r * a.sin()]
        })
        .collect();
    let input: String = points
        .iter()
        .map(|p| format!("{} {} {}\n", p[0], p[1], p[2]))
        .collect();
    let pixels = numbers(&calib_cli(&["project", "--cam", "2"], &input));
    assert_eq!(pixels.len(), points.len());
    let visible: Vec<_> = pixels
        .iter()
        .zip(&points)
        .filter(|(px, _)| px[0].is_finite())
        .collect();
    assert!(visible.len() > 20, "only {} points visible", visible.len());
    let input: String = visible
        .iter()
        .map(|(px, _)| format!("{:.9} {:.9}\n", px[0], px[1]))
        .collect();
    let rays = numbers(&calib_cli(&["unproject", "--cam", "2"], &input));
    let rig = calib::default_rig();
    let centre = rig.cameras[1].T_rig_cam.translation;
    for (ray, (_, p)) in rays.iter().zip(&visible) {
        assert_eq!(ray.len(), 6);
        // The origin is camera 2's centre; the direction points at p.
        let o = [ray[0], ray[1], ray[2]];
        for k in 0..3 {
            assert!((o[k] - centre[k]).abs() < 1e-6, "{o:?}");
        }
        let to_p: Vec<f64> = (0..3).map(|k| p[k] - o[k]).collect();
        let len = to_p.iter().map(|v| v * v).sum::<f64>().sqrt();
        let cos = (0..3).map(|k| to_p[k] / len * ray[3 + k]).sum::<f64>();
        assert!(cos > 1.0 - 1e-9, "ray {ray:?} misses {p:?}");
    }
}

#[test]
fn camera_frame_output_matches_the_model_and_invisible_points_give_nan() {
    let rig = calib::default_rig();
    let cam = &rig.cameras[0].model;
    // On axis, 60° and 105° off axis (inside the 220° FOV), behind the camera.
    let input = "0 0 4\n0.866 0 0.5\n0.9659 0 -0.2588\n0 0 -4\n0.1 0.1 -1\n";
    let pixels = numbers(&calib_cli(
        &["project", "--cam", "1", "--frame", "cam"],
        input,
    ));
    assert_eq!(pixels.len(), 5);
    for (line, px) in input.lines().zip(&pixels).take(3) {
        let p: Vec<f64> = line.split(' ').map(|v| v.parse().unwrap()).collect();
        let expected = cam
            .project(&omnislam_core::math::Vector3::new(p[0], p[1], p[2]))
            .unwrap();
        assert!((px[0] - expected.x).abs() < 1e-5 && (px[1] - expected.y).abs() < 1e-5);
    }
    for px in &pixels[3..] {
        assert!(px.iter().all(|v| v.is_nan()), "{px:?}");
    }
    // Pixels outside the image or outside the FOV circle unproject to nan.
    let rays = numbers(&calib_cli(
        &["unproject", "--cam", "1", "--frame", "cam"],
        "-5 10\n400 900\n2 2\n",
    ));
    assert_eq!(rays.len(), 3);
    for ray in &rays {
        assert_eq!(ray.len(), 6);
        assert!(ray.iter().all(|v| v.is_nan()), "{ray:?}");
    }
}

#[test]
fn bad_lines_and_bad_cameras_are_clear_errors() {
    for (args, input, expected) in [
        (&["project", "--cam", "1"][..], "1 2\n", "line 1"),
        (&["project", "--cam", "1"][..], "0 0 1\nx y z\n", "line 2"),
        (&["unproject", "--cam", "1"][..], "1 2 3\n", "line 1"),
        (&["project", "--cam", "5"][..], "0 0 1\n", "5"),
        (&["project", "--cam", "0"][..], "0 0 1\n", "0"),
    ] {
        let out = calib_cli(args, input);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{args:?} {input:?}: exit 0");
        assert!(!stderr.contains("panicked"), "{stderr}");
        assert!(stderr.contains(expected), "{args:?}: {stderr}");
    }
}
