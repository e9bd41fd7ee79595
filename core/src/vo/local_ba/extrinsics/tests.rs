//! Tests of the joint extrinsics refinement.

extern crate std;
use super::*;
use crate::math::{Rng, So3};
use nalgebra::Vector2;
use std::vec::Vec;

/// Scratch of [`refine_extrinsics`] for four cameras.
fn scratch(
    keyframes: &[BaKeyframe],
    landmarks: &[BaLandmark],
    observations: &[BaObservation],
) -> (Vec<f64>, Vec<usize>) {
    let need = extrinsics_scratch_len(4, keyframes.len(), landmarks.len(), observations.len());
    (std::vec![0.0; need.reals], std::vec![0; need.indices])
}

/// A rig of four cameras facing the diagonals, 0.3 m out, on a straight
/// and turning path of `n` keyframes among `m` random landmarks 3–15 m
/// away; bearings exact for `truth`. The first keyframe is fixed, as the
/// odometry's window has it.
struct Scene {
    truth: [Se3; 4],
    keyframes: Vec<BaKeyframe>,
    landmarks: Vec<BaLandmark>,
    observations: Vec<BaObservation>,
}

fn scene(n: usize, m: usize, seed: u64) -> Scene {
    let truth: [Se3; 4] = core::array::from_fn(|c| {
        let yaw = (45.0 + 90.0 * c as f64).to_radians();
        let r = So3::exp(&(Vector3::y() * yaw));
        Se3::new(r, r.act(&Vector3::new(0.0, 0.0, 0.3)))
    });
    let mut rng = Rng::new(seed);
    let keyframes: Vec<BaKeyframe> = (0..n)
        .map(|k| {
            let s = k as f64;
            let yaw = 0.15 * s;
            BaKeyframe {
                T_world_rig: Se3::new(
                    So3::exp(&(Vector3::y() * yaw)),
                    Vector3::new(0.4 * s, 0.02 * s, 1.0 * s),
                ),
                fixed: k == 0,
            }
        })
        .collect();
    let landmarks: Vec<BaLandmark> = (0..m)
        .map(|_| {
            let dir = Vector3::new(
                rng.uniform(-1.0, 1.0),
                rng.uniform(-0.4, 0.4),
                rng.uniform(-1.0, 1.0),
            )
            .normalize();
            let centre = Vector3::new(0.2 * n as f64, 0.0, 0.5 * n as f64);
            BaLandmark {
                position_world: centre + dir * rng.uniform(3.0, 15.0),
                fixed: false,
            }
        })
        .collect();
    let mut observations = Vec::new();
    for (k, kf) in keyframes.iter().enumerate() {
        for (j, l) in landmarks.iter().enumerate() {
            for (c, t) in truth.iter().enumerate() {
                let p = kf
                    .T_world_rig
                    .compose(t)
                    .inverse()
                    .transform_point(&l.position_world);
                // Within 80° of the optical axis.
                if p.z > p.norm() * 0.17 {
                    observations.push(BaObservation {
                        keyframe: k,
                        camera: c,
                        landmark: j,
                        bearing: p.normalize(),
                    });
                }
            }
        }
    }
    Scene {
        truth,
        keyframes,
        landmarks,
        observations,
    }
}

impl Scene {
    /// One window's refinement of `cams` (beliefs at `settings`' prior)
    /// over the scene's observations, none an outlier.
    fn refine(
        &self,
        cams: &mut [Se3; 4],
        settings: &ExtrinsicsRefinement,
    ) -> (ExtrinsicsReport, [Matrix6<f64>; 4]) {
        let mut information = [settings.prior_information(); 4];
        let outliers = std::vec![false; self.observations.len()];
        let (mut reals, mut indices) =
            scratch(&self.keyframes, &self.landmarks, &self.observations);
        let window = ExtrinsicsWindow {
            keyframes: &self.keyframes,
            landmarks: &self.landmarks,
            observations: &self.observations,
            outliers: &outliers,
        };
        let report = refine_extrinsics(
            cams,
            &mut information,
            &window,
            &mut reals,
            &mut indices,
            settings,
        )
        .unwrap();
        (report, information)
    }
}

