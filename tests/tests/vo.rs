//! The odometry end to end through its library calls: a simulated urban
//! sequence (`sim::simulate`), the odometry over it (`vo::run_vo`) with the
//! true depth and without depth, and its trajectory measured against the
//! ground truth (`trajectory::evaluate`); then the same sequence with black,
//! noise and missing frames, which must be reported states, never a panic
//! or a hole in the trajectory; and a sudden turn of the rig, which the
//! recovery by descriptor matching must ride through.
//!
//! The full figures (300 frame sets) come from `omnislam vo` and `omnislam
//! eval traj` and are in `docs/vo.md`; the bounds here are those of a short
//! sequence, with room for the machine's rounding.

use omnislam_sim::io::read_tum;
use omnislam_sim::progress::Silent;
use omnislam_sim::sim::{simulate, Jolt, SceneKind, SimParams};
use omnislam_sim::trajectory::{evaluate, EvalOptions, TrajReport};
use omnislam_sim::vo::{run_vo, DepthSource, VoJob, VoSummary};
use omnislam_tests::scratch_dir;
use std::path::Path;

/// Frame sets of the short sequence: 16 m of street at 1 m per frame set.
const FRAMES: usize = 16;

fn odometry(data: &Path, out: &Path, depth: DepthSource) -> (VoSummary, TrajReport) {
    odometry_of(&VoJob {
        depth,
        ..VoJob::new(data.to_path_buf(), out.to_path_buf())
    })
}

fn odometry_of(job: &VoJob) -> (VoSummary, TrajReport) {
    let (data, out) = (&job.data, &job.out);
    let summary = run_vo(job, &Silent).unwrap();
    let est = read_tum(&out.join("trajectory.tum")).unwrap();
    let gt = read_tum(&data.join("trajectory_gt.tum")).unwrap();
    assert_eq!(est.len(), gt.len(), "one pose per frame set");
    let report = evaluate(&est, &gt, &EvalOptions::default()).unwrap();
    (summary, report)
}

#[test]
fn urban_is_tracked_with_and_without_depth() {
    let root = scratch_dir("vo");
    let data = root.join("data");
    simulate(&SimParams::new(SceneKind::Urban, FRAMES), &data, &Silent).unwrap();

    let (with_depth, gt_depth) = odometry(&data, &root.join("gt"), DepthSource::GroundTruth);
    let (without, no_depth) = odometry(&data, &root.join("none"), DepthSource::None);
    for (name, s, r) in [
        ("gt depth", &with_depth, &gt_depth),
        ("no depth", &without, &no_depth),
    ] {
        eprintln!(
            "{name}: {} tracked, {} keyframes, ATE {:.4} m ({:.3} % of {:.1} m), end drift {:.3} m",
            s.tracked,
            s.keyframes,
            r.ate.translation_m.rmse,
            r.ate.rmse_percent_of_path.unwrap_or(f64::NAN),
            r.gt_path_length_m,
            r.start_to_end.origin_aligned_m
        );
        // The first frame set initialises; every other one is tracked.
        assert_eq!(s.tracked, FRAMES - 1, "{name}");
        assert_eq!(s.lost, 0, "{name}");
    }
    // Measured on these 16 frame sets: ATE 0.18 % of the path with the true
    // depth, 0.25 % without; end drift 0.10 and 0.13 m (docs/vo.md).
    assert!(
        gt_depth.ate.rmse_percent_of_path.unwrap() < 0.3,
        "{gt_depth:?}"
    );
    assert!(
        no_depth.ate.rmse_percent_of_path.unwrap() < 0.6,
        "{no_depth:?}"
    );
    assert!(
        gt_depth.start_to_end.origin_aligned_m < no_depth.start_to_end.origin_aligned_m,
        "the depth map makes the odometry better"
    );
}

#[test]
fn black_noise_and_missing_frames_are_states() {
    let root = scratch_dir("vo-broken");
    let data = root.join("data");
    simulate(&SimParams::new(SceneKind::Urban, 10), &data, &Silent).unwrap();
    let (w, h) = (800u32, 768u32);
    let write = |cam: u32, frame: u32, pixels: Vec<u8>| {
        let path = data.join(format!("cam{cam}/{frame:05}.png"));
        image::GrayImage::from_raw(w, h, pixels)
            .unwrap()
            .save(&path)
            .unwrap();
    };
    // Frame set 4: all four cameras black; 5: noise; 7–8: camera 2 black.
    for cam in 1..=4 {
        write(cam, 4, vec![0; (w * h) as usize]);
        let mut state = 0x9e37_79b9_u32.wrapping_mul(cam);
        let noise = (0..w * h)
            .map(|_| {
                state ^= state << 13;
                state ^= state >> 17;
                state ^= state << 5;
                (state >> 24) as u8
            })
            .collect();
        write(cam, 5, noise);
    }
    for frame in 7..=8 {
        write(2, frame, vec![0; (w * h) as usize]);
    }
    let out = root.join("vo");
    let job = VoJob {
        depth: DepthSource::GroundTruth,
        ..VoJob::new(data.clone(), out.clone())
    };
    let summary = run_vo(&job, &Silent).unwrap();
    let states: Vec<&str> = summary.per_frame.iter().map(|f| f.state).collect();
    eprintln!("states: {states:?}");
    assert_eq!(summary.frames, 10);
    assert_eq!(
        read_tum(&out.join("trajectory.tum")).unwrap().len(),
        10,
        "no hole"
    );
    assert_eq!(states[3], "lost", "a black frame set loses the track");
    assert_ne!(states[4], "tracking", "a frame set of noise is not tracked");
    assert_eq!(&states[6..], ["tracking"; 4], "three cameras carry on");
    assert_eq!(summary.per_frame[7].inliers[1], 0, "camera 2 is dark");
}

