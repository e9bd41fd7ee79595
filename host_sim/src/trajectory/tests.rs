//! The evaluation on trajectories whose errors are known by construction.

use super::*;
use crate::io::TumPose;
use omnislam_core::math::{Se3, So3, Vector3, Vector6};
use std::f64::consts::PI;

/// A pose at `p` heading `yaw` (radians about world z).
fn pose(t: f64, p: Vector3<f64>, yaw: f64) -> TumPose {
    TumPose {
        t,
        T_world_rig: Se3::new(So3::exp(&Vector3::new(0.0, 0.0, yaw)), p),
    }
}

/// A regular `n`-gon with 1 m edges in the plane z = 0, poses heading
/// along it, 10 Hz. Its path is exactly `n − 1` m, and for even `n ≥ 4`
/// `Σ (−1)^k p_k = 0` (a sum of the `n`-th roots of unity turned by
/// `(−1)^k = e^{iπk}`).
fn polygon(n: usize) -> Vec<TumPose> {
    let radius = 0.5 / (PI / n as f64).sin();
    (0..n)
        .map(|k| {
            let a = 2.0 * PI * k as f64 / n as f64;
            let p = Vector3::new(radius * a.cos(), radius * a.sin(), 0.0);
            pose(0.1 * k as f64, p, a + PI / 2.0)
        })
        .collect()
}

/// A 12 m × 8 m rectangle walked in 1 m steps from the origin, 40 poses
/// (integer coordinates, so every accumulated distance is exact: the
/// path from pose `i` to `j` is `j − i` m), heading along the walk, 10 Hz.
/// The last pose is (0, 1), one step short of closing the loop.
fn rectangle() -> Vec<TumPose> {
    let mut out = Vec::new();
    let (mut p, mut k) = (Vector3::zeros(), 0usize);
    for (dir, steps) in [
        ((1.0, 0.0), 12),
        ((0.0, 1.0), 8),
        ((-1.0, 0.0), 12),
        ((0.0, -1.0), 8),
    ] {
        let yaw = f64::atan2(dir.1, dir.0);
        for _ in 0..steps {
            out.push(pose(0.1 * k as f64, p, yaw));
            p += Vector3::new(dir.0, dir.1, 0.0);
            k += 1;
        }
    }
    out
}

/// `n` poses along x in 1 m steps, 10 Hz.
fn line(n: usize) -> Vec<TumPose> {
    (0..n)
        .map(|k| pose(0.1 * k as f64, Vector3::new(k as f64, 0.0, 0.0), 0.0))
        .collect()
}

fn rigid() -> Se3 {
    Se3::exp(&Vector6::new(4.0, -3.0, 1.5, 0.4, -0.3, 2.2))
}

fn eval(est: &[TumPose], gt: &[TumPose]) -> TrajReport {
    evaluate(est, gt, &EvalOptions::default()).unwrap()
}

fn near(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol
}

#[test]
fn a_rigidly_moved_estimate_has_no_error_after_alignment() {
    for gt in [polygon(40), rectangle()] {
        let T = rigid();
        let est: Vec<_> = gt
            .iter()
            .map(|p| TumPose {
                T_world_rig: T * p.T_world_rig,
                ..*p
            })
            .collect();
        let r = eval(&est, &gt);
        assert_eq!(r.association.poses_matched, gt.len());
        assert_eq!(
            (r.association.est_unmatched, r.association.gt_unmatched),
            (0, 0)
        );
        assert!(
            near(r.gt_path_length_m, 39.0, 1e-9),
            "{}",
            r.gt_path_length_m
        );
        assert_eq!(r.alignment.degeneracy, Degeneracy::None);
        assert!(r.ate.translation_m.max < 1e-9, "{:?}", r.ate);
        assert!(r.ate.rmse_percent_of_path.unwrap() < 1e-9);
        // The alignment is T⁻¹.
        let angle = T.rotation.angle().to_degrees();
        assert!(near(r.alignment.rotation_deg, angle, 1e-9));
        // 30 segments of 10 m (29 where rounding puts the polygon's 10 m
        // a hair short).
        assert!(r.rpe.count >= 29, "{}", r.rpe.count);
        assert!(r.rpe.translation_percent.unwrap().max < 1e-9);
        assert!(r.rpe.rotation_deg_per_m.unwrap().max < 1e-9);
        let s = r.start_to_end;
        assert!(s.aligned_m < 1e-9 && s.origin_aligned_m < 1e-9, "{s:?}");
        assert!(s.origin_aligned_rotation_deg < 1e-9);
        // In the files' own frames the ends are far apart.
        assert!(s.raw_m > 1.0);
    }
}

