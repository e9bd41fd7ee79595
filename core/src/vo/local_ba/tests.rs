//! Tests of the whole local bundle adjustment on synthetic windows.

extern crate std;

use super::problem::{BaKeyframe, BaLandmark, BaObservation};
use super::residual::{huber, linearise, RigidMatrix};
use super::schur::damped;
use super::solver::{apply_step, compute_step, linearise_all, prepare, restore};
use super::test_scene::{initial_state, make_scene, pose_error, run, Scene, SceneSpec};
use super::workspace::{Workspace, LM_FREE, NOT_FREE};
use super::*;
use crate::math::{NormalEquations, Se3};
use crate::vo::tangent_basis;
use nalgebra::{Matrix2x6, Vector3};
use std::format;
use std::println;
use std::vec;
use std::vec::Vec;

fn window() -> SceneSpec {
    SceneSpec {
        keyframes: 8,
        landmarks: 300,
        track: (3, 6),
        detect: 0.9,
        noise: 0.001,
        outliers: 0.05,
        seed: 7,
    }
}

/// Worst rotation (°) and translation (m) error over the keyframes.
fn worst_pose_error(scene: &Scene, kfs: &[BaKeyframe]) -> (f64, f64) {
    kfs.iter()
        .zip(&scene.poses)
        .fold((0.0_f64, 0.0_f64), |(r, t), (k, gt)| {
            let (dr, dt) = pose_error(&k.T_world_rig, gt);
            (r.max(dr), t.max(dt))
        })
}

/// Two rounds (the second without the first's outliers) of up to 50
/// iterations from `kfs`, `lms`; returns the outlier flags and reports.
fn two_rounds(
    scene: &Scene,
    kfs: &mut [BaKeyframe],
    lms: &mut [BaLandmark],
) -> (Vec<bool>, LocalBaReport, LocalBaReport) {
    let options = LocalBaOptions {
        max_iterations: 100,
        function_tolerance: 1e-12,
        ..LocalBaOptions::default()
    };
    let mut outliers = vec![false; scene.observations.len()];
    let first = run(scene, kfs, lms, &mut outliers, &options).unwrap();
    let second = run(scene, kfs, lms, &mut outliers, &options).unwrap();
    (outliers, first, second)
}

/// The largest pose difference (radians or metres) between two estimates
/// of the window's keyframes.
fn distance(a: &[BaKeyframe], b: &[BaKeyframe]) -> f64 {
    a.iter().zip(b).fold(0.0_f64, |d, (x, y)| {
        let (dr, dt) = pose_error(&x.T_world_rig, &y.T_world_rig);
        d.max(dr.to_radians()).max(dt)
    })
}

