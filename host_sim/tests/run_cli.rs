//! `omnislam run` through the binary on bad input and on SIGINT.
//!
//! Bad input (a missing folder, a missing frame, an image of another size,
//! a corrupt PNG, a config that does not match the images) must end in one
//! `error:` line that names the file, a non-zero exit, no panic, and
//! nothing written outside OUT. SIGINT must stop the run cleanly with every
//! output written and valid for the frame sets done.
//!
//! The sequences are the urban scene seen by the built-in rig at a quarter
//! of its size (200×192 images), with a small sweep on the CPU.

use omnislam_sim::calib::{default_rig, omnimvs::write_config};
use omnislam_sim::io::read_tum;
use omnislam_sim::map::read_ply;
use omnislam_sim::progress::Silent;
use omnislam_sim::sim::rigs::scaled;
use omnislam_sim::sim::{simulate, SceneKind, SimParams};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::{Duration, Instant};

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("omnislam-run-cli-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A quarter-size urban sequence of `frames` frame sets in `root/data`.
fn sequence(root: &Path, frames: usize) -> PathBuf {
    let rig = root.join("rig.yaml");
    write_config(&scaled(&default_rig(), 0.25).unwrap(), &rig).unwrap();
    let data = root.join("data");
    let sim = SimParams {
        rig_file: Some(rig),
        ..SimParams::new(SceneKind::Urban, frames)
    };
    simulate(&sim, &data, &Silent).unwrap();
    data
}

/// `omnislam run` of `data` into `out` on the CPU with a small sweep.
fn run(data: &Path, out: &Path) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_omnislam"));
    c.args([
        "run",
        "--backend",
        "cpu",
        "--width",
        "160",
        "--height",
        "40",
    ])
    .args(["--ndepth", "32", "--data"])
    .arg(data)
    .arg("--out")
    .arg(out);
    c
}

/// Every file under `dir` with its length (what a run must not change).
fn listing(dir: &Path) -> Vec<(PathBuf, u64)> {
    let mut all = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let e = e.unwrap();
            let meta = e.metadata().unwrap();
            if meta.is_dir() {
                stack.push(e.path());
            } else {
                all.push((e.path(), meta.len()));
            }
        }
    }
    all.sort();
    all
}

/// The run failed with one `error:` line naming `what`, without a panic.
fn assert_refused(output: &Output, what: &str) {
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(!output.status.success(), "accepted:\n{stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
    let errors: Vec<&str> = stderr.lines().filter(|l| l.starts_with("error:")).collect();
    assert_eq!(errors.len(), 1, "one error line:\n{stderr}");
    assert!(
        errors[0].contains(what),
        "`{what}` not named in: {}",
        errors[0]
    );
}

#[test]
fn bad_input_is_one_error_naming_the_file() {
    let root = tmp("bad");
    let good = sequence(&root, 3);
    let copy = |name: &str| -> PathBuf {
        let dir = root.join(name);
        for (path, _) in listing(&good) {
            let to = dir.join(path.strip_prefix(&good).unwrap());
            std::fs::create_dir_all(to.parent().unwrap()).unwrap();
            std::fs::copy(&path, &to).unwrap();
        }
        dir
    };
    let missing = root.join("no-such-dataset");
    let out = root.join("out-missing");
    assert_refused(&run(&missing, &out).output().unwrap(), "no-such-dataset");
    assert!(
        !out.exists(),
        "nothing written for a dataset that is not there"
    );

    let gap = copy("gap");
    std::fs::remove_file(gap.join("cam3/00002.png")).unwrap();
    let size = copy("size");
    image::GrayImage::new(64, 48)
        .save(size.join("cam2/00001.png"))
        .unwrap();
    let corrupt = copy("corrupt");
    std::fs::write(
        corrupt.join("cam1/00002.png"),
        b"\x89PNG\r\n\x1a\nnot a png",
    )
    .unwrap();
    let config = copy("config");
    write_config(
        &scaled(&default_rig(), 0.5).unwrap(),
        &config.join("config.yaml"),
    )
    .unwrap();
    for (data, what) in [
        (&gap, "00002"),
        (&size, "cam2/00001.png"),
        (&corrupt, "cam1/00002.png"),
        (&config, "cam1/00001.png"),
    ] {
        let before = listing(data);
        let out = root.join(format!(
            "out-{}",
            data.file_name().unwrap().to_string_lossy()
        ));
        assert_refused(&run(data, &out).output().unwrap(), what);
        assert_eq!(listing(data), before, "the dataset is left as it was");
    }
    let _ = std::fs::remove_dir_all(&root);
}

#[test]
fn sigint_stops_cleanly_with_every_output_valid() {
    let root = tmp("sigint");
    let frames = 40;
    let data = sequence(&root, frames);
    let out = root.join("out");
    let mut child = run(&data, &out).spawn().unwrap();
    // The first keyframe's depth map is written in the first frame set:
    // interrupt as soon as it is there.
    let start = Instant::now();
    while !out.join("depth/00001_conf.png").is_file() {
        assert!(start.elapsed() < Duration::from_secs(300), "no depth map");
        std::thread::sleep(Duration::from_millis(20));
    }
    let killed = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(killed.success());
    let status = child.wait().unwrap();
    assert!(
        status.success(),
        "an interrupted run exits cleanly: {status}"
    );

    let run: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("run.json")).unwrap()).unwrap();
    assert_eq!(run["interrupted"], true, "{run:#}");
    let done = run["frames"].as_u64().unwrap() as usize;
    assert!(done >= 1 && done < frames, "{done} of {frames} frame sets");
    assert_eq!(read_tum(&out.join("trajectory.tum")).unwrap().len(), done);
    assert_eq!(run["per_frame"].as_array().unwrap().len(), done);
    read_ply(&out.join("mesh.ply")).expect("a valid mesh of what was fused");
    let metrics: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("metrics.json")).unwrap()).unwrap();
    assert!(metrics.get("depth").is_some(), "{metrics:#}");
    let _ = std::fs::remove_dir_all(&root);
}