fn perturbed(t: &Se3, degrees: f64, metres: f64) -> Se3 {
    let axis = Vector3::new(0.3, 1.0, -0.5).normalize();
    t.compose(&Se3::new(
        So3::exp(&(axis * degrees.to_radians())),
        Vector3::new(metres, -metres, 0.5 * metres),
    ))
}

fn error(a: &Se3, b: &Se3) -> (f64, f64) {
    let e = a.inverse().compose(b).log();
    (e.fixed_rows::<3>(0).norm(), e.fixed_rows::<3>(3).norm())
}

/// Settings with no step limits and a translation prior of 5 cm (the
/// default's 5 mm trusts the calibration's translation more than one window
/// of these scenes). The reference stays: with the landmarks free and the
/// poses held, a common move of every camera and landmark is held by the
/// priors alone.
fn loose() -> ExtrinsicsRefinement {
    ExtrinsicsRefinement {
        sigma_translation: 0.05,
        max_step_rotation: 1.0,
        max_step_translation: 1.0,
        iterations: 5,
        ..ExtrinsicsRefinement::default()
    }
}

#[test]
fn a_perturbed_camera_is_pulled_back_to_the_truth() {
    let s = scene(6, 300, 3);
    let mut cams = s.truth;
    cams[2] = perturbed(&s.truth[2], 1.0, 0.02);
    let (report, information) = s.refine(&mut cams, &loose());
    assert_eq!(report.cameras, 3);
    // The belief took in the window's information.
    let prior = loose().prior_information();
    assert!((0..6).all(|d| information[2][(d, d)] > 10.0 * prior[(d, d)]));
    // What is left is the prior's pull towards where camera 2 started; the
    // others move by as much through the landmarks they share with it.
    let (t, r) = error(&cams[2], &s.truth[2]);
    assert!(t < 2e-4 && r < 1e-5, "camera 2 left {t} m, {r} rad off");
    assert_eq!(cams[0], s.truth[0]);
    for c in [1, 3] {
        let (t, r) = error(&cams[c], &s.truth[c]);
        assert!(t < 2e-4 && r < 1e-5, "camera {c} moved {t} m, {r} rad");
    }
}

#[test]
fn the_jacobians_match_finite_differences() {
    let rig = Se3::new(
        So3::exp(&Vector3::new(0.1, 0.7, -0.2)),
        Vector3::new(1.0, 0.2, 3.0),
    );
    let cam = Se3::new(
        So3::exp(&Vector3::new(-0.3, 1.2, 0.1)),
        Vector3::new(0.3, 0.0, 0.2),
    );
    let X = Vector3::new(4.0, -1.0, 9.0);
    let p = rig.compose(&cam).inverse().transform_point(&X);
    let bearing = (p + Vector3::new(0.05, -0.02, 0.0)).normalize();
    let residual = |rig: &Se3, cam: &Se3, X: &Vector3<f64>| {
        landmark::linearise(rig, cam, X, &bearing).unwrap().residual
    };
    let lin = landmark::linearise(&rig, &cam, &X, &bearing).unwrap();
    let h = 1e-6;
    let close = |numeric: Vector2<f64>, analytic: Vector2<f64>, what: &str| {
        assert!(
            (numeric - analytic).norm() < 1e-7,
            "{what}: {numeric:?} vs {analytic:?}"
        );
    };
    for d in 0..6 {
        let mut e = Vector6::zeros();
        e[d] = h;
        let (plus, minus) = (Se3::exp(&e), Se3::exp(&(-e)));
        let numeric =
            residual(&rig, &cam.compose(&plus), &X) - residual(&rig, &cam.compose(&minus), &X);
        close(numeric / (2.0 * h), lin.camera.column(d).into(), "camera");
        let numeric =
            residual(&rig.compose(&plus), &cam, &X) - residual(&rig.compose(&minus), &cam, &X);
        close(numeric / (2.0 * h), lin.pose.column(d).into(), "pose");
    }
    for d in 0..3 {
        let e = Vector3::ith(d, h);
        let numeric = residual(&rig, &cam, &(X + e)) - residual(&rig, &cam, &(X - e));
        close(numeric / (2.0 * h), lin.point.column(d).into(), "point");
    }
}