#[test]
fn converges_from_poses_off_by_5_degrees_and_half_a_metre() {
    for seed in 0..5 {
        let spec = SceneSpec { seed, ..window() };
        let scene = make_scene(&spec);
        let (mut kfs, mut lms) = initial_state(&scene, 100 + seed, &[0], 5.0, 0.5, 0.3);
        let gauge = kfs[0];
        let (r0, t0) = worst_pose_error(&scene, &kfs);
        let (outliers, first, second) = two_rounds(&scene, &mut kfs, &mut lms);
        let (r1, t1) = worst_pose_error(&scene, &kfs);

        // The minimum reached from the truth.
        let (mut kfs_gt, mut lms_gt) = initial_state(&scene, 100 + seed, &[0], 0.0, 0.0, 0.0);
        let (outliers_gt, _, _) = two_rounds(&scene, &mut kfs_gt, &mut lms_gt);
        let to_gt_start = distance(&kfs, &kfs_gt);

        let mut lm_err: Vec<f64> = lms
            .iter()
            .zip(&scene.points)
            .map(|(l, x)| (l.position_world - x).norm())
            .collect();
        lm_err.sort_by(f64::total_cmp);
        let pairs = || outliers.iter().zip(&scene.is_outlier);
        let injected = scene.is_outlier.iter().filter(|b| **b).count();
        let missed = pairs().filter(|(a, b)| !**a && **b).count();
        let false_alarms = pairs().filter(|(a, b)| **a && !**b).count();
        // ½ χ² of the inliers at the optimum: (2·N − dof)·σ²/2.
        let dof = 6 * (kfs.len() - 1) + 3 * lms.len();
        let expected =
            (2 * second.active_observations - dof) as f64 * spec.noise * spec.noise / 2.0;
        println!(
            "seed {seed}: {} obs, {} landmarks; round 1: {} iterations, cost {:.4} -> {:.4}; \
             round 2: {} iterations, cost {:.3e} -> {:.3e} (expected {expected:.3e}); \
             worst pose error {r0:.2}° {t0:.3} m -> {r1:.4}° {t1:.4} m; landmark error median \
             {:.4} m, 95 % {:.4} m; from the truth's solution {to_gt_start:.1e} (same flags: {}); \
             outliers {injected}, missed {missed}, false alarms {false_alarms}",
            scene.observations.len(),
            lms.len(),
            first.iterations,
            first.initial_cost,
            first.final_cost,
            second.iterations,
            second.initial_cost,
            second.final_cost,
            lm_err[lm_err.len() / 2],
            lm_err[lm_err.len() * 95 / 100],
            outliers == outliers_gt,
        );
        assert_eq!(kfs[0], gauge, "the gauge keyframe moved");
        if outliers == outliers_gt {
            assert!(to_gt_start < 1e-6, "not the minimum reached from the truth");
        } else {
            assert!(
                to_gt_start < 1e-3,
                "far from the minimum reached from the truth"
            );
        }
        assert!(r1 < 0.05 && t1 < 0.01, "pose error {r1}° {t1} m");
        assert!(lm_err[lm_err.len() / 2] < 0.05);
        assert!(first.final_cost < 0.2 * first.initial_cost);
        assert!((second.final_cost / expected - 1.0).abs() < 0.2);
        assert!(
            missed * 100 <= injected,
            "{missed} of {injected} outliers missed"
        );
        assert!(
            false_alarms * 200 < scene.observations.len(),
            "{false_alarms} false alarms"
        );
    }
}

#[test]
fn fixed_keyframes_inside_the_window_stay_put_and_constrain_the_landmarks() {
    let scene = make_scene(&window());
    let (mut kfs, mut lms) = initial_state(&scene, 5, &[0, 4], 2.0, 0.2, 0.1);
    let fixed = (kfs[0], kfs[4]);
    let options = LocalBaOptions {
        max_iterations: 30,
        ..LocalBaOptions::default()
    };
    let mut outliers = vec![false; scene.observations.len()];
    let report = run(&scene, &mut kfs, &mut lms, &mut outliers, &options).unwrap();
    assert_eq!(report.free_keyframes, 6);
    assert_eq!((kfs[0], kfs[4]), fixed);
    let (r, t) = worst_pose_error(&scene, &kfs);
    assert!(r < 0.1 && t < 0.02, "{r}° {t} m");
}

/// Pose-only refinement of keyframe `k` against fixed landmarks, by the
/// core's fixed-size normal equations (same residual, same Huber weights).
fn pose_only(scene: &Scene, lms: &[BaLandmark], k: usize, start: &Se3, delta: f64) -> Se3 {
    let mut T = *start;
    for _ in 0..50 {
        let mut ne = NormalEquations::<6>::new();
        for o in scene.observations.iter().filter(|o| o.keyframe == k) {
            let rc = RigidMatrix::from_se3(&scene.T_rig_cam[o.camera]);
            let cw = RigidMatrix::from_se3(&(T * scene.T_rig_cam[o.camera]).inverse());
            let x = lms[o.landmark].position_world;
            let lin = linearise(
                &cw,
                &rc.rotation.transpose(),
                &rc,
                &x,
                &tangent_basis(&o.bearing),
                &o.bearing,
            )
            .unwrap();
            let (_, w) = huber(lin.residual.norm_squared(), delta);
            let j: Matrix2x6<f64> = lin.d_pose;
            ne.add(&j, &lin.residual, w);
        }
        let step = ne.gauss_newton_step().unwrap();
        T = T * Se3::exp(&step);
        if step.norm() < 1e-13 {
            break;
        }
    }
    T
}

