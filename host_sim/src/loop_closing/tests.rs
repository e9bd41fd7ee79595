//! The pose graph of the loop closer on a drifting circle, and each frame
//! set's keyframe, the odometry-agreement rule of a loop, the agreement of
//! a query's loops and the two-way check's verdict.

use super::close::frame_keyframes;
use super::*;
use nalgebra::Vector3;
use omnislam_core::math::Se3;

#[test]
fn every_frame_belongs_to_the_last_keyframe_at_or_before_it() {
    assert_eq!(frame_keyframes(7, &[0, 3, 4]), vec![0, 0, 0, 1, 2, 2, 2]);
    // Frames before the first keyframe go with it.
    assert_eq!(frame_keyframes(3, &[1, 2]), vec![0, 0, 1]);
}

/// A 40-keyframe circle of radius 10 m (true poses) and the odometry's
/// estimate of it, whose every step turns 0.01 rad too far.
fn drifting_circle() -> (Vec<Se3>, Vec<Se3>) {
    let n = 40;
    let step_angle = std::f64::consts::TAU / n as f64;
    let chord = 2.0 * 10.0 * (step_angle / 2.0).sin();
    let step = |bias: f64| {
        Se3::from_axis_angle_translation(
            &(Vector3::y() * (step_angle + bias)),
            &Vector3::new(0.0, 0.0, chord),
        )
    };
    let (mut truth, mut est) = (vec![Se3::identity()], vec![Se3::identity()]);
    for _ in 1..n {
        truth.push(truth.last().unwrap().compose(&step(0.0)));
        est.push(est.last().unwrap().compose(&step(0.01)));
    }
    (truth, est)
}

fn loop_edge(query: usize, candidate: usize, truth: &[Se3]) -> LoopEdge {
    LoopEdge {
        query,
        candidate,
        query_frame: query,
        candidate_frame: candidate,
        shift: 0,
        inliers: 100,
        inliers_per_camera: [25; 4],
        score: 0.1,
        two_way: false,
        T_cand_query: truth[candidate].inverse().compose(&truth[query]),
    }
}

fn ate(a: &[Se3], b: &[Se3]) -> f64 {
    let s: f64 = a
        .iter()
        .zip(b)
        .map(|(x, y)| (x.translation - y.translation).norm_squared())
        .sum();
    (s / a.len() as f64).sqrt()
}

#[test]
fn a_true_loop_pulls_the_drifting_circle_closed() {
    let (truth, est) = drifting_circle();
    let loops = [loop_edge(39, 0, &truth), loop_edge(38, 1, &truth)];
    // Two frames per keyframe, the second half a step on.
    let frames: Vec<Se3> = est.iter().flat_map(|&k| [k, k]).collect();
    let frame_kf: Vec<usize> = (0..frames.len()).map(|f| f / 2).collect();
    let closed =
        close_trajectory(&est, &loops, &frames, &frame_kf, &GraphParams::default()).unwrap();
    assert!(closed.converged);
    let open = ate(&est, &truth);
    let after = ate(&closed.keyframes, &truth);
    assert!(after < open / 3.0, "ATE {open} m open, {after} m closed");
    // The frames moved with their keyframes.
    for (f, &k) in frame_kf.iter().enumerate() {
        let d = closed.frames[f].translation - closed.keyframes[k].translation;
        assert!(d.norm() < 1e-9);
    }
    // The first keyframe is the gauge.
    assert!(closed.keyframes[0].translation.norm() < 1e-12);
}