#[test]
fn the_marginal_information_is_the_schur_complement_of_the_poses() {
    // A random positive definite 18 × 18 system: its last 12 rows after
    // eliminating the first 6, against nalgebra's dense Schur complement.
    let mut rng = Rng::new(11);
    let a = nalgebra::SMatrix::<f64, 18, 18>::from_fn(|_, _| rng.uniform(-1.0, 1.0));
    let h = a * a.transpose() + nalgebra::SMatrix::<f64, 18, 18>::identity();
    let (lead, n) = (6, 18);
    let schur = h.fixed_view::<12, 12>(lead, lead)
        - h.fixed_view::<12, 6>(lead, 0)
            * h.fixed_view::<6, 6>(0, 0).try_inverse().unwrap()
            * h.fixed_view::<6, 12>(0, lead);
    let mut factor: Vec<f64> = (0..n * n).map(|i| h[(i / n, i % n)]).collect();
    super::super::ldlt_factor(&mut factor, n).unwrap();
    for b in [1, 2] {
        let m = marginal_block(&factor, n, b, lead);
        let want = schur.fixed_view::<6, 6>(6 * (b - 1), 6 * (b - 1));
        assert!(
            (m - want).norm() < 1e-9 * want.norm(),
            "block {b}: {m} vs {want}"
        );
    }
}

#[test]
fn freed_poses_stop_a_window_s_pose_errors_from_moving_the_cameras() {
    // The window's free poses are off by millimetres and hundredths of a
    // degree (as local BA leaves them), camera 2 by 1° and 2 cm: held, the
    // pose errors pull the cameras; freed, camera 2 comes back to the truth
    // and the others stay.
    let mut s = scene(6, 300, 12);
    let mut rng = Rng::new(13);
    for kf in s.keyframes.iter_mut().filter(|k| !k.fixed) {
        let mut e = Vector6::zeros();
        for d in 0..3 {
            e[d] = rng.uniform(-0.01, 0.01);
            e[d + 3] = rng.uniform(-0.001, 0.001);
        }
        kf.T_world_rig = kf.T_world_rig.compose(&Se3::exp(&e));
    }
    let refined = |free_poses: bool| {
        let mut cams = s.truth;
        cams[2] = perturbed(&s.truth[2], 1.0, 0.02);
        let settings = ExtrinsicsRefinement {
            free_poses,
            iterations: 8,
            ..loose()
        };
        s.refine(&mut cams, &settings);
        cams
    };
    let worst = |cams: &[Se3; 4]| {
        (1..4).fold((0.0f64, 0.0f64), |(t, r), c| {
            let (tc, rc) = error(&cams[c], &s.truth[c]);
            (t.max(tc), r.max(rc))
        })
    };
    let (t_held, r_held) = worst(&refined(false));
    let (t_free, r_free) = worst(&refined(true));
    assert!(t_held > 2e-3, "held: {t_held} m");
    assert!(
        t_free < 2e-4 && r_free < 2e-5,
        "free: {t_free} m, {r_free} rad"
    );
    assert!(
        r_free < 0.1 * r_held,
        "rotation free {r_free}, held {r_held}"
    );
}

#[test]
fn landmarks_placed_along_a_wrong_camera_do_not_hold_it() {
    // Each landmark camera 2 sees is where that camera, 2 cm and 1° off,
    // would have placed it from the first keyframe that sees it (its
    // bearing there, the true range), as the depth map does: held, such
    // landmarks vouch for the wrong camera; freed, the others correct it.
    let mut s = scene(6, 400, 8);
    let wrong = perturbed(&s.truth[2], 1.0, 0.02);
    for (j, l) in s.landmarks.iter_mut().enumerate() {
        let Some(o) = s
            .observations
            .iter()
            .find(|o| o.landmark == j && o.camera == 2)
        else {
            continue;
        };
        let kf = s.keyframes[o.keyframe].T_world_rig;
        let range = (kf
            .compose(&s.truth[2])
            .inverse()
            .transform_point(&l.position_world))
        .norm();
        l.position_world = kf.compose(&wrong).transform_point(&(o.bearing * range));
    }
    let refined = |sigma_landmark: f64| {
        let mut cams = s.truth;
        cams[2] = wrong;
        let settings = ExtrinsicsRefinement {
            sigma_landmark,
            iterations: 8,
            ..loose()
        };
        s.refine(&mut cams, &settings);
        error(&cams[2], &s.truth[2])
    };
    let (t_held, r_held) = refined(1e-6);
    let (t_free, r_free) = refined(1.0);
    let (t0, r0) = error(&wrong, &s.truth[2]);
    assert!(t_held > 0.5 * t0, "held: {t_held} m of {t0}");
    assert!(t_free < 0.1 * t0, "free: {t_free} m of {t0}");
    assert!(
        r_free < 0.1 * r0 && r_free < r_held,
        "rotation {r_free} (held {r_held}) of {r0}"
    );
}