#[test]
fn with_every_landmark_fixed_it_is_pose_only_bundle_adjustment() {
    let spec = SceneSpec {
        outliers: 0.02,
        ..window()
    };
    let scene = make_scene(&spec);
    // No keyframe fixed: the fixed landmarks fix the gauge.
    let (mut kfs, mut lms) = initial_state(&scene, 3, &[], 5.0, 0.5, 0.0);
    for l in lms.iter_mut() {
        l.fixed = true;
    }
    let start = kfs.clone();
    let lms_before = lms.clone();
    let options = LocalBaOptions {
        max_iterations: 50,
        function_tolerance: 1e-14,
        ..LocalBaOptions::default()
    };
    let mut outliers = vec![false; scene.observations.len()];
    let report = run(&scene, &mut kfs, &mut lms, &mut outliers, &options).unwrap();
    assert_eq!(report.free_landmarks, 0);
    assert_eq!(report.free_keyframes, kfs.len());
    assert_eq!(lms, lms_before);
    for k in 0..kfs.len() {
        // Start the reference near the result: plain Gauss–Newton from 5°
        // off may not converge, it is the comparison, not the test.
        let near = start[k].T_world_rig.interpolate(&kfs[k].T_world_rig, 0.99);
        let expect = pose_only(&scene, &lms, k, &near, options.huber_scale);
        let (dr, dt) = pose_error(&kfs[k].T_world_rig, &expect);
        assert!(dr < 1e-7 && dt < 1e-9, "keyframe {k}: {dr}° {dt} m");
        let (gr, gt) = pose_error(&kfs[k].T_world_rig, &scene.poses[k]);
        assert!(
            gr < 0.05 && gt < 0.01,
            "keyframe {k}: {gr}° {gt} m from the truth"
        );
    }
}