/// The wiring of `omnislam run --loop-closing on`, over 16 m of street
/// (shorter than the detector's 60 m path exclusion, so nothing is
/// queried): every output is written, and with no loop the closed
/// trajectory is the odometry's.
#[test]
fn a_run_without_revisits_closes_no_loop_and_writes_its_outputs() {
    use crate::depth::{Backend, SweepSettings};
    use crate::io::read_tum;
    use crate::progress::Silent;
    use crate::run::{run_system, RunJob};
    use crate::sim::{simulate, SceneKind, SimParams};
    use std::sync::atomic::AtomicBool;

    let root = std::env::temp_dir().join(format!("omnislam-lc-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&root);
    let (data, out) = (root.join("data"), root.join("out"));
    let sim = SimParams {
        supersample: 1,
        write_ply: false,
        ..SimParams::new(SceneKind::Urban, 16)
    };
    simulate(&sim, &data, &Silent).unwrap();
    let job = RunJob {
        backend: Backend::Cpu,
        sweep: SweepSettings {
            width: 320,
            height: 80,
            ndepth: 48,
            ..SweepSettings::default()
        },
        loop_closing: true,
        ..RunJob::new(data, out.clone())
    };
    let summary = run_system(&job, &Silent, &AtomicBool::new(false)).unwrap();
    let lc = summary.loop_closing.as_ref().expect("loop closing ran");
    assert_eq!(lc.keyframes, summary.keyframes);
    assert!(lc.features_per_keyframe > 100.0, "{lc:?}");
    assert!(lc.detection.loops.is_empty(), "{:?}", lc.detection.loops);
    for f in LOOP_CLOSING_FILES {
        assert!(out.join(f).is_file(), "{f}");
    }
    let open = read_tum(&out.join("trajectory.tum")).unwrap();
    let closed = read_tum(&out.join("trajectory_closed.tum")).unwrap();
    assert_eq!(open, closed);
    let metrics: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("metrics.json")).unwrap()).unwrap();
    assert!(
        metrics["trajectory_closed"]["ate"].is_object(),
        "{metrics:#}"
    );
    let run: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("run.json")).unwrap()).unwrap();
    assert!(run["loop_closing"]["detection"]["queries"].is_number());
    let _ = std::fs::remove_dir_all(&root);
}

#[test]
fn a_loop_must_agree_with_the_odometry_within_its_drift() {
    use super::detect::agrees_with_odometry;
    use super::{DetectParams, LoopKeyframe};
    use omnislam_core::loop_closure::LoopMatch;
    let keyframe = |x: f64| LoopKeyframe {
        frame: 0,
        T_world_rig: Se3::from_axis_angle_translation(
            &Vector3::zeros(),
            &Vector3::new(x, 0.0, 0.0),
        ),
        query: Default::default(),
        candidate: Default::default(),
    };
    let loop_at = |x: f64| LoopMatch::<4> {
        shift: 0,
        T_cand_query: Se3::from_axis_angle_translation(
            &Vector3::zeros(),
            &Vector3::new(x, 0.0, 0.0),
        ),
        matches: 100,
        inliers: 100,
        inliers_per_camera: [25; 4],
        supporting_cameras: 4,
        rms_error: 0.001,
    };
    let params = DetectParams::default();
    // The odometry puts the query 40 m on along a street it drove 40 m.
    let (query, candidate) = (keyframe(40.0), keyframe(0.0));
    // A check 2 m off that (within 1 m + 5 % of 40 m) agrees …
    assert!(agrees_with_odometry(
        &loop_at(38.0),
        &query,
        &candidate,
        40.0,
        &params
    ));
    // … one that puts the query 3 m from the candidate does not.
    assert!(!agrees_with_odometry(
        &loop_at(3.0),
        &query,
        &candidate,
        40.0,
        &params
    ));
    // After a 300 m lap the odometry may be 16 m off.
    assert!(agrees_with_odometry(
        &loop_at(25.0),
        &query,
        &candidate,
        300.0,
        &params
    ));
}

