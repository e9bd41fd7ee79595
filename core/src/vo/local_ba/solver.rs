//! The Levenberg–Marquardt loop of the local bundle adjustment: set-up
//! (free keyframes, observations grouped by landmark, which landmarks move),
//! linearisation, the Schur-reduced step, acceptance and damping, outlier
//! flags.

use super::dense_ldlt::{ldlt_factor, ldlt_solve};
use super::pose_reals::{read_pose, renormalised, write_pose, POSE_REALS};
use super::problem::{LocalBaError, LocalBaOptions, LocalBaProblem, LocalBaReport, Termination};
use super::residual::{behind_cost, huber, linearise, residual, RigidMatrix};
use super::schur::{back_substitute, build_reduced_system, damping};
use super::workspace::{Workspace, LM_FIXED, LM_FREE, LM_LEFT_FIXED, NOT_FREE};
use crate::math::Se3;
use crate::vo::tangent_basis;
use nalgebra::{Matrix2x3, Matrix3, Matrix6, Vector3, Vector6};

/// Past this damping the loop gives up: no step lowers the cost.
const MAX_LAMBDA: f64 = 1e16;
/// The damping never falls below this.
const MIN_LAMBDA: f64 = 1e-15;

/// Refines the free keyframe poses and landmark positions of `problem` in
/// place by robust (Huber) Levenberg–Marquardt on the tangent-plane bearing
/// residuals, with the landmarks eliminated by the Schur complement.
///
/// `reals` and `indices` are scratch of at least [`super::scratch_len`]
/// (keyframes, cameras, landmarks, observations). The poses and landmarks
/// left on return are the best accepted estimate; `problem.outliers` is
/// rewritten (see [`LocalBaProblem::outliers`]). On an error nothing is
/// modified.
///
/// ```no_run
/// use omnislam_core::vo::local_ba::*;
/// # fn window() -> (Vec<omnislam_core::math::Se3>, Vec<BaKeyframe>, Vec<BaLandmark>, Vec<BaObservation>) { unimplemented!() }
/// let (T_rig_cam, mut keyframes, mut landmarks, observations) = window();
/// let need = scratch_len(keyframes.len(), T_rig_cam.len(), landmarks.len(), observations.len());
/// let (mut reals, mut indices) = (vec![0.0; need.reals], vec![0; need.indices]);
/// let mut outliers = vec![false; observations.len()];
/// let mut problem = LocalBaProblem {
///     T_rig_cam: &T_rig_cam,
///     keyframes: &mut keyframes,
///     landmarks: &mut landmarks,
///     observations: &observations,
///     outliers: &mut outliers,
/// };
/// let options = LocalBaOptions::default();
/// let first = local_bundle_adjustment(&mut problem, &options, &mut reals, &mut indices)?;
/// // ORB-SLAM's second round: the same call, now without the flagged outliers.
/// let second = local_bundle_adjustment(&mut problem, &options, &mut reals, &mut indices)?;
/// assert_eq!(second.active_observations, observations.len() - first.outliers);
/// # Ok::<(), LocalBaError>(())
/// ```
pub fn local_bundle_adjustment(
    problem: &mut LocalBaProblem<'_>,
    options: &LocalBaOptions,
    reals: &mut [f64],
    indices: &mut [usize],
) -> Result<LocalBaReport, LocalBaError> {
    validate(problem, options)?;
    let mut ws = Workspace::new(
        reals,
        indices,
        problem.keyframes.len(),
        problem.T_rig_cam.len(),
        problem.landmarks.len(),
        problem.observations.len(),
    )?;
    let setup = prepare(problem, options, &mut ws)?;
    let mut report = LocalBaReport {
        iterations: 0,
        accepted_steps: 0,
        initial_cost: 0.0,
        final_cost: 0.0,
        free_keyframes: setup.free_keyframes,
        free_landmarks: setup.free_landmarks,
        landmarks_left_fixed: setup.left_fixed,
        active_observations: setup.active,
        outliers: 0,
        termination: Termination::NothingToOptimise,
    };
    if setup.free_keyframes == 0 && setup.free_landmarks == 0 {
        let cost = evaluate_cost(problem, options, &mut ws, setup.active);
        report.initial_cost = cost;
        report.final_cost = cost;
    } else {
        run_levenberg_marquardt(problem, options, &mut ws, &setup, &mut report);
    }
    report.outliers = flag_outliers(problem, options, &mut ws);
    Ok(report)
}

