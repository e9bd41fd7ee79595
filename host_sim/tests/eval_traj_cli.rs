//! `omnislam eval traj` through the binary on small TUM files: the JSON
//! fields on an estimate whose error is known (every other pose of a loop
//! shifted ±d off its plane: ATE exactly d), and clear errors for files
//! without common timestamps, too few poses, or a missing file.

use omnislam_core::math::{Se3, So3, Vector3};
use omnislam_sim::io::{write_tum, TumPose};
use std::path::{Path, PathBuf};
use std::process::Command;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_omnislam"))
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!(
        "omnislam-eval-traj-cli-{}-{name}",
        std::process::id()
    ));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A 40-gon with 1 m edges (path 39 m), poses heading along it, 10 Hz,
/// every other one shifted by `shift` in ±z from `t0` on.
fn loop_poses(t0: f64, shift: f64) -> Vec<TumPose> {
    let n = 40;
    let radius = 0.5 / (std::f64::consts::PI / n as f64).sin();
    (0..n)
        .map(|k| {
            let a = 2.0 * std::f64::consts::PI * k as f64 / n as f64;
            let sign = if k % 2 == 0 { 1.0 } else { -1.0 };
            TumPose {
                t: t0 + 0.1 * k as f64,
                T_world_rig: Se3::new(
                    So3::exp(&Vector3::new(0.0, 0.0, a + std::f64::consts::FRAC_PI_2)),
                    Vector3::new(radius * a.cos(), radius * a.sin(), sign * shift),
                ),
            }
        })
        .collect()
}

fn eval(est: &Path, gt: &Path, extra: &[&str]) -> std::process::Output {
    bin()
        .args(["eval", "traj", "--est"])
        .arg(est)
        .arg("--gt")
        .arg(gt)
        .args(extra)
        .output()
        .unwrap()
}

fn stderr_of_failure(out: &std::process::Output) -> String {
    assert!(!out.status.success(), "should have failed");
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(!err.contains("panicked"), "panicked: {err}");
    err
}

#[test]
fn prints_the_errors_of_a_known_estimate() {
    let dir = tmp("known");
    let (gt, est) = (dir.join("gt.tum"), dir.join("est.tum"));
    let d = 0.25;
    write_tum(&gt, &loop_poses(0.0, 0.0)).unwrap();
    write_tum(&est, &loop_poses(0.0, d)).unwrap();
    let out = eval(&est, &gt, &[]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let j: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let f = |v: &serde_json::Value| v.as_f64().unwrap();
    assert_eq!(j["association"]["poses_matched"], 40);
    assert_eq!(j["association"]["est_unmatched"], 0);
    assert_eq!(j["association"]["gt_unmatched"], 0);
    assert!((f(&j["gt_path_length_m"]) - 39.0).abs() < 1e-6);
    assert_eq!(j["alignment"]["kind"], "se3");
    // The files hold 9 decimals: d to 1e-7.
    for key in ["rmse", "mean", "median", "max"] {
        let v = f(&j["ate"]["translation_m"][key]);
        assert!((v - d).abs() < 1e-7, "{key} {v}");
    }
    let pct = f(&j["ate"]["rmse_percent_of_path"]);
    assert!((pct - 100.0 * d / 39.0).abs() < 1e-5, "{pct}");
    assert!((f(&j["start_to_end"]["aligned_m"]) - 2.0 * d).abs() < 1e-6);
    assert_eq!(f(&j["rpe"]["delta_m"]), 10.0);
    assert!(j["rpe"]["count"].as_u64().unwrap() >= 29);
    for key in ["translation_percent", "rotation_deg_per_m"] {
        for stat in ["rmse", "mean"] {
            assert!(j["rpe"][key][stat].is_number(), "{key}.{stat}");
        }
    }
    assert!(j["est"].as_str().unwrap().ends_with("est.tum"));
    // A shorter segment and the chained pairs are taken.
    let out = eval(&est, &gt, &["--segment", "5", "--rpe-pairs", "chained"]);
    let j: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(f(&j["rpe"]["delta_m"]), 5.0);
    assert_eq!(j["rpe"]["pairs"], "chained");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn clear_errors_for_files_that_cannot_be_compared() {
    let dir = tmp("errors");
    let (gt, est) = (dir.join("gt.tum"), dir.join("est.tum"));
    write_tum(&gt, &loop_poses(0.0, 0.0)).unwrap();
    // The estimate's clock starts at 1000 s: nothing matches...
    write_tum(&est, &loop_poses(1000.0, 0.0)).unwrap();
    let err = stderr_of_failure(&eval(&est, &gt, &[]));
    assert!(err.contains("no common timestamps"), "{err}");
    assert!(err.contains("est.tum against"), "{err}");
    // ... unless shifted back.
    let out = eval(&est, &gt, &["--t-offset", "-1000"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // Two poses are too few to align.
    write_tum(&est, &loop_poses(0.0, 0.0)[..2]).unwrap();
    let err = stderr_of_failure(&eval(&est, &gt, &[]));
    assert!(err.contains("only 2 poses matched"), "{err}");
    // A bad option and a missing file.
    let err = stderr_of_failure(&eval(&gt, &gt, &["--segment", "0"]));
    assert!(err.contains("segment"), "{err}");
    let err = stderr_of_failure(&eval(&dir.join("missing.tum"), &gt, &[]));
    assert!(err.contains("missing.tum"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}