#[test]
fn exact_extrinsics_stay_where_they_are() {
    let s = scene(5, 200, 4);
    let mut cams = s.truth;
    s.refine(&mut cams, &loose());
    for (c, (cam, truth)) in cams.iter().zip(&s.truth).enumerate() {
        let (t, r) = error(cam, truth);
        assert!(t < 1e-9 && r < 1e-9, "camera {c} moved {t} m, {r} rad");
    }
}

#[test]
fn a_step_moves_at_most_the_step_limits() {
    let s = scene(6, 300, 5);
    let mut cams = s.truth;
    cams[1] = perturbed(&s.truth[1], 1.0, 0.02);
    let start = cams[1];
    let settings = ExtrinsicsRefinement::default();
    let (report, _) = s.refine(&mut cams, &settings);
    let (t, r) = error(&start, &cams[1]);
    assert!(t <= settings.max_step_translation * (1.0 + 1e-9));
    assert!(r <= settings.max_step_rotation * (1.0 + 1e-9));
    // It moved towards the truth, by one of the limits.
    assert!(error(&cams[1], &s.truth[1]).1 < error(&start, &s.truth[1]).1);
    assert!(
        report.max_rotation > 0.99 * settings.max_step_rotation
            || report.max_translation > 0.99 * settings.max_step_translation
    );
    // The reference camera is held.
    assert_eq!(settings.reference, Some(0));
    assert_eq!(cams[0], s.truth[0]);
    assert_eq!(report.cameras, 3);
}

#[test]
fn the_prior_holds_a_camera_that_sees_nothing_consistent() {
    // Bearings of camera 1 rotated by 3° about its axis in every
    // keyframe, against a prior of 0.0006°: the prior wins.
    let s = scene(5, 200, 6);
    let twist = Se3::new(
        So3::exp(&(Vector3::z() * 3f64.to_radians())),
        Vector3::zeros(),
    );
    let observations: Vec<BaObservation> = s
        .observations
        .iter()
        .map(|o| BaObservation {
            bearing: if o.camera == 1 {
                twist.transform_vector(&o.bearing)
            } else {
                o.bearing
            },
            ..*o
        })
        .collect();
    let outliers = std::vec![false; observations.len()];
    let settings = |sigma_rotation: f64| ExtrinsicsRefinement {
        sigma_rotation,
        ..loose()
    };
    let moved = |sigma: f64| {
        let mut cams = s.truth;
        let mut information = [settings(sigma).prior_information(); 4];
        let window = ExtrinsicsWindow {
            keyframes: &s.keyframes,
            landmarks: &s.landmarks,
            observations: &observations,
            outliers: &outliers,
        };
        let (mut reals, mut indices) = scratch(&s.keyframes, &s.landmarks, &observations);
        refine_extrinsics(
            &mut cams,
            &mut information,
            &window,
            &mut reals,
            &mut indices,
            &settings(sigma),
        )
        .unwrap();
        error(&cams[1], &s.truth[1]).1
    };
    let free = moved(10f64.to_radians());
    let held = moved(1e-5);
    assert!(free > 2.5f64.to_radians(), "free: {free}");
    assert!(held < 0.05 * free, "held {held} of {free}");
}