/// Checks indices, finiteness, lengths and options.
fn validate(problem: &LocalBaProblem<'_>, options: &LocalBaOptions) -> Result<(), LocalBaError> {
    let positive = |x: f64| x > 0.0 && x.is_finite();
    let non_negative = |x: f64| x >= 0.0 && x.is_finite();
    if !positive(options.huber_scale)
        || !(options.outlier_angle > 0.0)
        || !non_negative(options.min_parallax)
        || !positive(options.initial_lambda)
        || !non_negative(options.function_tolerance)
        || !non_negative(options.step_tolerance)
        || !non_negative(options.gradient_tolerance)
    {
        return Err(LocalBaError::BadOptions);
    }
    let n_obs = problem.observations.len();
    if problem.outliers.len() != n_obs {
        return Err(LocalBaError::OutlierFlagsLength {
            expected: n_obs,
            got: problem.outliers.len(),
        });
    }
    let finite_pose = |t: &Se3| {
        t.rotation
            .quaternion()
            .coords
            .iter()
            .chain(t.translation.iter())
            .all(|v| v.is_finite())
    };
    for (camera, t) in problem.T_rig_cam.iter().enumerate() {
        if !finite_pose(t) {
            return Err(LocalBaError::NonFiniteExtrinsics { camera });
        }
    }
    for (keyframe, kf) in problem.keyframes.iter().enumerate() {
        if !finite_pose(&kf.T_world_rig) {
            return Err(LocalBaError::NonFiniteKeyframe { keyframe });
        }
    }
    for (landmark, lm) in problem.landmarks.iter().enumerate() {
        if !lm.position_world.iter().all(|v| v.is_finite()) {
            return Err(LocalBaError::NonFiniteLandmark { landmark });
        }
    }
    for (observation, o) in problem.observations.iter().enumerate() {
        if o.keyframe >= problem.keyframes.len() {
            return Err(LocalBaError::KeyframeIndex { observation });
        }
        if o.camera >= problem.T_rig_cam.len() {
            return Err(LocalBaError::CameraIndex { observation });
        }
        if o.landmark >= problem.landmarks.len() {
            return Err(LocalBaError::LandmarkIndex { observation });
        }
        let norm = o.bearing.norm();
        if !((norm - 1.0).abs() <= 1e-6) {
            return Err(LocalBaError::BadBearing { observation });
        }
    }
    if !problem.keyframes.iter().any(|k| k.fixed) && !problem.landmarks.iter().any(|l| l.fixed) {
        return Err(LocalBaError::NoGaugeFix);
    }
    Ok(())
}

/// What [`prepare`] found.
pub(crate) struct Setup {
    pub free_keyframes: usize,
    pub free_landmarks: usize,
    pub left_fixed: usize,
    pub active: usize,
}