#[test]
fn the_schur_step_equals_the_dense_full_solve() {
    const M: usize = 12;
    const P: usize = 12 + 3 * M;
    let spec = SceneSpec {
        keyframes: 3,
        landmarks: M,
        track: (2, 3),
        detect: 1.0,
        noise: 0.002,
        outliers: 0.1,
        seed: 11,
    };
    let scene = make_scene(&spec);
    let (mut kfs, mut lms) = initial_state(&scene, 1, &[0], 3.0, 0.2, 0.2);
    let options = LocalBaOptions {
        min_parallax: 0.0,
        min_keyframe_observations: 3,
        ..LocalBaOptions::default()
    };
    let n_obs = scene.observations.len();
    let mut outliers = vec![false; n_obs];
    let need = scratch_len(3, 4, M, n_obs);
    let mut reals = vec![0.0; need.reals];
    let mut indices = vec![0usize; need.indices];
    let problem = LocalBaProblem {
        T_rig_cam: &scene.T_rig_cam,
        keyframes: &mut kfs,
        landmarks: &mut lms,
        observations: &scene.observations,
        outliers: &mut outliers,
    };
    let mut ws = Workspace::new(&mut reals, &mut indices, 3, 4, M, n_obs).unwrap();
    let setup = prepare(&problem, &options, &mut ws).unwrap();
    assert_eq!((setup.free_keyframes, setup.free_landmarks), (2, M));
    // Some landmarks are seen by two cameras of one free keyframe: their W
    // blocks are summed, which this comparison covers too.
    let merged = (0..setup.active)
        .filter(|&p| {
            let k = scene.observations[ws.order[p]].keyframe;
            ws.obs_free[p] == NOT_FREE && ws.kf_free[k] != NOT_FREE
        })
        .count();
    assert!(merged > 0);
    linearise_all(&problem, &options, &mut ws);
    let lambda = 1e-3;
    assert!(compute_step(&mut ws, 2, lambda));

    // The full normal equations, built observation by observation.
    let mut h = nalgebra::SMatrix::<f64, P, P>::zeros();
    let mut g = nalgebra::SVector::<f64, P>::zeros();
    let mut beyond_huber = 0;
    for o in &scene.observations {
        let kf = &problem.keyframes[o.keyframe];
        let rc = RigidMatrix::from_se3(&scene.T_rig_cam[o.camera]);
        let cw = RigidMatrix::from_se3(&(kf.T_world_rig * scene.T_rig_cam[o.camera]).inverse());
        let x = problem.landmarks[o.landmark].position_world;
        let lin = linearise(
            &cw,
            &rc.rotation.transpose(),
            &rc,
            &x,
            &tangent_basis(&o.bearing),
            &o.bearing,
        )
        .unwrap();
        let (_, w) = huber(lin.residual.norm_squared(), options.huber_scale);
        beyond_huber += usize::from(w < 1.0);
        let mut j = nalgebra::SMatrix::<f64, 2, P>::zeros();
        if o.keyframe > 0 {
            let c = 6 * (o.keyframe - 1);
            j.fixed_view_mut::<2, 6>(0, c).copy_from(&lin.d_pose);
        }
        j.fixed_view_mut::<2, 3>(0, 12 + 3 * o.landmark)
            .copy_from(&lin.d_landmark);
        h += j.transpose() * j * w;
        g += j.transpose() * lin.residual * w;
    }
    assert!(beyond_huber > 0, "the kernel is not exercised");
    for i in 0..P {
        h[(i, i)] = damped(h[(i, i)], lambda);
    }
    let full = h.lu().solve(&(-g)).unwrap();
    let mut worst = 0.0_f64;
    for k in 1..3 {
        for r in 0..6 {
            worst = worst.max((ws.kf_step[6 * k + r] - full[6 * (k - 1) + r]).abs());
        }
    }
    assert!(
        ws.kf_step[..6].iter().all(|v| *v == 0.0),
        "the fixed keyframe has a step"
    );
    for j in 0..M {
        assert_eq!(ws.lm_state[j], LM_FREE);
        for r in 0..3 {
            worst = worst.max((ws.lm_step[3 * j + r] - full[12 + 3 * j + r]).abs());
        }
    }
    let scale = full.amax();
    println!("Schur vs dense: worst difference {worst:.2e} (step max {scale:.2e})");
    assert!(worst < 1e-9 * scale.max(1.0));
    assert!(ws.kf_free[0] == NOT_FREE);
}

#[test]
fn landmarks_without_parallax_or_observations_are_left_fixed() {
    let scene = make_scene(&window());
    let (mut kfs, mut lms) = initial_state(&scene, 2, &[0], 1.0, 0.05, 0.05);
    let mut observations = scene.observations.clone();
    // One seen once; one seen twice from the same camera of one keyframe
    // (no parallax); one never seen.
    let extra = |j: usize, k: usize, c: usize, x: &Vector3<f64>| {
        let p = (scene.poses[k] * scene.T_rig_cam[c])
            .inverse()
            .transform_point(x);
        BaObservation {
            keyframe: k,
            camera: c,
            landmark: j,
            bearing: p.normalize(),
        }
    };
    let base = lms.len();
    let points = [
        Vector3::new(0.0, 0.0, 12.0),
        Vector3::new(0.5, 0.0, 15.0),
        Vector3::new(3.0, 1.0, 8.0),
    ];
    for x in &points {
        lms.push(BaLandmark {
            position_world: x + Vector3::new(0.2, -0.1, 0.3),
            fixed: false,
        });
    }
    observations.push(extra(base, 2, 0, &points[0]));
    observations.push(extra(base + 1, 1, 0, &points[1]));
    observations.push(extra(base + 1, 1, 0, &points[1]));
    let before: Vec<BaLandmark> = lms[base..].to_vec();
    let scene = Scene {
        observations,
        is_outlier: vec![false; 0],
        ..scene
    };
    let mut outliers = vec![false; scene.observations.len()];
    let report = run(
        &scene,
        &mut kfs,
        &mut lms,
        &mut outliers,
        &LocalBaOptions::default(),
    )
    .unwrap();
    assert_eq!(&lms[base..], &before[..]);
    assert_eq!(report.landmarks_left_fixed, 3);
    assert_eq!(report.free_landmarks, base);
    assert!(report.final_cost < report.initial_cost);
}

