//! Inputs that once hung, were accepted silently or left stale files:
//! a PLY whose vertex element claims 2^64 − 1 items and has no properties
//! (`eval map` looped forever), `sim --force` over a former run (its frames,
//! maps and files stayed), and a dataset without `dataset.end` with a gap in
//! its frames (every frame after the gap was dropped).

use omnislam_sim::calib::{self, omnimvs, RigConfig};
use omnislam_sim::dataset::{Dataset, GT_DEPTH_DIR};
use omnislam_sim::sim::render::RenderOptions;
use omnislam_sim::sim::rigs::scaled;
use omnislam_sim::sim::scenes::{SceneKind, SceneParams};
use omnislam_sim::sim::sequence::{generate, SequenceSpec};
use std::path::{Path, PathBuf};
use std::process::Command;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_omnislam"))
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!(
        "omnislam-input-robustness-{}-{name}",
        std::process::id()
    ));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The built-in rig at a quarter of its size (fast to render), with the
/// camera ids `first_id ..`.
fn small_rig(first_id: u32) -> RigConfig {
    let mut rig = scaled(&calib::default_rig(), 0.25).expect("the built-in rig scales");
    for (k, cam) in rig.cameras.iter_mut().enumerate() {
        cam.cam_id = first_id + k as u32;
        cam.img_dir = format!("cam{}", cam.cam_id);
    }
    rig
}

/// Writes `rig` as an OmniMVS config into `dir` and returns its path.
fn rig_file(dir: &Path, name: &str, rig: &RigConfig) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, omnimvs::format_config(rig)).unwrap();
    p
}

fn sim(out: &Path, rig: &Path, args: &[&str]) -> std::process::Output {
    bin()
        .args(["sim", "--ideal", "--supersample", "1", "--config"])
        .arg(rig)
        .arg("--out")
        .arg(out)
        .args(args)
        .output()
        .unwrap()
}

fn ok(o: &std::process::Output) {
    assert!(
        o.status.success(),
        "failed:\n{}\n{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
}

/// The sorted names in `dir`.
fn names(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

#[test]
fn eval_map_refuses_a_property_less_vertex_element_at_once() {
    let dir = tmp("ply");
    let h = dir.join("h.ply");
    std::fs::write(
        &h,
        "ply\nformat ascii 1.0\nelement vertex 18446744073709551615\nend_header\n",
    )
    .unwrap();
    let o = bin()
        .args(["eval", "map", "--pred"])
        .arg(&h)
        .arg("--gt")
        .arg(&h)
        .output()
        .unwrap();
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("h.ply") && err.contains("no property x"),
        "{err}"
    );
}

#[test]
fn sim_force_replaces_a_former_run_and_keeps_other_files() {
    let dir = tmp("force");
    let rig = rig_file(&dir, "rig.yaml", &small_rig(1));
    let out = dir.join("s");
    ok(&sim(&out, &rig, &["--scene", "things", "--frames", "3"]));
    std::fs::write(out.join("keep.txt"), b"mine").unwrap();
    std::fs::create_dir_all(out.join("notes")).unwrap();
    std::fs::write(out.join("notes/n.txt"), b"also mine").unwrap();

    // Without --force a non-empty folder is refused and left as it is.
    let refused = sim(&out, &rig, &["--scene", "urban", "--frames", "1"]);
    assert!(!refused.status.success());
    assert!(out.join("cam1/00003.png").is_file());

    ok(&sim(
        &out,
        &rig,
        &["--scene", "urban", "--frames", "1", "--force", "--no-ply"],
    ));
    assert!(
        !out.join("scene_gt.ply").exists(),
        "stale things scene_gt.ply"
    );
    for cam in 1..=4 {
        assert_eq!(names(&out.join(format!("cam{cam}"))), ["00001.png"]);
    }
    assert_eq!(names(&out.join(GT_DEPTH_DIR)), ["00001.tiff"]);
    let tum = std::fs::read_to_string(out.join("trajectory_gt.tum")).unwrap();
    assert_eq!(tum.lines().count(), 1);
    let scene: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("scene.json")).unwrap()).unwrap();
    assert_eq!(scene["scene"], "urban");
    assert_eq!(std::fs::read(out.join("keep.txt")).unwrap(), b"mine");
    assert_eq!(
        std::fs::read(out.join("notes/n.txt")).unwrap(),
        b"also mine"
    );
    assert_eq!(Dataset::open(&out).unwrap().frames, [1]);
}

#[test]
fn sim_force_removes_the_cameras_of_a_former_rig() {
    let dir = tmp("force-ids");
    let rig58 = rig_file(&dir, "rig58.yaml", &small_rig(5));
    let rig14 = rig_file(&dir, "rig14.yaml", &small_rig(1));
    let out = dir.join("s");
    ok(&sim(&out, &rig58, &["--scene", "things", "--frames", "2"]));
    assert!(out.join("cam5/00002.png").is_file() && out.join("mask8.png").is_file());
    std::fs::write(out.join("cam9.txt"), b"mine").unwrap();
    ok(&sim(
        &out,
        &rig14,
        &["--scene", "things", "--frames", "1", "--force"],
    ));
    assert_eq!(
        names(&out),
        [
            "cam1",
            "cam2",
            "cam3",
            "cam4",
            "cam9.txt",
            "config.yaml",
            "mask1.png",
            "mask2.png",
            "mask3.png",
            "mask4.png",
            GT_DEPTH_DIR,
            "scene.json",
            "scene_gt.ply",
            "trajectory_gt.tum",
        ]
    );
}

#[test]
fn a_scanned_dataset_keeps_the_frames_after_a_gap() {
    let dir = tmp("gap");
    let spec = SequenceSpec {
        render: RenderOptions {
            supersample: 1,
            ..RenderOptions::default()
        },
        write_ply: false,
        ..SequenceSpec::new(SceneParams::new(SceneKind::Urban, 1), 5)
    };
    generate(&spec, &small_rig(1), &dir, &|_| {}).unwrap();
    assert_eq!(Dataset::open(&dir).unwrap().frames, [1, 2, 3, 4, 5]);

    // No dataset.end: the frames are found by scanning.
    let cfg = dir.join("config.yaml");
    let text = std::fs::read_to_string(&cfg).unwrap();
    let without_end: String = text
        .lines()
        .filter(|l| !l.trim_start().starts_with("end:"))
        .map(|l| format!("{l}\n"))
        .collect();
    assert_ne!(text, without_end);
    std::fs::write(&cfg, without_end).unwrap();
    // Frame 2 deleted, frame 3 incomplete (camera 3 missing), noise files.
    for cam in 1..=4 {
        std::fs::remove_file(dir.join(format!("cam{cam}/00002.png"))).unwrap();
    }
    std::fs::remove_file(dir.join("cam3/00003.png")).unwrap();
    std::fs::write(dir.join("cam1/notes.txt"), b"x").unwrap();
    std::fs::copy(dir.join("cam1/00004.png"), dir.join("cam1/0007.png")).unwrap();

    let ds = Dataset::open(&dir).unwrap();
    assert_eq!(ds.frames, [1, 4, 5]);
    assert_eq!(ds.range, None);
    assert_eq!(ds.load_frame_set(1).unwrap().len(), 4);
    assert!(ds.load_gt_inverse_depth(2).unwrap().is_some());
}