/// Numbers the free keyframes, groups the active observations by landmark,
/// decides which landmarks move, and stores the camera extrinsics and the
/// (keyframe, camera) transforms.
pub(crate) fn prepare(
    problem: &LocalBaProblem<'_>,
    options: &LocalBaOptions,
    ws: &mut Workspace<'_>,
) -> Result<Setup, LocalBaError> {
    for (c, t) in problem.T_rig_cam.iter().enumerate() {
        RigidMatrix::from_se3(t).write(&mut ws.cameras[12 * c..12 * c + 12]);
    }
    // Active observations per keyframe, counted in kf_free first.
    ws.kf_free.fill(0);
    let mut active = 0;
    for (o, &out) in problem.observations.iter().zip(problem.outliers.iter()) {
        if !out {
            ws.kf_free[o.keyframe] += 1;
            active += 1;
        }
    }
    let mut free_keyframes = 0;
    for (keyframe, kf) in problem.keyframes.iter().enumerate() {
        let count = ws.kf_free[keyframe];
        if kf.fixed {
            ws.kf_free[keyframe] = NOT_FREE;
        } else if count < options.min_keyframe_observations {
            return Err(LocalBaError::TooFewObservations {
                keyframe,
                observations: count,
            });
        } else {
            ws.kf_free[keyframe] = free_keyframes;
            free_keyframes += 1;
        }
    }
    // Counting sort of the active observations by landmark (stable).
    ws.lm_start.fill(0);
    for (o, &out) in problem.observations.iter().zip(problem.outliers.iter()) {
        if !out {
            ws.lm_start[o.landmark + 1] += 1;
        }
    }
    for j in 0..problem.landmarks.len() {
        ws.lm_start[j + 1] += ws.lm_start[j];
    }
    ws.lm_state
        .copy_from_slice(&ws.lm_start[..problem.landmarks.len()]);
    for (i, (o, &out)) in problem
        .observations
        .iter()
        .zip(problem.outliers.iter())
        .enumerate()
    {
        if !out {
            ws.order[ws.lm_state[o.landmark]] = i;
            ws.lm_state[o.landmark] += 1;
        }
    }
    // Within a landmark, observations by keyframe (insertion sort, stable:
    // the lists are short). The observations of one keyframe share one pose,
    // so their W blocks are summed into the first of them (the run's head)
    // and the Schur complement pairs keyframes, not observations: the others
    // get NOT_FREE in obs_free.
    for j in 0..problem.landmarks.len() {
        let list = &mut ws.order[ws.lm_start[j]..ws.lm_start[j + 1]];
        for a in 1..list.len() {
            let mut b = a;
            while b > 0
                && problem.observations[list[b - 1]].keyframe
                    > problem.observations[list[b]].keyframe
            {
                list.swap(b - 1, b);
                b -= 1;
            }
        }
    }
    for p in 0..active {
        let o = &problem.observations[ws.order[p]];
        let run_head = p == 0
            || problem.observations[ws.order[p - 1]].landmark != o.landmark
            || problem.observations[ws.order[p - 1]].keyframe != o.keyframe;
        ws.obs_free[p] = if run_head {
            ws.kf_free[o.keyframe]
        } else {
            NOT_FREE
        };
        let b = tangent_basis(&o.bearing);
        ws.obs_basis[6 * p..6 * p + 6].copy_from_slice(b.as_slice());
    }
    update_pairs(problem, ws);
    // Which landmarks move.
    let cos_min = libm::cos(options.min_parallax);
    let mut free_landmarks = 0;
    let mut left_fixed = 0;
    for (j, lm) in problem.landmarks.iter().enumerate() {
        let obs = &ws.order[ws.lm_start[j]..ws.lm_start[j + 1]];
        let state = if lm.fixed {
            LM_FIXED
        } else if obs.len() < options.min_landmark_observations.max(1) {
            LM_LEFT_FIXED
        } else {
            let ray = |i: usize| {
                let o = &problem.observations[i];
                let cw = pair(problem, ws, o.keyframe, o.camera);
                let centre = -(cw.rotation.transpose() * cw.translation);
                (lm.position_world - centre).try_normalize(0.0)
            };
            let mut min_cos = 1.0_f64;
            if let Some(first) = ray(obs[0]) {
                for &i in &obs[1..] {
                    if let Some(d) = ray(i) {
                        min_cos = min_cos.min(first.dot(&d));
                    }
                }
            }
            if min_cos <= cos_min {
                LM_FREE
            } else {
                LM_LEFT_FIXED
            }
        };
        match state {
            LM_FREE => free_landmarks += 1,
            LM_LEFT_FIXED => left_fixed += 1,
            _ => {}
        }
        ws.lm_state[j] = state;
    }
    Ok(Setup {
        free_keyframes,
        free_landmarks,
        left_fixed,
        active,
    })
}