#[test]
fn a_sudden_turn_is_recovered_by_descriptor_matching() {
    // 16 m of street with the rig turned 30° about its vertical axis at
    // frame set 10: KLT, started where the constant-velocity prediction
    // puts the features, loses most of them there (and again at frame set
    // 11, where the prediction repeats the turn that does not come).
    let root = scratch_dir("vo-jolt");
    let data = root.join("data");
    let sim = SimParams {
        jolt: Some(Jolt {
            frame: 10,
            degrees: 30.0,
        }),
        supersample: 1,
        write_ply: false,
        ..SimParams::new(SceneKind::Urban, FRAMES)
    };
    simulate(&sim, &data, &Silent).unwrap();
    let job = |name: &str, recovery: bool| VoJob {
        depth: DepthSource::GroundTruth,
        recovery,
        ..VoJob::new(data.clone(), root.join(name))
    };
    let (with, with_report) = odometry_of(&job("on", true));
    let (without, without_report) = odometry_of(&job("off", false));
    for (name, s, r) in [
        ("recovery", &with, &with_report),
        ("no recovery", &without, &without_report),
    ] {
        eprintln!(
            "{name}: {} tracked, {} lost, {} recovered, ATE {:.3} m",
            s.tracked, s.lost, s.recovered, r.ate.translation_m.rmse
        );
    }
    // Measured: recovered at frame sets 11 and 12 (1-based), ATE 0.013 m;
    // without the recovery the turn is lost and the map restarted from the
    // pose before it: ATE 0.79 m.
    assert_eq!(with.tracked, FRAMES - 1);
    assert_eq!(with.lost, 0);
    assert!(with.per_frame[10].recovered, "the turn is recovered");
    assert!(with_report.ate.translation_m.rmse < 0.05, "{with_report:?}");
    assert_eq!(without.recovered, 0);
    assert!(
        without_report.ate.translation_m.rmse > 4.0 * with_report.ate.translation_m.rmse,
        "the recovery is what carries the turn: {without_report:?}"
    );
}

#[test]
fn the_tracks_are_measured_against_the_truth_and_the_warp_keeps_them_closer() {
    // `track_truth` on the short street, with the predicted warp and as
    // pure translations: every group is measured, a first KLT step is
    // sub-pixel in the median, and the warp keeps the tracks of a few
    // frame sets closer to their scene points. Without scene.json the
    // comparison is refused with a clear error.
    let root = scratch_dir("vo-truth");
    let data = root.join("data");
    let sim = SimParams {
        supersample: 1,
        write_ply: false,
        ..SimParams::new(SceneKind::Urban, FRAMES)
    };
    simulate(&sim, &data, &Silent).unwrap();
    let truth = |name: &str, klt_warp: bool| {
        let job = VoJob {
            depth: DepthSource::GroundTruth,
            klt_warp,
            track_truth: true,
            ..VoJob::new(data.clone(), root.join(name))
        };
        run_vo(&job, &Silent).unwrap().track_truth.unwrap()
    };
    let (warped, plain) = (truth("warp", true), truth("plain", false));
    let young = |t: &omnislam_sim::vo::track_truth::TrackTruthSummary| {
        let f = &t.by_age[1];
        eprintln!(
            "{}: {} comparisons, median {:.3} px",
            f.group, f.count, f.median_px
        );
        f.median_px
    };
    for t in [&warped, &plain] {
        assert!(t.tracks > 1000, "{t:?}");
        assert!(
            t.by_age[0].count > 500 && t.by_age[0].median_px < 1.0,
            "{t:?}"
        );
        assert!(t.by_age[0].median_step_px.is_none());
    }
    // Measured on these 16 frame sets (supersample 1): ages 2–3 median
    // 0.93 px warped, 1.12 px as translations.
    assert!(young(&warped) < young(&plain), "{warped:?}\n{plain:?}");

    std::fs::remove_file(data.join("scene.json")).unwrap();
    let job = VoJob {
        track_truth: true,
        ..VoJob::new(data.clone(), root.join("no-scene"))
    };
    let e = run_vo(&job, &Silent).unwrap_err().to_string();
    assert!(e.contains("scene.json"), "{e}");
}