#[test]
fn a_query_s_loops_must_agree_on_where_it_is() {
    // Four loops of one query within a few centimetres and one 1.4 m off
    // (a check locked onto a wrong pose): the odd one is dropped. Two that
    // disagree are both dropped (neither can be told right); one alone is
    // kept.
    let p = |x: f64, y: f64| Vector3::new(x, y, 0.0);
    let five = [
        p(10.0, 2.0),
        p(10.05, 2.02),
        p(9.97, 1.99),
        p(11.4, 2.0),
        p(10.02, 2.04),
    ];
    assert_eq!(
        detect::agreeing(&five, 0.3),
        [true, true, true, false, true]
    );
    assert_eq!(detect::agreeing(&five[2..4], 0.3), [false, false]);
    assert_eq!(detect::agreeing(&five[..2], 0.3), [true, true]);
    assert_eq!(detect::agreeing(&five[3..4], 0.3), [true]);
    assert!(detect::agreeing(&[], 0.3).is_empty());
}

/// A check's match: the query `x` m along the candidate's x axis, turned
/// `yaw` rad, held by `cameras` supporting cameras.
fn check_at(x: f64, yaw: f64, cameras: usize) -> omnislam_core::loop_closure::LoopMatch<4> {
    omnislam_core::loop_closure::LoopMatch::<4> {
        shift: 2,
        T_cand_query: Se3::from_axis_angle_translation(
            &(Vector3::y() * yaw),
            &Vector3::new(x, 0.0, 0.0),
        ),
        matches: 120,
        inliers: 100,
        inliers_per_camera: [25; 4],
        supporting_cameras: cameras,
        rms_error: 0.001,
    }
}

#[test]
fn a_loop_confirmed_both_ways_takes_the_midpoint_of_its_two_poses() {
    use super::detect::{two_way_verdict, LoopVerdict};
    let params = DetectParams::default();
    let forward = check_at(4.0, 0.10, 2);
    // The reverse check puts the candidate in the query's frame, the
    // inverse of a query 4.06 m on and turned 0.12 rad.
    let reverse_as_cand_query = check_at(4.06, 0.12, 4).T_cand_query;
    let reverse = omnislam_core::loop_closure::LoopMatch {
        T_cand_query: reverse_as_cand_query.inverse(),
        ..check_at(0.0, 0.0, 4)
    };
    let LoopVerdict::TwoWay(both) = two_way_verdict(&forward, Some(&reverse), &params) else {
        panic!("a reverse check 6 cm off confirms the loop");
    };
    let expected = forward
        .T_cand_query
        .interpolate(&reverse_as_cand_query, 0.5);
    assert!((both.T_cand_query.translation - expected.translation).norm() < 1e-12);
    let angle = both.T_cand_query.rotation.angle();
    assert!((angle - 0.11).abs() < 1e-9, "midpoint turn {angle} rad");
    // The rest of the match is the forward check's.
    assert_eq!(
        (both.shift, both.inliers, both.supporting_cameras),
        (2, 100, 2)
    );
}

#[test]
fn a_reverse_check_that_disagrees_or_fails_drops_a_weak_loop() {
    use super::detect::{two_way_verdict, LoopVerdict};
    let params = DetectParams::default();
    // The reverse of a query 4 m on, and forward checks against it.
    let reverse = omnislam_core::loop_closure::LoopMatch {
        T_cand_query: check_at(4.0, 0.0, 4).T_cand_query.inverse(),
        ..check_at(0.0, 0.0, 4)
    };
    // 0.5 m apart: one of the two locked onto a wrong pose.
    assert_eq!(
        two_way_verdict(&check_at(4.5, 0.0, 4), Some(&reverse), &params),
        LoopVerdict::Rejected
    );
    // No reverse: a check of three cameras stands alone, one of two not.
    let strong = check_at(4.5, 0.0, 3);
    assert_eq!(
        two_way_verdict(&strong, None, &params),
        LoopVerdict::OneWay(strong)
    );
    assert_eq!(
        two_way_verdict(&check_at(4.5, 0.0, 2), None, &params),
        LoopVerdict::Rejected
    );
}