/// `T_cam_world` of a (keyframe, camera) pair from the workspace.
fn pair(problem: &LocalBaProblem<'_>, ws: &Workspace<'_>, k: usize, c: usize) -> RigidMatrix {
    let i = 12 * (k * problem.T_rig_cam.len() + c);
    RigidMatrix::read(&ws.pairs[i..i + 12])
}

/// Recomputes every `T_cam_world = (T_world_rig · T_rig_cam)⁻¹`.
fn update_pairs(problem: &LocalBaProblem<'_>, ws: &mut Workspace<'_>) {
    let n_cam = problem.T_rig_cam.len();
    for (k, kf) in problem.keyframes.iter().enumerate() {
        for (c, rc) in problem.T_rig_cam.iter().enumerate() {
            let i = 12 * (k * n_cam + c);
            RigidMatrix::from_se3(&(kf.T_world_rig * *rc).inverse())
                .write(&mut ws.pairs[i..i + 12]);
        }
    }
}

/// Robust cost `½ Σ ρ(|r|²)` of the active observations at the current
/// state.
fn evaluate_cost(
    problem: &LocalBaProblem<'_>,
    options: &LocalBaOptions,
    ws: &mut Workspace<'_>,
    active: usize,
) -> f64 {
    update_pairs(problem, ws);
    let mut sum = 0.0;
    for (p, &i) in ws.order[..active].iter().enumerate() {
        let o = &problem.observations[i];
        let cw = pair(problem, ws, o.keyframe, o.camera);
        let x = &problem.landmarks[o.landmark].position_world;
        let basis = Matrix2x3::from_column_slice(&ws.obs_basis[6 * p..6 * p + 6]);
        sum += match residual(&cw, x, &basis, &o.bearing) {
            Some(r) => huber(r.norm_squared(), options.huber_scale).0,
            None => behind_cost(options.huber_scale),
        };
    }
    0.5 * sum
}

/// Fills the blocks `U`, `b`, `V`, `g`, `W` of the reweighted normal
/// equations at the current state; returns the cost there.
pub(crate) fn linearise_all(
    problem: &LocalBaProblem<'_>,
    options: &LocalBaOptions,
    ws: &mut Workspace<'_>,
) -> f64 {
    update_pairs(problem, ws);
    ws.kf_u.fill(0.0);
    ws.kf_b.fill(0.0);
    let delta = options.huber_scale;
    let mut sum = 0.0;
    for j in 0..problem.landmarks.len() {
        let x = problem.landmarks[j].position_world;
        let lm_free = ws.lm_state[j] == LM_FREE;
        let mut v = Matrix3::zeros();
        let mut g = Vector3::zeros();
        let mut head = 0;
        for p in ws.lm_start[j]..ws.lm_start[j + 1] {
            let o = &problem.observations[ws.order[p]];
            let k = o.keyframe;
            let kf_free = ws.kf_free[k] != NOT_FREE;
            if ws.obs_free[p] != NOT_FREE {
                // The first observation of keyframe k: W of the run goes here.
                head = p;
                ws.obs_w[18 * p..18 * p + 18].fill(0.0);
            }
            let cw = pair(problem, ws, k, o.camera);
            let basis = Matrix2x3::from_column_slice(&ws.obs_basis[6 * p..6 * p + 6]);
            if !kf_free && !lm_free {
                sum += match residual(&cw, &x, &basis, &o.bearing) {
                    Some(r) => huber(r.norm_squared(), delta).0,
                    None => behind_cost(delta),
                };
                continue;
            }
            let rc = RigidMatrix::read(&ws.cameras[12 * o.camera..12 * o.camera + 12]);
            let Some(lin) = linearise(&cw, &rc.rotation.transpose(), &rc, &x, &basis, &o.bearing)
            else {
                sum += behind_cost(delta);
                continue;
            };
            let (rho, w) = huber(lin.residual.norm_squared(), delta);
            sum += rho;
            let r = lin.residual;
            if kf_free {
                let jt = lin.d_pose.transpose() * w;
                let u: Matrix6<f64> = jt * lin.d_pose;
                let b: Vector6<f64> = jt * r;
                for (dst, src) in ws.kf_u[36 * k..36 * k + 36].iter_mut().zip(u.iter()) {
                    *dst += src;
                }
                for (dst, src) in ws.kf_b[6 * k..6 * k + 6].iter_mut().zip(b.iter()) {
                    *dst += src;
                }
                if lm_free {
                    let wb = jt * lin.d_landmark;
                    for (dst, src) in ws.obs_w[18 * head..18 * head + 18]
                        .iter_mut()
                        .zip(wb.iter())
                    {
                        *dst += src;
                    }
                }
            }
            if lm_free {
                let jt = lin.d_landmark.transpose() * w;
                v += jt * lin.d_landmark;
                g += jt * r;
            }
        }
        ws.lm_v[9 * j..9 * j + 9].copy_from_slice(v.as_slice());
        ws.lm_g[3 * j..3 * j + 3].copy_from_slice(g.as_slice());
    }
    0.5 * sum
}