#[test]
fn alternate_poses_shifted_by_d_off_the_plane_give_ate_d() {
    // est_k = gt_k + (−1)^k d ẑ. The shifts sum to zero, and so does their
    // covariance with the in-plane positions (Σ (−1)^k p_k = 0), so the
    // cross-covariance of the estimate and the GT is the GT's own scatter:
    // the optimal alignment is the identity and every error is exactly d.
    let d = 0.37;
    let gt = polygon(40);
    let est: Vec<_> = gt
        .iter()
        .enumerate()
        .map(|(k, p)| {
            let sign = if k % 2 == 0 { 1.0 } else { -1.0 };
            TumPose {
                T_world_rig: Se3::new(
                    p.T_world_rig.rotation,
                    p.T_world_rig.translation + Vector3::new(0.0, 0.0, sign * d),
                ),
                ..*p
            }
        })
        .collect();
    let r = eval(&est, &gt);
    let a = r.ate.translation_m;
    for v in [a.rmse, a.mean, a.median, a.min, a.max] {
        assert!(near(v, d, 1e-9), "{a:?}");
    }
    assert!(a.std < 1e-9);
    assert!(near(
        r.ate.rmse_percent_of_path.unwrap(),
        100.0 * d / 39.0,
        1e-9
    ));
    assert!(r.alignment.rotation_deg < 1e-9);
    // Pose 0 is up by d, pose 39 down by d: the ends are 2d off.
    assert!(near(r.start_to_end.aligned_m, 2.0 * d, 1e-9));
}

#[test]
fn a_yaw_drift_per_metre_is_the_rpe_rotation() {
    // est_i = Rz(k · s_i) · gt_i, s_i = i the path length to pose i: over
    // any 10 m segment E = Q_j⁻¹ Rz(10 k) Q_j, a rotation by 10 k.
    let k = 0.002; // rad/m
    let gt = rectangle();
    let est: Vec<_> = gt
        .iter()
        .enumerate()
        .map(|(i, p)| TumPose {
            T_world_rig: Se3::new(
                So3::exp(&Vector3::new(0.0, 0.0, k * i as f64)),
                Vector3::zeros(),
            ) * p.T_world_rig,
            ..*p
        })
        .collect();
    let r = eval(&est, &gt);
    assert_eq!(r.rpe.count, 30);
    let rot = r.rpe.rotation_deg_per_m.unwrap();
    for v in [rot.rmse, rot.mean, rot.median, rot.min, rot.max] {
        assert!(near(v, k.to_degrees(), 1e-12), "{rot:?}");
    }
    // The chained (evo default) pairs: 0–10, 10–20, 20–30.
    let chained = evaluate(
        &est,
        &gt,
        &EvalOptions {
            rpe_pairs: RpePairs::Chained,
            ..EvalOptions::default()
        },
    )
    .unwrap();
    assert_eq!(chained.rpe.count, 3);
    assert!(near(
        chained.rpe.rotation_deg_per_m.unwrap().max,
        k.to_degrees(),
        1e-12
    ));
    // From the first pose (which the drift leaves in place), the end
    // (0, 1) has turned by 39 k about the origin: a chord of 2 sin(39k/2).
    let s = r.start_to_end;
    let chord = 2.0 * (39.0 * k / 2.0).sin();
    assert!(near(s.origin_aligned_m, chord, 1e-12), "{s:?}");
    assert!(near(
        s.origin_aligned_percent.unwrap(),
        100.0 * chord / 39.0,
        1e-10
    ));
    assert!(near(
        s.origin_aligned_rotation_deg,
        (39.0 * k).to_degrees(),
        1e-10
    ));
    assert!(near(s.raw_m, chord, 1e-12));
}

