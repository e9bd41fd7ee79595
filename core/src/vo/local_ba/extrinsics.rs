//! Online refinement of the rig's camera → rig extrinsics over adjusted
//! windows (ROVO's back end).
//!
//! After local BA has refined the window's keyframe poses and landmarks,
//! each camera's `T_rig_cam` is refined with those held: robust
//! Gauss–Newton on the bearing residuals of the camera's observations. With
//! poses and landmarks held the cameras separate (a camera's residuals
//! depend on its extrinsics alone), so each solves a 6 × 6 system.
//!
//! A window alone says little (a few keyframes of one street), and its
//! errors do not average out from one window to the next if each starts
//! afresh: the estimate then follows the last windows and wanders. So each
//! camera keeps a Gaussian belief, its estimate and an information matrix
//! (the caller's, started at the prior about the calibration), and a window
//! adds its observations to it: the refined pose minimises
//! `½ eᵀ Λ e + Σ ρ(|r|²)/σ²` with `e = log(T_before⁻¹ · T_rig_cam)`, and
//! `Λ` grows by the window's information. The belief is that of recursive
//! least squares (the windows overlap, so it is overconfident by about the
//! window's length; the estimate is an average over windows all the same).
//! Only landmarks that two or more cameras observe in the window count by
//! default: a landmark a camera sees alone was mostly made from the depth
//! map along its own ray, with its extrinsics as they were, and agrees with
//! them by construction.
//! One camera may be held as the reference of the rig frame: without it a
//! common motion of all cameras, undone by the rig poses at the next local
//! BA, is held by the prior alone.
//!
//! The camera is perturbed on the right, `T_rig_cam ← T_rig_cam · exp(δ)`,
//! `δ = [υ; ω]`: `p_cam = exp(δ)⁻¹ · p_cam ≈ p_cam − υ + [p_cam]× ω`, so
//! `∂r/∂δ = ∂r/∂p_cam · [−I | [p_cam]×]`; `∂e/∂δ ≈ I` (a window moves a
//! camera by hundredths of a degree).

use super::residual::huber;
use super::{BaKeyframe, BaLandmark, BaObservation};
use crate::math::{hat, Ldlt, Se3, So3};
use crate::vo::{bearing_residual, tangent_basis};
use nalgebra::{Matrix2x6, Matrix6, UnitQuaternion, Vector2, Vector3, Vector6};

/// Settings of [`refine_extrinsics`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ExtrinsicsRefinement {
    /// Prior standard deviation of each rotation component about the
    /// calibration (radians): see [`Self::prior_information`].
    pub sigma_rotation: f64,
    /// Prior standard deviation of each translation component about the
    /// calibration (metres).
    pub sigma_translation: f64,
    /// Standard deviation of a bearing residual (radians): weighs the
    /// observations against the belief.
    pub sigma_bearing: f64,
    /// Huber scale on the residual (radians).
    pub huber_scale: f64,
    /// A camera with fewer inlier observations in the window is left as it
    /// is.
    pub min_observations: usize,
    /// Gauss–Newton iterations per camera and window.
    pub iterations: usize,
    /// Most rotation (radians) one window may move a camera.
    pub max_step_rotation: f64,
    /// Most translation (metres) one window may move a camera.
    pub max_step_translation: f64,
    /// The camera held at its calibration, if any: it defines the rig
    /// frame and the others are refined relative to it.
    pub reference: Option<usize>,
    /// The belief's information is scaled by this (in `(0, 1]`) before a
    /// window adds its own: 1 averages over every window so far, less
    /// forgets the oldest (the windows overlap and repeat observations).
    pub memory: f64,
    /// Only landmarks that at least this many cameras observe in the window
    /// refine a camera (1 = all). Most landmarks a camera sees alone were
    /// made from the depth map along its own ray, with its extrinsics as
    /// they were: they agree with those by construction and hold them.
    pub min_landmark_cameras: u32,
}