/// Largest gradient component of the free parameters.
fn max_gradient(ws: &Workspace<'_>) -> f64 {
    let mut m = 0.0_f64;
    for (k, &f) in ws.kf_free.iter().enumerate() {
        if f != NOT_FREE {
            for v in &ws.kf_b[6 * k..6 * k + 6] {
                m = m.max(v.abs());
            }
        }
    }
    for (j, &s) in ws.lm_state.iter().enumerate() {
        if s == LM_FREE {
            for v in &ws.lm_g[3 * j..3 * j + 3] {
                m = m.max(v.abs());
            }
        }
    }
    m
}

/// Solves for the damped step: reduced system, LDLᵀ, back-substitution.
/// `false` when the damped system is not positive definite.
pub(crate) fn compute_step(ws: &mut Workspace<'_>, free_keyframes: usize, lambda: f64) -> bool {
    if !build_reduced_system(ws, free_keyframes, lambda) {
        return false;
    }
    let n = 6 * free_keyframes;
    if ldlt_factor(ws.reduced, n).is_err() || ldlt_solve(ws.reduced, n, ws.rhs).is_err() {
        return false;
    }
    back_substitute(ws);
    true
}

/// Decrease of the quadratic model by the step:
/// `½·δᵀ(λ·D·δ − grad)` (the step solves `(H + λD)δ = −grad`).
fn predicted_reduction(ws: &Workspace<'_>, lambda: f64) -> f64 {
    let mut s = 0.0;
    for (k, &f) in ws.kf_free.iter().enumerate() {
        if f == NOT_FREE {
            continue;
        }
        for r in 0..6 {
            let d = ws.kf_step[6 * k + r];
            let h = damping(ws.kf_u[36 * k + 7 * r], lambda);
            s += d * (h * d - ws.kf_b[6 * k + r]);
        }
    }
    for (j, &st) in ws.lm_state.iter().enumerate() {
        if st != LM_FREE {
            continue;
        }
        for r in 0..3 {
            let d = ws.lm_step[3 * j + r];
            let h = damping(ws.lm_v[9 * j + 4 * r], lambda);
            s += d * (h * d - ws.lm_g[3 * j + r]);
        }
    }
    0.5 * s
}

/// Largest step component.
fn max_step(ws: &Workspace<'_>) -> f64 {
    ws.kf_step
        .iter()
        .chain(ws.lm_step.iter())
        .fold(0.0_f64, |m, v| m.max(v.abs()))
}

