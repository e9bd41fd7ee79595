//! `omnislam run` on the real sample `itbt_sample` (3 frame sets of a real
//! 1600×1532 grey rig, no ground truth): it completes and writes depth
//! maps, a trajectory and a mesh, and no `metrics.json`. The sample's
//! three frame sets are three different places, so the odometry reports
//! them as such (one initialising, the others lost: `docs/vo.md`); this
//! checks the outputs, not the tracking.
//!
//! A reduced 160×40×48 sweep on the CPU (the outputs do not depend on the
//! grid size). Skipped loudly without the sample; a failure under `CI=true`.

use omnislam_sim::io::read_tum;
use omnislam_sim::map::read_ply;
use omnislam_sim::samples::sample;
use std::process::Command;

#[test]
fn itbt_sample_runs_to_depth_trajectory_and_mesh() {
    let Some(data) = sample("itbt_sample") else {
        return;
    };
    let out = std::env::temp_dir().join(format!("omnislam-run-real-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let output = Command::new(env!("CARGO_BIN_EXE_omnislam"))
        .args([
            "run",
            "--backend",
            "cpu",
            "--width",
            "160",
            "--height",
            "40",
        ])
        .args(["--ndepth", "48", "--data"])
        .arg(&data)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    assert_eq!(read_tum(&out.join("trajectory.tum")).unwrap().len(), 3);
    assert!(!read_tum(&out.join("keyframes.tum")).unwrap().is_empty());
    for n in 1..=3 {
        assert!(
            out.join(format!("depth/{n:05}.tiff")).is_file(),
            "frame {n}"
        );
        assert!(out.join(format!("depth/{n:05}.png")).is_file(), "frame {n}");
    }
    let mesh = read_ply(&out.join("mesh.ply")).unwrap();
    assert!(!mesh.triangles.is_empty(), "a mesh of the first frame set");
    assert!(
        !out.join("metrics.json").exists(),
        "no ground truth, no metrics"
    );
    let run: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("run.json")).unwrap()).unwrap();
    assert_eq!(run["frames"], 3);
    let _ = std::fs::remove_dir_all(&out);
}