impl Default for ExtrinsicsRefinement {
    /// A prior of 2° and 5 cm per axis about the calibration, bearings of
    /// 0.003 rad (about a pixel of the hybrid images), the local BA's Huber
    /// scale of 0.01 rad, 50 observations, 3 iterations, moves of at most
    /// 0.05° and 2 mm per window, the first camera held, a belief that
    /// forgets nothing, landmarks of two cameras or more.
    fn default() -> Self {
        Self {
            sigma_rotation: 2f64.to_radians(),
            sigma_translation: 0.05,
            sigma_bearing: 0.003,
            huber_scale: 0.01,
            min_observations: 50,
            iterations: 3,
            max_step_rotation: 0.05f64.to_radians(),
            max_step_translation: 0.002,
            reference: Some(0),
            memory: 1.0,
            min_landmark_cameras: 2,
        }
    }
}

impl ExtrinsicsRefinement {
    /// The information matrix of the prior about the calibration
    /// (`diag(1/σ_t², 1/σ_t², 1/σ_t², 1/σ_r², …)`, tangent `[υ; ω]`): each
    /// camera's belief starts here.
    pub fn prior_information(&self) -> Matrix6<f64> {
        let mut prior = Matrix6::zeros();
        for d in 0..3 {
            prior[(d, d)] = 1.0 / (self.sigma_translation * self.sigma_translation);
            prior[(d + 3, d + 3)] = 1.0 / (self.sigma_rotation * self.sigma_rotation);
        }
        prior
    }
}

/// Why [`refine_extrinsics`] refused its input.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum ExtrinsicsError {
    /// `information` and `T_rig_cam` differ in length.
    InformationLength,
    /// `outliers` and `observations` differ in length.
    OutlierFlagsLength,
    /// `camera_masks` is shorter than `landmarks`, or a camera index is
    /// beyond the 32 a mask holds.
    MaskLength,
    /// An observation names a keyframe, camera or landmark that is not
    /// there.
    Index {
        /// The observation.
        observation: usize,
    },
    /// A setting is not positive and finite (sigmas, the step limits, the
    /// Huber scale) or the memory is outside `(0, 1]`.
    BadSettings,
}

/// What [`refine_extrinsics`] did.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ExtrinsicsReport {
    /// Cameras refined (those with enough observations, the reference
    /// excepted).
    pub cameras: usize,
    /// Inlier observations used, all cameras.
    pub observations: usize,
    /// Largest rotation a camera moved (radians).
    pub max_rotation: f64,
    /// Largest translation a camera moved (metres).
    pub max_translation: f64,
}

/// An adjusted window as the refinement reads it (all held).
#[derive(Clone, Copy, Debug)]
pub struct ExtrinsicsWindow<'a> {
    /// The keyframes' poses.
    pub keyframes: &'a [BaKeyframe],
    /// The landmarks' positions.
    pub landmarks: &'a [BaLandmark],
    /// The observations.
    pub observations: &'a [BaObservation],
    /// One flag per observation: `true` leaves it out (local BA's outliers).
    pub outliers: &'a [bool],
}