#[test]
fn nothing_free_only_evaluates_and_flags() {
    let scene = make_scene(&window());
    let (mut kfs, mut lms) = initial_state(&scene, 2, &[0, 1, 2, 3, 4, 5, 6, 7], 0.0, 0.0, 0.0);
    for l in lms.iter_mut() {
        l.fixed = true;
    }
    let (kb, lb) = (kfs.clone(), lms.clone());
    let mut outliers = vec![false; scene.observations.len()];
    let report = run(
        &scene,
        &mut kfs,
        &mut lms,
        &mut outliers,
        &LocalBaOptions::default(),
    )
    .unwrap();
    assert_eq!(report.termination, Termination::NothingToOptimise);
    assert_eq!(report.iterations, 0);
    assert_eq!(report.initial_cost, report.final_cost);
    assert_eq!((kfs, lms), (kb, lb));
    assert_eq!(outliers, scene.is_outlier);
}

#[test]
fn bad_input_is_a_typed_error_and_changes_nothing() {
    let scene = make_scene(&SceneSpec {
        keyframes: 3,
        landmarks: 20,
        ..window()
    });
    let (kfs0, lms0) = initial_state(&scene, 2, &[0], 1.0, 0.1, 0.1);
    let opts = LocalBaOptions::default();
    let n = scene.observations.len();
    let check = |scene: &Scene,
                 kfs: &[BaKeyframe],
                 lms: &[BaLandmark],
                 flags: usize,
                 opts: &LocalBaOptions| {
        let (mut k, mut l) = (kfs.to_vec(), lms.to_vec());
        let mut outliers = vec![false; flags];
        let r = run(scene, &mut k, &mut l, &mut outliers, opts);
        // Compared as text: a NaN put in on purpose must come back as it went.
        assert_eq!(format!("{k:?}{l:?}"), format!("{kfs:?}{lms:?}"));
        assert!(outliers.iter().all(|o| !o));
        r.err()
    };
    let with_obs = |f: &dyn Fn(&mut BaObservation)| {
        let mut obs = scene.observations.clone();
        f(&mut obs[5]);
        Scene {
            T_rig_cam: scene.T_rig_cam.clone(),
            poses: scene.poses.clone(),
            points: scene.points.clone(),
            observations: obs,
            is_outlier: vec![],
        }
    };
    assert_eq!(
        check(&with_obs(&|o| o.keyframe = 3), &kfs0, &lms0, n, &opts),
        Some(LocalBaError::KeyframeIndex { observation: 5 })
    );
    assert_eq!(
        check(&with_obs(&|o| o.camera = 4), &kfs0, &lms0, n, &opts),
        Some(LocalBaError::CameraIndex { observation: 5 })
    );
    assert_eq!(
        check(&with_obs(&|o| o.landmark = 20), &kfs0, &lms0, n, &opts),
        Some(LocalBaError::LandmarkIndex { observation: 5 })
    );
    assert_eq!(
        check(&with_obs(&|o| o.bearing *= 1.1), &kfs0, &lms0, n, &opts),
        Some(LocalBaError::BadBearing { observation: 5 })
    );
    assert_eq!(
        check(
            &with_obs(&|o| o.bearing.x = f64::NAN),
            &kfs0,
            &lms0,
            n,
            &opts
        ),
        Some(LocalBaError::BadBearing { observation: 5 })
    );
    let mut kfs = kfs0.clone();
    kfs[1].T_world_rig.translation.y = f64::INFINITY;
    assert_eq!(
        check(&scene, &kfs, &lms0, n, &opts),
        Some(LocalBaError::NonFiniteKeyframe { keyframe: 1 })
    );
    let mut lms = lms0.clone();
    lms[7].position_world.z = f64::NAN;
    assert_eq!(
        check(&scene, &kfs0, &lms, n, &opts),
        Some(LocalBaError::NonFiniteLandmark { landmark: 7 })
    );
    let mut bad_rig = with_obs(&|_| {});
    bad_rig.T_rig_cam[2].translation.x = f64::NAN;
    assert_eq!(
        check(&bad_rig, &kfs0, &lms0, n, &opts),
        Some(LocalBaError::NonFiniteExtrinsics { camera: 2 })
    );
    assert_eq!(
        check(&scene, &kfs0, &lms0, n - 1, &opts),
        Some(LocalBaError::OutlierFlagsLength {
            expected: n,
            got: n - 1
        })
    );
    let mut free = kfs0.clone();
    free[0].fixed = false;
    assert_eq!(
        check(&scene, &free, &lms0, n, &opts),
        Some(LocalBaError::NoGaugeFix)
    );
    let strict = LocalBaOptions {
        min_keyframe_observations: 10_000,
        ..opts
    };
    assert!(matches!(
        check(&scene, &kfs0, &lms0, n, &strict),
        Some(LocalBaError::TooFewObservations { keyframe: 1, .. })
    ));
    for bad in [
        LocalBaOptions {
            huber_scale: 0.0,
            ..opts
        },
        LocalBaOptions {
            outlier_angle: f64::NAN,
            ..opts
        },
        LocalBaOptions {
            initial_lambda: -1.0,
            ..opts
        },
        LocalBaOptions {
            min_parallax: f64::INFINITY,
            ..opts
        },
    ] {
        assert_eq!(
            check(&scene, &kfs0, &lms0, n, &bad),
            Some(LocalBaError::BadOptions)
        );
    }
    // Short scratch.
    let need = scratch_len(3, 4, 20, n);
    let (mut k, mut l) = (kfs0.clone(), lms0.clone());
    let mut outliers = vec![false; n];
    let mut problem = LocalBaProblem {
        T_rig_cam: &scene.T_rig_cam,
        keyframes: &mut k,
        landmarks: &mut l,
        observations: &scene.observations,
        outliers: &mut outliers,
    };
    let mut reals = vec![0.0; need.reals - 1];
    let mut indices = vec![0usize; need.indices];
    assert_eq!(
        local_bundle_adjustment(&mut problem, &opts, &mut reals, &mut indices),
        Err(LocalBaError::RealScratchTooShort {
            needed: need.reals,
            got: need.reals - 1
        })
    );
    let mut reals = vec![0.0; need.reals];
    assert_eq!(
        local_bundle_adjustment(&mut problem, &opts, &mut reals, &mut indices[1..]),
        Err(LocalBaError::IndexScratchTooShort {
            needed: need.indices,
            got: need.indices - 1
        })
    );
}

