//! The system end to end through its library calls: a simulated urban
//! sequence (`sim::simulate`), then `run::run_system` on it — the odometry,
//! the sweep on every keyframe beside it, the TSDF at the estimated poses —
//! and the metrics it writes against the ground truth: the depth error,
//! the trajectory error and the map's completeness and accuracy against
//! the map of the true depth at the true poses.
//!
//! The demo's figures (30 frame sets) come from `omnislam demo` and are in
//! `docs/run.md`; the bounds here are those of a short sequence, with room
//! for the machine's rounding.

use omnislam_sim::io::read_tum;
use omnislam_sim::map::read_ply;
use omnislam_sim::progress::Silent;
use omnislam_sim::run::{run_system, RunJob};
use omnislam_sim::sim::{simulate, SceneKind, SimParams};
use omnislam_tests::scratch_dir;
use serde_json::Value;
use std::sync::atomic::AtomicBool;

/// Frame sets of the short sequence: 16 m of street at 1 m per frame set.
const FRAMES: usize = 16;

fn number(v: &Value, path: &[&str]) -> f64 {
    path.iter()
        .try_fold(v, |v, k| v.get(k))
        .and_then(Value::as_f64)
        .unwrap_or_else(|| panic!("no number at {path:?} in {v:#}"))
}

#[test]
fn sim_then_run_maps_and_localises_within_bounds() {
    let root = scratch_dir("run");
    let data = root.join("data");
    let out = root.join("out");
    simulate(&SimParams::new(SceneKind::Urban, FRAMES), &data, &Silent).unwrap();

    let job = RunJob::new(data.clone(), out.clone());
    let summary = run_system(&job, &Silent, &AtomicBool::new(false)).unwrap();
    let m = summary
        .metrics
        .clone()
        .expect("the simulator writes ground truth");
    let depth_e = number(&m, &["depth", "metrics", "mean_e"]);
    let ate = number(&m, &["trajectory", "ate", "rmse_percent_of_path"]);
    let scores = m["map"]["scores"].as_array().expect("map scores");
    let at = |key: &str| {
        let s = scores
            .iter()
            .find(|s| s["threshold"].as_f64() == Some(0.3))
            .expect("a 0.3 m score");
        number(s, &[key])
    };
    let (completeness, accuracy) = (at("completeness"), at("accuracy"));
    eprintln!(
        "{} frame sets: {} tracked, {} keyframes, {} fused; depth E {depth_e:.3} %, ATE {ate:.3} %, \
         completeness {completeness:.3}, accuracy {accuracy:.3} at 0.3 m",
        summary.frames, summary.tracked, summary.keyframes, summary.beside.fused
    );

    // The first frame set initialises; every other one is tracked; every
    // keyframe got a depth map (asked ahead where its motion foretold it:
    // a foretold frame set that did not become one has a map too), and
    // every map was fused.
    assert_eq!(summary.tracked, FRAMES - 1);
    assert!(summary.keyframes >= 3, "{} keyframes", summary.keyframes);
    let keyframe_maps = summary
        .per_frame
        .iter()
        .filter(|f| f.keyframe && f.depth)
        .count();
    assert_eq!(keyframe_maps, summary.keyframes);
    assert!(summary.beside.depth_maps <= summary.keyframes + 2);
    assert_eq!(summary.beside.fused, summary.beside.depth_maps);
    // Bounds of the short sequence (measured: see docs/run.md).
    assert!(depth_e > 0.0 && depth_e < 1.0, "depth E {depth_e} %");
    assert!(ate < 0.3, "ATE {ate} % of the path");
    assert!(completeness > 0.6, "completeness {completeness}");
    assert!(accuracy > 0.7, "accuracy {accuracy}");

    // The output contract.
    let est = read_tum(&out.join("trajectory.tum")).unwrap();
    assert_eq!(est.len(), FRAMES, "one pose per frame set");
    let kf = read_tum(&out.join("keyframes.tum")).unwrap();
    assert_eq!(kf.len(), summary.keyframes);
    assert!(!read_ply(&out.join("mesh.ply"))
        .unwrap()
        .triangles
        .is_empty());
    let listed: Value =
        serde_json::from_slice(&std::fs::read(out.join("depth/depth.json")).unwrap()).unwrap();
    assert_eq!(
        listed["frames"].as_array().unwrap().len(),
        summary.beside.depth_maps
    );
    let run: Value = serde_json::from_slice(&std::fs::read(out.join("run.json")).unwrap()).unwrap();
    assert_eq!(run["frames"], FRAMES);
    assert_eq!(run["interrupted"], false);
    assert!(out.join("metrics.json").is_file());
    report_loads_in_a_browser(&out.join("report.html"));
    let _ = std::fs::remove_dir_all(&root);
}

/// The run's `report.html` passes `scripts/check-report.sh` (headless
/// Chromium: every image decoded, no script or resource error); skipped
/// loudly without Chromium, a failure under `CI=true`.
fn report_loads_in_a_browser(report: &std::path::Path) {
    let script =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../scripts/check-report.sh");
    let out = std::process::Command::new("bash")
        .arg(&script)
        .arg(report)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    match out.status.code() {
        Some(0) => {}
        Some(2) if stderr.contains("no chromium") => {
            omnislam_sim::samples::skip(&format!("the run's report in a browser: {stderr}"));
        }
        _ => panic!("{}: {stderr}", report.display()),
    }
}
