//! `omnislam depth` and `omnislam eval depth` through the binary on a tiny
//! dataset (the simulator's box room rendered through the built-in rig, a
//! 64×16×16 sweep), and the errors on bad input: images of the wrong size
//! or count, a config that does not match the images, NaN in a map.

use omnislam_core::sweep::{SweepGeometry, SweepParams};
use omnislam_sim::calib::default_rig;
use omnislam_sim::dataset::{DatasetWriter, GreyImage};
use omnislam_sim::depth::synthetic::{test_rig, SyntheticWorld};
use omnislam_sim::depth::{frame_of, CpuSweep, DepthError};
use omnislam_sim::io::{write_tiff_f32, MapF32};
use std::path::{Path, PathBuf};
use std::process::Command;

fn bin() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_omnislam"));
    // No Vulkan here: the CLI tests use the CPU reference.
    c.env_remove("OMNISLAM_VULKAN_DEVICE");
    c
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("omnislam-depth-cli-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// A one-frame dataset of the built-in rig with GT on a `gw × gh` grid.
fn tiny_dataset(dir: &Path, gw: usize, gh: usize) {
    let config = default_rig();
    let rig = config.rig().unwrap();
    let world = SyntheticWorld::demo(5);
    let w = DatasetWriter::create(dir, &config, 1).unwrap();
    for (k, img) in world.render_images(&rig).iter().enumerate() {
        w.write_image(k, 1, &img.data, img.width, img.height)
            .unwrap();
    }
    let grid = omnislam_core::sweep::EquirectGrid::new(gw, gh, std::f64::consts::FRAC_PI_4);
    w.write_gt_inverse_depth(
        1,
        &MapF32 {
            width: gw,
            height: gh,
            data: world.inverse_depth(&grid),
        },
    )
    .unwrap();
}

fn run_ok(cmd: &mut Command) -> String {
    let out = cmd.output().unwrap();
    assert!(
        out.status.success(),
        "failed: {}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// `omnislam depth` of `data` into `out` with the sweep options `sweep`.
fn depth_cmd(data: &Path, out: &Path, sweep: &[&str]) -> Command {
    let mut c = bin();
    c.args(["depth", "--data"])
        .arg(data)
        .arg("--out")
        .arg(out)
        .args(sweep);
    c
}

/// `omnislam eval depth` of the predictions in `pred` against `data`.
fn eval_cmd(data: &Path, pred: &Path) -> Command {
    let mut c = bin();
    c.args(["eval", "depth", "--data"])
        .arg(data)
        .arg("--pred")
        .arg(pred);
    c
}

fn run_err(cmd: &mut Command) -> String {
    let out = cmd.output().unwrap();
    assert!(!out.status.success(), "should have failed");
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(!err.contains("panicked"), "panicked: {err}");
    err
}

#[test]
fn depth_then_eval_through_the_binary_and_its_errors() {
    let data = tmp("data");
    let out = tmp("out");
    tiny_dataset(&data, 64, 16);
    let sweep = [
        "--width",
        "64",
        "--height",
        "16",
        "--ndepth",
        "16",
        "--backend",
        "cpu",
    ];
    run_ok(&mut depth_cmd(&data, &out, &sweep));
    for f in ["00001.tiff", "00001.png", "00001_conf.png", "depth.json"] {
        assert!(out.join(f).is_file(), "{f} missing");
    }
    let json = run_ok(&mut eval_cmd(&data, &out));
    let v: serde_json::Value = serde_json::from_str(&json).unwrap();
    let m = &v["metrics"];
    assert_eq!(m["frames"], 1);
    assert_eq!(m["rays"], 64 * 16);
    let e = m["mean_e"].as_f64().unwrap();
    eprintln!("tiny dataset: mean E {e:.3} %");
    // 5.0 % here; any constant index map scores 10.4–22 % on this room.
    assert!(e.is_finite() && e < 8.0, "mean E {e}");
    for k in ["share_e_gt_1", "share_e_gt_3", "share_e_gt_5", "rms_e"] {
        assert!(m[k].as_f64().is_some(), "{k}");
    }

    // The folder holds one sweep: the same one again replaces frame 1, and
    // depth.json lists it once; another sweep is refused and changes nothing.
    run_ok(&mut depth_cmd(&data, &out, &sweep));
    let listed = |dir: &Path| {
        let meta: serde_json::Value =
            serde_json::from_slice(&std::fs::read(dir.join("depth.json")).unwrap()).unwrap();
        meta["frames"].clone()
    };
    assert_eq!(listed(&out), serde_json::json!([1]));
    let before = std::fs::read(out.join("00001.tiff")).unwrap();
    let mut other = sweep;
    other[5] = "8";
    let err = run_err(&mut depth_cmd(&data, &out, &other));
    assert!(err.contains("another sweep"), "{err}");
    assert_eq!(std::fs::read(out.join("00001.tiff")).unwrap(), before);
    assert_eq!(listed(&out), serde_json::json!([1]));
    // Index maps without a description are not mixed with a run's.
    let stray = tmp("stray");
    std::fs::create_dir_all(&stray).unwrap();
    std::fs::copy(out.join("00001.tiff"), stray.join("00001.tiff")).unwrap();
    let err = run_err(&mut depth_cmd(&data, &stray, &sweep));
    assert!(err.contains("no depth.json"), "{err}");
    // An index map the description does not list is not evaluated: with
    // frame 1 unlisted there is no prediction left.
    let meta_path = out.join("depth.json");
    let meta = std::fs::read_to_string(&meta_path).unwrap();
    let mut unlisted: serde_json::Value = serde_json::from_str(&meta).unwrap();
    unlisted["frames"] = serde_json::json!([]);
    std::fs::write(&meta_path, unlisted.to_string()).unwrap();
    let err = run_err(&mut eval_cmd(&data, &out));
    assert!(err.contains("no frame has both"), "{err}");
    std::fs::write(&meta_path, meta).unwrap();

    // A sweep too large to allocate: refused up front, no folder made.
    let huge = tmp("huge");
    let err = run_err(&mut depth_cmd(
        &data,
        &huge,
        &["--ndepth", "100000000000", "--backend", "cpu"],
    ));
    assert!(err.contains("<= 1024"), "{err}");
    assert!(!huge.exists());
    // Parameters out of range: refused before any work (100 000 blur passes
    // ran for minutes).
    let err = run_err(&mut depth_cmd(
        &data,
        &huge,
        &["--prefilter", "100000", "--backend", "cpu"],
    ));
    assert!(err.contains("normalize.prefilter"), "{err}");
    assert!(!huge.exists());

    // Frame selection outside the dataset.
    let err = run_err(
        bin()
            .args(["depth", "--frames", "5..9", "--data"])
            .arg(&data)
            .arg("--out")
            .arg(&out)
            .args(sweep),
    );
    assert!(err.contains("selects none"), "{err}");

    // NaN in a predicted map.
    write_tiff_f32(&out.join("00001.tiff"), &MapF32::filled(64, 16, f32::NAN)).unwrap();
    let err = run_err(&mut eval_cmd(&data, &out));
    assert!(err.contains("NaN"), "{err}");
    // A prediction of another size than the ground truth.
    write_tiff_f32(&out.join("00001.tiff"), &MapF32::filled(32, 16, 1.0)).unwrap();
    let err = run_err(&mut eval_cmd(&data, &out));
    assert!(err.contains("32x16"), "{err}");

    // An image of the wrong size: the config does not match the images.
    let cam3 = data.join("cam3").join("00001.png");
    let kept = std::fs::read(&cam3).unwrap();
    let small = vec![0u8; 400 * 384];
    omnislam_sim::dataset::DatasetWriter::create(&data, &default_rig(), 1)
        .unwrap()
        .write_image(2, 1, &small, 400, 384)
        .unwrap();
    let err = run_err(&mut depth_cmd(&data, &out, &sweep));
    assert!(err.contains("400") && err.contains("800"), "{err}");

    // A missing camera image.
    std::fs::write(&cam3, kept).unwrap();
    std::fs::remove_file(data.join("cam4").join("00001.png")).unwrap();
    let err = run_err(&mut depth_cmd(&data, &out, &sweep));
    assert!(err.contains("cam4"), "{err}");
    let _ = std::fs::remove_dir_all(&data);
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn library_rejects_bad_frames() {
    let rig = test_rig(64, 60, 0.6);
    let geometry = SweepGeometry::new(32, 8, 8, 0.5);
    let cpu = CpuSweep::new(&rig, geometry, SweepParams::default()).unwrap();
    let img = |w: usize, h: usize| GreyImage {
        width: w,
        height: h,
        data: vec![100; w * h],
    };
    // Wrong count.
    let three = vec![img(64, 60), img(64, 60), img(64, 60)];
    assert!(matches!(
        frame_of(&three),
        Err(DepthError::ImageCount { got: 3, want: 4 })
    ));
    // Wrong size.
    let images = vec![img(64, 60), img(64, 60), img(64, 61), img(64, 60)];
    let err = cpu.estimate(&frame_of(&images).unwrap()).unwrap_err();
    assert!(
        matches!(err, DepthError::ImageSize { camera: 2, .. }),
        "{err}"
    );
    // Bad parameters.
    let mut p = SweepParams::default();
    p.sgm.p1 = f32::NAN;
    assert!(CpuSweep::new(&rig, geometry, p).is_err());
    p = SweepParams::default();
    p.cost.truncation = -1.0;
    assert!(CpuSweep::new(&rig, geometry, p).is_err());
    // A constant frame still gives finite maps within the index range.
    let flat = vec![img(64, 60), img(64, 60), img(64, 60), img(64, 60)];
    let (map, _) = cpu.estimate(&frame_of(&flat).unwrap()).unwrap();
    assert!(map.index.iter().all(|v| (0.0..=7.0).contains(v)));
    assert!(map.confidence.iter().all(|c| (0.0..=1.0).contains(c)));
}