/// Time of one adjustment of the odometry's size: 10 keyframes, ~1500
/// landmarks, ~6000 observations, 10 iterations from a start as pose-only
/// BA leaves it. Prints; asserts nothing about time.
/// `cargo test --release -p omnislam-core --lib local_ba::tests::timing -- --ignored --nocapture`
#[test]
#[ignore]
fn timing_of_a_window_of_the_odometry_size() {
    let scene = make_scene(&SceneSpec {
        keyframes: 10,
        landmarks: 1500,
        track: (2, 4),
        detect: 0.7,
        noise: 0.001,
        outliers: 0.05,
        seed: 3,
    });
    let options = LocalBaOptions::default();
    let need = scratch_len(10, 4, 1500, scene.observations.len());
    let mut best = f64::INFINITY;
    let mut best_cpu = f64::INFINITY;
    let mut last = None;
    for round in 0..20 {
        let (mut kfs, mut lms) = initial_state(&scene, round, &[0, 1], 0.5, 0.05, 0.05);
        let mut outliers = vec![false; scene.observations.len()];
        let mut reals = vec![0.0; need.reals];
        let mut indices = vec![0usize; need.indices];
        let mut problem = LocalBaProblem {
            T_rig_cam: &scene.T_rig_cam,
            keyframes: &mut kfs,
            landmarks: &mut lms,
            observations: &scene.observations,
            outliers: &mut outliers,
        };
        let (t, cpu) = (std::time::Instant::now(), thread_cpu_ns());
        let report =
            local_bundle_adjustment(&mut problem, &options, &mut reals, &mut indices).unwrap();
        best = best.min(t.elapsed().as_secs_f64());
        best_cpu = best_cpu.min((thread_cpu_ns() - cpu) as f64 * 1e-9);
        last = Some((report, worst_pose_error(&scene, &kfs)));
    }
    println!(
        "{} observations, {} landmarks, scratch {} reals + {} indices: best of 20 {:.2} ms \
         wall, {:.2} ms on the CPU\n{:?}",
        scene.observations.len(),
        scene.points.len(),
        need.reals,
        need.indices,
        best * 1e3,
        best_cpu * 1e3,
        last
    );
    // The same start, run to convergence, for reference.
    let (mut kfs, mut lms) = initial_state(&scene, 19, &[0, 1], 0.5, 0.05, 0.05);
    let mut outliers = vec![false; scene.observations.len()];
    let long = LocalBaOptions {
        max_iterations: 100,
        ..options
    };
    let report = run(&scene, &mut kfs, &mut lms, &mut outliers, &long).unwrap();
    println!(
        "to convergence: {report:?} {:?}",
        worst_pose_error(&scene, &kfs)
    );
}