/// `gt` with every position scaled by `1 + s` about the origin.
fn scaled(gt: &[TumPose], s: f64) -> Vec<TumPose> {
    gt.iter()
        .map(|p| TumPose {
            T_world_rig: Se3::new(
                p.T_world_rig.rotation,
                p.T_world_rig.translation * (1.0 + s),
            ),
            ..*p
        })
        .collect()
}

#[test]
fn a_scale_error_of_s_percent_is_the_rpe_translation() {
    let s = 0.02;
    // On a straight line every 10 m segment is 10 m long and comes out
    // 10 (1 + s) m: an RPE of exactly 100 s %.
    let gt = line(30);
    let r = eval(&scaled(&gt, s), &gt);
    assert_eq!(r.rpe.count, 20);
    let t = r.rpe.translation_percent.unwrap();
    for v in [t.rmse, t.mean, t.min, t.max] {
        assert!(near(v, 100.0 * s, 1e-9), "{t:?}");
    }
    assert!(r.rpe.rotation_deg_per_m.unwrap().max < 1e-12);
    // The line is collinear: SE(3) puts the centroids together without a
    // turn, leaving errors s |i − 14.5|, RMSE s · sqrt((30² − 1)/12).
    assert_eq!(r.alignment.degeneracy, Degeneracy::Collinear);
    assert!(r.alignment.rotation_deg < 1e-9);
    let a = r.ate.translation_m;
    assert!(near(a.rmse, s * (899.0f64 / 12.0).sqrt(), 1e-9), "{a:?}");
    assert!(near(a.max, s * 14.5, 1e-9));
    assert!(near(a.mean, s * 7.5, 1e-9));
    // Sim(3) takes the scale out.
    let sim = evaluate(
        &scaled(&gt, s),
        &gt,
        &EvalOptions {
            with_scale: true,
            ..EvalOptions::default()
        },
    )
    .unwrap();
    assert_eq!(sim.alignment.kind, "sim3");
    assert!(near(sim.alignment.scale, 1.0 / (1.0 + s), 1e-12));
    assert!(sim.ate.translation_m.max < 1e-9);
    assert!(sim.rpe.translation_percent.unwrap().max < 1e-9);
    // Around the rectangle the segments along one side give 100 s %
    // exactly, those round a corner less (their chord is shorter).
    let gt = rectangle();
    let t = eval(&scaled(&gt, s), &gt).rpe.translation_percent.unwrap();
    assert!(near(t.max, 100.0 * s, 1e-9), "{t:?}");
    assert!(t.min < t.max && t.min > 0.0);
}