#[test]
fn bad_input_is_refused() {
    let s = scene(3, 50, 7);
    let mut cams = s.truth;
    let outliers = std::vec![false; s.observations.len()];
    let mut info = [loose().prior_information(); 4];
    let mut call = |cams: &mut [Se3], n: usize, out: &[bool], st: &ExtrinsicsRefinement| {
        let info = &mut info[..n];
        let (mut reals, mut indices) = scratch(&s.keyframes, &s.landmarks, &s.observations);
        let (k, l, o) = (&s.keyframes, &s.landmarks, &s.observations);
        let window = ExtrinsicsWindow {
            keyframes: k,
            landmarks: l,
            observations: o,
            outliers: out,
        };
        refine_extrinsics(cams, info, &window, &mut reals, &mut indices, st)
    };
    assert_eq!(
        call(&mut cams, 3, &outliers, &loose()),
        Err(ExtrinsicsError::InformationLength)
    );
    assert_eq!(
        call(&mut cams, 4, &outliers[1..], &loose()),
        Err(ExtrinsicsError::OutlierFlagsLength)
    );
    let mut info = [loose().prior_information(); 4];
    let window = ExtrinsicsWindow {
        keyframes: &s.keyframes,
        landmarks: &s.landmarks,
        observations: &s.observations,
        outliers: &outliers,
    };
    let (mut reals, mut indices) = scratch(&s.keyframes, &s.landmarks, &s.observations);
    let short = refine_extrinsics(
        &mut cams,
        &mut info,
        &window,
        &mut reals[1..],
        &mut indices,
        &loose(),
    );
    assert_eq!(short, Err(ExtrinsicsError::Scratch));
    let short = refine_extrinsics(
        &mut cams,
        &mut info,
        &window,
        &mut reals,
        &mut indices[1..],
        &loose(),
    );
    assert_eq!(short, Err(ExtrinsicsError::Scratch));
    let bad = ExtrinsicsRefinement {
        sigma_rotation: 0.0,
        ..loose()
    };
    assert_eq!(
        call(&mut cams, 4, &outliers, &bad),
        Err(ExtrinsicsError::BadSettings)
    );
    let long = scene(MAX_FREE_KEYFRAMES + 2, 40, 9);
    let outliers = std::vec![false; long.observations.len()];
    let window = ExtrinsicsWindow {
        keyframes: &long.keyframes,
        landmarks: &long.landmarks,
        observations: &long.observations,
        outliers: &outliers,
    };
    let (mut reals, mut indices) = scratch(&long.keyframes, &long.landmarks, &long.observations);
    let settings = ExtrinsicsRefinement {
        min_observations: 1,
        free_poses: true,
        ..loose()
    };
    let mut info = [loose().prior_information(); 4];
    assert_eq!(
        refine_extrinsics(
            &mut cams,
            &mut info,
            &window,
            &mut reals,
            &mut indices,
            &settings
        ),
        Err(ExtrinsicsError::TooManyKeyframes)
    );
    let forgetful = ExtrinsicsRefinement {
        memory: 0.0,
        ..loose()
    };
    assert_eq!(
        call(&mut cams, 4, &outliers, &forgetful),
        Err(ExtrinsicsError::BadSettings)
    );
}

#[test]
fn landmarks_of_one_camera_refine_it_only_when_allowed() {
    // Every landmark camera 2 sees is kept for camera 2 alone (the others'
    // observations of it dropped): under the default two-camera rule it
    // takes no part and camera 2 stays where it was; with one camera
    // allowed it is refined.
    let mut s = scene(6, 300, 5);
    let of_two: Vec<bool> = (0..s.landmarks.len())
        .map(|j| {
            s.observations
                .iter()
                .any(|o| o.landmark == j && o.camera == 2)
        })
        .collect();
    s.observations
        .retain(|o| !of_two[o.landmark] || o.camera == 2);
    let start = perturbed(&s.truth[2], 1.0, 0.02);
    let refined = |min_landmark_cameras: u32| {
        let mut cams = s.truth;
        cams[2] = start;
        let settings = ExtrinsicsRefinement {
            min_landmark_cameras,
            ..loose()
        };
        let (report, _) = s.refine(&mut cams, &settings);
        (report, cams[2])
    };
    let (two, cam2) = refined(2);
    assert_eq!(two.cameras, 2, "{two:?}");
    assert_eq!(cam2, start);
    let (one, cam2) = refined(1);
    assert_eq!(one.cameras, 3, "{one:?}");
    assert!(one.landmarks > two.landmarks, "{one:?} {two:?}");
    assert_ne!(cam2, start);
}