/// CPU time of this thread (ns), from Linux's `/proc/thread-self/schedstat`:
/// the machine is shared, so wall time overstates the cost.
fn thread_cpu_ns() -> u64 {
    std::fs::read_to_string("/proc/thread-self/schedstat")
        .ok()
        .and_then(|s| s.split_whitespace().next().and_then(|v| v.parse().ok()))
        .unwrap_or(0)
}

#[test]
fn converges_from_20_degrees_and_2_metres_too() {
    let scene = make_scene(&window());
    let (mut kfs, mut lms) = initial_state(&scene, 4, &[0], 20.0, 2.0, 0.3);
    let (outliers, first, second) = two_rounds(&scene, &mut kfs, &mut lms);
    let (r, t) = worst_pose_error(&scene, &kfs);
    println!(
        "from 20° 2 m: {} + {} iterations, worst pose error {r:.4}° {t:.4} m",
        first.iterations, second.iterations
    );
    assert!(r < 0.05 && t < 0.01, "{r}° {t} m");
    let pairs = || outliers.iter().zip(&scene.is_outlier);
    let missed = pairs().filter(|(a, b)| !**a && **b).count();
    let false_alarms = pairs().filter(|(a, b)| **a && !**b).count();
    assert_eq!(missed, 0);
    assert!(
        false_alarms * 200 < outliers.len(),
        "{false_alarms} false alarms"
    );
}

#[test]
fn a_rejected_step_restores_the_state_exactly() {
    let scene = make_scene(&window());
    let (mut kfs, mut lms) = initial_state(&scene, 4, &[0], 5.0, 0.5, 0.3);
    let (kb, lb) = (kfs.clone(), lms.clone());
    let options = LocalBaOptions::default();
    let n = scene.observations.len();
    let mut outliers = vec![false; n];
    let need = scratch_len(kfs.len(), 4, lms.len(), n);
    let mut reals = vec![0.0; need.reals];
    let mut indices = vec![0usize; need.indices];
    let mut problem = LocalBaProblem {
        T_rig_cam: &scene.T_rig_cam,
        keyframes: &mut kfs,
        landmarks: &mut lms,
        observations: &scene.observations,
        outliers: &mut outliers,
    };
    let mut ws = Workspace::new(&mut reals, &mut indices, kb.len(), 4, lb.len(), n).unwrap();
    let setup = prepare(&problem, &options, &mut ws).unwrap();
    linearise_all(&problem, &options, &mut ws);
    assert!(compute_step(&mut ws, setup.free_keyframes, 1e-3));
    apply_step(&mut problem, &mut ws);
    assert_ne!(problem.keyframes[3], kb[3]);
    assert_ne!(problem.landmarks[3], lb[3]);
    assert_eq!(problem.keyframes[0], kb[0]);
    restore(&mut problem, &ws);
    assert_eq!(
        (&problem.keyframes[..], &problem.landmarks[..]),
        (&kb[..], &lb[..])
    );
}