#[test]
fn association_with_an_offset_and_missing_poses() {
    // The estimate's clock is 100 s ahead and 4 ms late; poses 5 and 17
    // are missing from it; it has two poses after the GT ends.
    let gt = rectangle();
    let T = rigid();
    let mut est: Vec<_> = gt
        .iter()
        .enumerate()
        .filter(|(i, _)| *i != 5 && *i != 17)
        .map(|(_, p)| TumPose {
            t: p.t + 100.004,
            T_world_rig: T * p.T_world_rig,
        })
        .collect();
    for t in [104.5, 104.6] {
        est.push(TumPose { t, T_world_rig: T });
    }
    let opts = EvalOptions {
        t_offset: -100.0,
        ..EvalOptions::default()
    };
    let r = evaluate(&est, &gt, &opts).unwrap();
    assert_eq!(r.association.poses_matched, 38);
    assert_eq!(r.association.est_unmatched, 2);
    assert_eq!(r.association.gt_unmatched, 2);
    assert!(near(r.association.max_matched_dt_s, 0.004, 1e-9));
    // Both missing poses are mid-side: the matched path is still 39 m.
    assert!(near(r.gt_path_length_m, 39.0, 1e-9));
    assert!(r.ate.translation_m.max < 1e-9);
    // Without the offset: no common timestamps.
    let e = evaluate(&est, &gt, &EvalOptions::default()).unwrap_err();
    assert!(
        matches!(e, TrajectoryError::NoCommonTimestamps { .. }),
        "{e}"
    );
    assert!(e.to_string().starts_with("no common timestamps"), "{e}");
    // With a max_dt below the 4 ms lag: none either.
    let tight = EvalOptions {
        max_dt: 0.003,
        ..opts
    };
    assert!(matches!(
        evaluate(&est, &gt, &tight),
        Err(TrajectoryError::NoCommonTimestamps { .. })
    ));
}

#[test]
fn bad_input_is_a_typed_error() {
    let gt = rectangle();
    let opts = EvalOptions::default();
    assert_eq!(
        evaluate(&[], &gt, &opts),
        Err(TrajectoryError::Empty {
            trajectory: "estimate"
        })
    );
    let mut nan = gt.clone();
    nan[3].T_world_rig.translation.y = f64::NAN;
    assert_eq!(
        evaluate(&gt, &nan, &opts),
        Err(TrajectoryError::NonFinite {
            trajectory: "ground truth",
            index: 3
        })
    );
    let mut unordered = gt.clone();
    unordered[7].t = unordered[6].t;
    assert!(matches!(
        evaluate(&unordered, &gt, &opts),
        Err(TrajectoryError::NotIncreasing {
            trajectory: "estimate",
            index: 7,
            ..
        })
    ));
    assert_eq!(
        evaluate(&gt[..2], &gt, &opts),
        Err(TrajectoryError::TooFewMatches {
            matched: 2,
            needed: 3
        })
    );
    for (o, name) in [
        (
            EvalOptions {
                segment_m: 0.0,
                ..opts
            },
            "segment",
        ),
        (
            EvalOptions {
                max_dt: f64::NAN,
                ..opts
            },
            "max_dt",
        ),
        (
            EvalOptions {
                t_offset: f64::INFINITY,
                ..opts
            },
            "t_offset",
        ),
    ] {
        match evaluate(&gt, &gt, &o) {
            Err(TrajectoryError::InvalidParameter { name: n, .. }) => assert_eq!(n, name),
            other => panic!("{name}: {other:?}"),
        }
    }
    // An estimate that never moves: SE(3) is fine (identity rotation),
    // Sim(3) has no scale.
    let still: Vec<_> = gt
        .iter()
        .map(|p| TumPose {
            T_world_rig: Se3::identity(),
            ..*p
        })
        .collect();
    let r = evaluate(&still, &gt, &opts).unwrap();
    assert_eq!(r.alignment.degeneracy, Degeneracy::Static);
    let sim = EvalOptions {
        with_scale: true,
        ..opts
    };
    assert_eq!(
        evaluate(&still, &gt, &sim),
        Err(TrajectoryError::ScaleUndetermined {
            trajectory: "estimate"
        })
    );
}

#[test]
fn a_path_shorter_than_the_segment_has_no_rpe() {
    let gt = line(5);
    let r = eval(&gt, &gt);
    assert_eq!(r.rpe.count, 0);
    assert_eq!(r.rpe.translation_percent, None);
    assert_eq!(r.rpe.rotation_deg_per_m, None);
    assert!(r.ate.translation_m.max < 1e-12);
    let json = serde_json::to_value(&r).unwrap();
    assert!(json["rpe"]["translation_percent"].is_null());
}