/// Adds the window's observations (those not flagged in `outliers`) to each
/// camera's belief: `T_rig_cam` (the estimate) and `information` (its
/// information matrix, tangent `[υ; ω]`), both updated in place, with the
/// window's `keyframes` and `landmarks` held (see the module
/// documentation). A camera's move is clamped to the settings' step limits.
pub fn refine_extrinsics(
    T_rig_cam: &mut [Se3],
    information: &mut [Matrix6<f64>],
    window: &ExtrinsicsWindow<'_>,
    camera_masks: &mut [u32],
    settings: &ExtrinsicsRefinement,
) -> Result<ExtrinsicsReport, ExtrinsicsError> {
    let ExtrinsicsWindow {
        keyframes,
        landmarks,
        observations,
        outliers,
    } = *window;
    let positive = |x: f64| x > 0.0 && x.is_finite();
    if !(positive(settings.sigma_rotation)
        && positive(settings.sigma_translation)
        && positive(settings.sigma_bearing)
        && positive(settings.huber_scale)
        && positive(settings.max_step_rotation)
        && positive(settings.max_step_translation)
        && settings.memory > 0.0
        && settings.memory <= 1.0)
    {
        return Err(ExtrinsicsError::BadSettings);
    }
    if information.len() != T_rig_cam.len() {
        return Err(ExtrinsicsError::InformationLength);
    }
    if outliers.len() != observations.len() {
        return Err(ExtrinsicsError::OutlierFlagsLength);
    }
    for (observation, o) in observations.iter().enumerate() {
        if o.keyframe >= keyframes.len()
            || o.camera >= T_rig_cam.len()
            || o.landmark >= landmarks.len()
        {
            return Err(ExtrinsicsError::Index { observation });
        }
    }
    if camera_masks.len() < landmarks.len() || T_rig_cam.len() > 32 {
        return Err(ExtrinsicsError::MaskLength);
    }
    let masks = &mut camera_masks[..landmarks.len()];
    masks.fill(0);
    for (o, _) in observations.iter().zip(outliers).filter(|(_, &out)| !out) {
        masks[o.landmark] |= 1 << o.camera;
    }
    let shared =
        |o: &BaObservation| masks[o.landmark].count_ones() >= settings.min_landmark_cameras;
    let mut report = ExtrinsicsReport::default();
    let w_bearing = 1.0 / (settings.sigma_bearing * settings.sigma_bearing);
    let delta = settings.huber_scale;
    for c in 0..T_rig_cam.len() {
        if settings.reference == Some(c) {
            continue;
        }
        let before = T_rig_cam[c];
        let belief = information[c] * settings.memory;
        let active = |(o, &out): &(&BaObservation, &bool)| o.camera == c && !out && shared(o);
        let used = observations.iter().zip(outliers).filter(active).count();
        if used < settings.min_observations {
            continue;
        }
        let mut current = before;
        let mut window = Matrix6::zeros();
        for _ in 0..settings.iterations {
            window = Matrix6::zeros();
            let e = before.inverse().compose(&current).log();
            let mut b: Vector6<f64> = belief * e;
            for (o, _) in observations.iter().zip(outliers).filter(active) {
                let Some((r, j)) = linearise(
                    &keyframes[o.keyframe].T_world_rig,
                    &current,
                    &landmarks[o.landmark].position_world,
                    &o.bearing,
                ) else {
                    continue;
                };
                let (_, w) = huber(r.norm_squared(), delta);
                let jt = j.transpose() * (w * w_bearing);
                window += jt * j;
                b += jt * r;
            }
            let Some(f) = Ldlt::<6>::new(&(belief + window)) else {
                break;
            };
            let step = f.solve(&(-b));
            if !step.iter().all(|v| v.is_finite()) {
                break;
            }
            current = renormalised(&current.compose(&Se3::exp(&step)));
        }
        let moved = clamp_move(&before, &current, settings);
        let m = before.inverse().compose(&moved).log();
        report.max_translation = report.max_translation.max(m.fixed_rows::<3>(0).norm());
        report.max_rotation = report.max_rotation.max(m.fixed_rows::<3>(3).norm());
        T_rig_cam[c] = moved;
        information[c] = belief + window;
        report.cameras += 1;
        report.observations += used;
    }
    Ok(report)
}

/// The bearing residual of landmark `X` (world) seen along `bearing` by
/// the camera `T_rig_cam` of the rig at `T_world_rig`, and its Jacobian
/// with respect to the camera's right perturbation; `None` when the point
/// is more than 90° off the bearing.
fn linearise(
    T_world_rig: &Se3,
    T_rig_cam: &Se3,
    X: &Vector3<f64>,
    bearing: &Vector3<f64>,
) -> Option<(Vector2<f64>, Matrix2x6<f64>)> {
    let p_cam = T_world_rig.compose(T_rig_cam).inverse().transform_point(X);
    let (r, dr_dp) = bearing_residual(&tangent_basis(bearing), bearing, &p_cam)?;
    let mut j = Matrix2x6::zeros();
    j.fixed_view_mut::<2, 3>(0, 0).copy_from(&(-dr_dp));
    j.fixed_view_mut::<2, 3>(0, 3)
        .copy_from(&(dr_dp * hat(&p_cam)));
    Some((r, j))
}