/// Saves the state, then applies `T ← T·exp(δ)` and `X ← X + δ`.
pub(crate) fn apply_step(problem: &mut LocalBaProblem<'_>, ws: &mut Workspace<'_>) {
    for (k, kf) in problem.keyframes.iter_mut().enumerate() {
        write_pose(
            &mut ws.kf_backup[POSE_REALS * k..POSE_REALS * (k + 1)],
            &kf.T_world_rig,
        );
        if ws.kf_free[k] != NOT_FREE {
            let d = Vector6::from_column_slice(&ws.kf_step[6 * k..6 * k + 6]);
            kf.T_world_rig = renormalised(&(kf.T_world_rig * Se3::exp(&d)));
        }
    }
    for (j, lm) in problem.landmarks.iter_mut().enumerate() {
        ws.lm_backup[3 * j..3 * j + 3].copy_from_slice(lm.position_world.as_slice());
        if ws.lm_state[j] == LM_FREE {
            lm.position_world += Vector3::from_column_slice(&ws.lm_step[3 * j..3 * j + 3]);
        }
    }
}

/// Puts back the state saved by [`apply_step`].
pub(crate) fn restore(problem: &mut LocalBaProblem<'_>, ws: &Workspace<'_>) {
    for (k, kf) in problem.keyframes.iter_mut().enumerate() {
        kf.T_world_rig = read_pose(&ws.kf_backup[POSE_REALS * k..POSE_REALS * (k + 1)]);
    }
    for (j, lm) in problem.landmarks.iter_mut().enumerate() {
        lm.position_world = Vector3::from_column_slice(&ws.lm_backup[3 * j..3 * j + 3]);
    }
}

/// The loop: solve, try, accept or reject, until a stop criterion holds.
fn run_levenberg_marquardt(
    problem: &mut LocalBaProblem<'_>,
    options: &LocalBaOptions,
    ws: &mut Workspace<'_>,
    setup: &Setup,
    report: &mut LocalBaReport,
) {
    let mut lambda = options.initial_lambda;
    let mut nu = 2.0;
    let mut cost = linearise_all(problem, options, ws);
    report.initial_cost = cost;
    report.termination = loop {
        if max_gradient(ws) <= options.gradient_tolerance {
            break Termination::GradientConverged;
        }
        if report.iterations >= options.max_iterations {
            break Termination::MaxIterations;
        }
        report.iterations += 1;
        let accepted = if compute_step(ws, setup.free_keyframes, lambda) {
            if max_step(ws) <= options.step_tolerance {
                break Termination::StepConverged;
            }
            let predicted = predicted_reduction(ws, lambda);
            apply_step(problem, ws);
            let new_cost = evaluate_cost(problem, options, ws, setup.active);
            if new_cost < cost && predicted > 0.0 {
                let rho = (cost - new_cost) / predicted;
                let t = 2.0 * rho - 1.0;
                lambda = (lambda * (1.0 / 3.0_f64).max(1.0 - t * t * t)).max(MIN_LAMBDA);
                nu = 2.0;
                report.accepted_steps += 1;
                let decrease = cost - new_cost;
                let old = cost;
                cost = new_cost;
                if decrease <= options.function_tolerance * old {
                    break Termination::CostConverged;
                }
                if report.iterations < options.max_iterations {
                    cost = linearise_all(problem, options, ws);
                }
                true
            } else {
                restore(problem, ws);
                false
            }
        } else {
            false
        };
        if !accepted {
            lambda *= nu;
            nu *= 2.0;
            if lambda > MAX_LAMBDA {
                break Termination::DampingLimit;
            }
        }
    };
    report.final_cost = cost;
}

/// Flags every observation whose angle to its landmark at the final state
/// exceeds the outlier angle; returns how many.
fn flag_outliers(
    problem: &mut LocalBaProblem<'_>,
    options: &LocalBaOptions,
    ws: &mut Workspace<'_>,
) -> usize {
    update_pairs(problem, ws);
    let observations = problem.observations;
    let mut count = 0;
    for (i, o) in observations.iter().enumerate() {
        let cw = pair(problem, ws, o.keyframe, o.camera);
        let p = cw.apply(&problem.landmarks[o.landmark].position_world);
        let angle = libm::atan2(o.bearing.cross(&p).norm(), o.bearing.dot(&p));
        let out = !(angle <= options.outlier_angle) || !(o.bearing.dot(&p) > 0.0);
        problem.outliers[i] = out;
        count += usize::from(out);
    }
    count
}
