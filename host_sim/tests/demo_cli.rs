//! `omnislam demo` through the binary: one frame set of the default urban
//! scene on the CPU backend, end to end (simulate, then the system: depth,
//! odometry, map, evaluation against the map of the true depth), and the
//! folder rules: a former demo's entries are replaced,
//! other files kept, a folder that is not a demo's but holds an entry of a
//! demo's name refused.

use std::path::PathBuf;
use std::process::Command;

fn bin() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_omnislam"));
    c.env_remove("OMNISLAM_VULKAN_DEVICE");
    c
}

/// `omnislam demo` of one frame set on the CPU into `out`, with `extra` options.
fn demo(out: &std::path::Path, extra: &[&str]) -> std::process::Output {
    bin()
        .args(["demo", "--frames", "1", "--backend", "cpu", "--out"])
        .arg(out)
        .args(extra)
        .output()
        .unwrap()
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("omnislam-demo-cli-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

#[test]
fn demo_runs_the_pipeline_and_replaces_only_its_own_files() {
    let out = tmp("run");
    // Somebody's folder that happens to hold a `depth/`: refused.
    std::fs::create_dir_all(out.join("depth")).unwrap();
    std::fs::write(out.join("depth/00009.tiff"), b"not the demo's").unwrap();
    let refused = demo(&out, &[]);
    assert!(!refused.status.success());
    let stderr = String::from_utf8_lossy(&refused.stderr);
    assert!(stderr.contains("not a demo's folder"), "{stderr}");
    assert!(out.join("depth/00009.tiff").is_file());

    // A former demo's folder (marked) with a stale depth map from a run with
    // more frames, and a file of the user's: the stale map goes, the file stays.
    std::fs::write(out.join(".omnislam-demo"), b"").unwrap();
    std::fs::write(out.join("keep.txt"), b"mine").unwrap();
    let run = demo(&out, &[]);
    let stdout = String::from_utf8_lossy(&run.stdout);
    assert!(
        run.status.success(),
        "demo failed:\n{stdout}\n{}",
        String::from_utf8_lossy(&run.stderr)
    );
    assert!(stdout.contains("mean E"), "{stdout}");
    assert!(!out.join("depth/00009.tiff").exists());
    assert_eq!(std::fs::read(out.join("keep.txt")).unwrap(), b"mine");
    for f in [
        "data/config.yaml",
        "run/depth/00001.tiff",
        "run/depth/depth.json",
        "run/mesh.ply",
        "run/map_gt/mesh.ply",
        "run/trajectory.tum",
        "run/run.json",
    ] {
        assert!(out.join(f).is_file(), "{f} missing");
    }

    let metrics: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("run/metrics.json")).unwrap()).unwrap();
    let depth = &metrics["depth"]["metrics"];
    assert_eq!(depth["frames"], 1);
    // The urban target (measured 0.36 % on this frame).
    let mean_e = depth["mean_e"].as_f64().unwrap();
    assert!(mean_e > 0.0 && mean_e <= 1.0, "mean E {mean_e} %");
    let scores = metrics["map"]["scores"].as_array().unwrap();
    assert_eq!(scores.len(), 3);
    let at_03 = scores
        .iter()
        .find(|s| s["threshold"].as_f64() == Some(0.3))
        .unwrap();
    // The map of the estimated depth against that of the true depth
    // (measured 0.974 / 0.950 on this frame).
    for key in ["completeness", "accuracy"] {
        let v = at_03[key].as_f64().unwrap();
        assert!(v >= 0.9, "{key} at 0.3 m: {v}");
    }
    // The demo's own folder is replaced on the next run without a word
    // (the README's main command can be run again).
    let again = demo(&out, &["--seed", "2"]);
    assert!(
        again.status.success(),
        "{}",
        String::from_utf8_lossy(&again.stderr)
    );
    assert_eq!(std::fs::read(out.join("keep.txt")).unwrap(), b"mine");
    let _ = std::fs::remove_dir_all(&out);
}