/// `end`, or the pose on the way from `start` to it whose move stays within
/// the settings' step limits (rotation and translation scaled alike).
fn clamp_move(start: &Se3, end: &Se3, settings: &ExtrinsicsRefinement) -> Se3 {
    let m = start.inverse().compose(end).log();
    let t = m.fixed_rows::<3>(0).norm();
    let r = m.fixed_rows::<3>(3).norm();
    let scale = (settings.max_step_translation / t.max(f64::MIN_POSITIVE))
        .min(settings.max_step_rotation / r.max(f64::MIN_POSITIVE))
        .min(1.0);
    renormalised(&start.compose(&Se3::exp(&(m * scale))))
}

/// The pose with its quaternion renormalised (repeated updates must not
/// drift off the unit sphere).
fn renormalised(t: &Se3) -> Se3 {
    let q = UnitQuaternion::new_normalize(*t.rotation.quaternion().quaternion());
    Se3::new(So3::from_quaternion(q), t.translation)
}

#[cfg(test)]
mod tests {
    extern crate std;
    use super::*;
    use crate::math::Rng;
    use std::vec::Vec;

    /// A rig of four cameras facing the diagonals, 0.3 m out, on a straight
    /// and turning path of `n` keyframes among `m` random landmarks 3–15 m
    /// away; bearings exact for `truth`.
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
                    fixed: false,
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
            let mut masks = std::vec![0u32; self.landmarks.len()];
            let window = ExtrinsicsWindow {
                keyframes: &self.keyframes,
                landmarks: &self.landmarks,
                observations: &self.observations,
                outliers: &outliers,
            };
            let report =
                refine_extrinsics(cams, &mut information, &window, &mut masks, settings).unwrap();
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

    fn loose() -> ExtrinsicsRefinement {
        ExtrinsicsRefinement {
            reference: None,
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
        assert_eq!(report.cameras, 4);
        // The belief took in the window's information.
        let prior = loose().prior_information();
        assert!((0..6).all(|d| information[2][(d, d)] > 10.0 * prior[(d, d)]));
        let (t, r) = error(&cams[2], &s.truth[2]);
        assert!(t < 1e-4 && r < 1e-5, "camera 3 left {t} m, {r} rad off");
        for c in [0, 1, 3] {
            let (t, r) = error(&cams[c], &s.truth[c]);
            assert!(t < 1e-9 && r < 1e-9, "camera {c} moved {t} m, {r} rad");
        }
    }

    #[test]
    fn the_jacobian_matches_finite_differences() {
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
        let (_, j) = linearise(&rig, &cam, &X, &bearing).unwrap();
        let h = 1e-6;
        for d in 0..6 {
            let mut e = Vector6::zeros();
            e[d] = h;
            let plus = linearise(&rig, &cam.compose(&Se3::exp(&e)), &X, &bearing)
                .unwrap()
                .0;
            let minus = linearise(&rig, &cam.compose(&Se3::exp(&(-e))), &X, &bearing)
                .unwrap()
                .0;
            let numeric = (plus - minus) / (2.0 * h);
            for r in 0..2 {
                assert!(
                    (numeric[r] - j[(r, d)]).abs() < 1e-7,
                    "d{d} r{r}: {} vs {}",
                    numeric[r],
                    j[(r, d)]
                );
            }
        }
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
            let mut masks = std::vec![0u32; s.landmarks.len()];
            refine_extrinsics(
                &mut cams,
                &mut information,
                &window,
                &mut masks,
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
            let mut masks = std::vec![0u32; s.landmarks.len()];
            let (k, l, o) = (&s.keyframes, &s.landmarks, &s.observations);
            let window = ExtrinsicsWindow {
                keyframes: k,
                landmarks: l,
                observations: o,
                outliers: out,
            };
            refine_extrinsics(cams, info, &window, &mut masks, st)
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
        let short = refine_extrinsics(&mut cams, &mut info, &window, &mut [0u32; 3], &loose());
        assert_eq!(short, Err(ExtrinsicsError::MaskLength));
        let bad = ExtrinsicsRefinement {
            sigma_rotation: 0.0,
            ..loose()
        };
        assert_eq!(
            call(&mut cams, 4, &outliers, &bad),
            Err(ExtrinsicsError::BadSettings)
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
}
