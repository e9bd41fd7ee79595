//! Online refinement of the rig's camera → rig extrinsics over adjusted
//! windows (ROVO's back end).
//!
//! After local BA has refined the window's keyframe poses and landmarks,
//! the cameras' `T_rig_cam` are refined jointly with the landmarks and,
//! optionally, the free keyframes' poses (ROVO's local BA with the
//! extrinsics as variables):
//! robust Gauss–Newton on the bearing residuals, each landmark eliminated by
//! its Schur complement ([`landmark`]), so the system left is `6·(K + C)`
//! square for `K` free keyframes and `C` cameras, the poses' blocks first.
//! The poses are nuisance variables here: the caller's keyframes are not
//! changed (the next local BA re-estimates them with the refined cameras).
//!
//! Why the poses move with the cameras: held, a keyframe's pose error (a
//! window's poses are only as good as the extrinsics they were adjusted
//! with) is explained by moves of the cameras, most of all of their
//! translations, which a window sees least; free, each error goes where it
//! belongs. [`ExtrinsicsRefinement::free_poses`] says whether they move:
//! off by default, since on the simulator's urban loop it measured no
//! better than holding them (`docs/vo-extrinsics.md`).
//!
//! Why the landmarks move with the cameras: most landmarks were placed by
//! the depth map along the ray of the camera that first saw them, with its
//! extrinsics as they were, and local BA holds those. Held, they agree with
//! a wrong camera by construction, and a camera's translation in particular
//! is then invisible (a landmark on its own ray moves with it). Free, a
//! landmark goes where all the cameras that see it agree, and a camera that
//! disagrees with the others moves. Each landmark keeps a weak prior about
//! its adjusted position ([`ExtrinsicsRefinement::sigma_landmark`]), which
//! also holds the ones that a window sees with no parallax; a tiny σ holds
//! the landmarks, as before this design.
//!
//! A window alone says little (a few keyframes of one street), and its
//! errors do not average out from one window to the next if each starts
//! afresh: the estimate then follows the last windows and wanders. So each
//! camera keeps a Gaussian belief, its estimate and an information matrix
//! (the caller's, started at the prior about the calibration), and a window
//! adds its observations to it: the refined cameras minimise
//! `½ Σ_c e_cᵀ Λ_c e_c + Σ ρ(|r|²)/σ²` with `e_c = log(T_before⁻¹ · T_rig_cam)`,
//! and `Λ_c` grows by the diagonal block of the window's reduced system
//! (the cameras' couplings are not kept, so the belief is that of recursive
//! least squares per camera; the windows overlap, so it is overconfident by
//! about the window's length, and the estimate is an average over windows
//! all the same). Only landmarks that two or more cameras observe in the
//! window count by default: a landmark one camera sees alone moves with that
//! camera and says nothing about it.
//! One camera may be held as the reference of the rig frame: without it a
//! common motion of all cameras, undone by the rig poses at the next local
//! BA, is held by the prior alone.
//!
//! A camera's belief grows by its block of the window's system with the
//! landmarks *and the poses* eliminated (the marginal information: the
//! trailing block of the LDLᵀ factor, `L₂₂ D₂ L₂₂ᵀ`, since the poses come
//! first).
//!
//! The camera is perturbed on the right, `T_rig_cam ← T_rig_cam · exp(δ)`,
//! `δ = [υ; ω]`: `p_cam = exp(δ)⁻¹ · p_cam ≈ p_cam − υ + [p_cam]× ω`, so
//! `∂r/∂δ = ∂r/∂p_cam · [−I | [p_cam]×]`; `∂e/∂δ ≈ I` (a window moves a
//! camera by hundredths of a degree). A pose is perturbed on the right
//! too, `T_world_rig ← T_world_rig · exp(ε)`.

mod landmark;

use super::pose_reals::{read_pose, renormalised, write_pose, POSE_REALS};
use super::problem::ScratchLen;
use super::{BaKeyframe, BaLandmark, BaObservation};
use crate::math::Se3;
use landmark::{add_block, coupling_block, Linearisation, OwnTerms, HELD};
use nalgebra::{Matrix6, Vector3, Vector6};

/// Most cameras [`refine_extrinsics`] refines in one rig.
pub const MAX_CAMERAS: usize = 8;

/// Most free keyframes [`refine_extrinsics`] refines with the cameras (a
/// landmark's blocks are the bits of a `u64`).
pub const MAX_FREE_KEYFRAMES: usize = 64 - MAX_CAMERAS;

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
    /// Standard deviation of each coordinate of a landmark about its
    /// position after local BA (metres): how far the refinement may move a
    /// landmark with the cameras. Large frees them; tiny holds them.
    pub sigma_landmark: f64,
    /// Huber scale on the residual (radians).
    pub huber_scale: f64,
    /// A camera with fewer inlier observations in the window is left as it
    /// is.
    pub min_observations: usize,
    /// Gauss–Newton iterations per window.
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
    /// refine the cameras (1 = all): a landmark one camera sees alone moves
    /// with that camera and carries no information about it.
    pub min_landmark_cameras: u32,
    /// The window's free keyframes (those not `fixed`) are refined with the
    /// cameras; `false` holds them where local BA left them. A free
    /// keyframe with fewer than [`Self::min_observations`] observations of
    /// the landmarks taken is held all the same.
    pub free_poses: bool,
}

impl Default for ExtrinsicsRefinement {
    /// A prior of 2° and 5 mm per axis about the calibration, bearings of
    /// 0.003 rad (about a pixel of the hybrid images), landmarks free within
    /// 0.5 m of where local BA left them, the local BA's Huber scale of
    /// 0.01 rad, 50 observations, 3 iterations, moves of at most 0.05° and
    /// 2 mm per window, the first camera held, a belief that forgets nothing,
    /// landmarks of two cameras or more, the poses held (freeing them
    /// measured no better on the urban loop: `docs/vo-extrinsics.md`).
    fn default() -> Self {
        Self {
            sigma_rotation: 2f64.to_radians(),
            sigma_translation: 0.005,
            sigma_bearing: 0.003,
            sigma_landmark: 0.5,
            huber_scale: 0.01,
            min_observations: 50,
            iterations: 3,
            max_step_rotation: 0.05f64.to_radians(),
            max_step_translation: 0.002,
            reference: Some(0),
            memory: 1.0,
            min_landmark_cameras: 2,
            free_poses: false,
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
    /// More cameras than [`MAX_CAMERAS`].
    TooManyCameras,
    /// More free keyframes than [`MAX_FREE_KEYFRAMES`] (with
    /// [`ExtrinsicsRefinement::free_poses`]).
    TooManyKeyframes,
    /// A scratch slice is shorter than [`extrinsics_scratch_len`] says.
    Scratch,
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
    /// Inlier observations of the refined cameras used.
    pub observations: usize,
    /// Landmarks that took part (seen by enough cameras).
    pub landmarks: usize,
    /// Largest rotation a camera moved (radians).
    pub max_rotation: f64,
    /// Largest translation a camera moved (metres).
    pub max_translation: f64,
}

/// An adjusted window as the refinement reads it (none of it changed).
#[derive(Clone, Copy, Debug)]
pub struct ExtrinsicsWindow<'a> {
    /// The keyframes' poses; those not `fixed` are refined with the cameras
    /// when [`ExtrinsicsRefinement::free_poses`] is set.
    pub keyframes: &'a [BaKeyframe],
    /// The landmarks' positions.
    pub landmarks: &'a [BaLandmark],
    /// The observations.
    pub observations: &'a [BaObservation],
    /// One flag per observation: `true` leaves it out (local BA's outliers).
    pub outliers: &'a [bool],
}

/// Scratch [`refine_extrinsics`] needs for `cameras` cameras, `keyframes`
/// keyframes, `landmarks` landmarks and `observations` observations: per
/// landmark its position (3 reals) and where its observations start; per
/// keyframe its pose (7 reals) and block; the system of `B = K + C` blocks
/// (`(6·B)²`), its right-hand side, the cameras' beliefs and one landmark's
/// couplings (`18·B`); the observations grouped by landmark. A caller may
/// lend local BA's scratch for the same window once local BA is done with
/// it, sized for the larger of the two.
pub const fn extrinsics_scratch_len(
    cameras: usize,
    keyframes: usize,
    landmarks: usize,
    observations: usize,
) -> ScratchLen {
    let blocks = cameras + keyframes;
    let n = 6 * blocks;
    ScratchLen {
        reals: 3 * landmarks + POSE_REALS * keyframes + n * n + n + 36 * cameras + 18 * blocks,
        indices: observations + landmarks + 1 + keyframes,
    }
}

/// Adds the window's observations (those not flagged in `outliers`) to the
/// cameras' beliefs: `T_rig_cam` (the estimates) and `information` (their
/// information matrices, tangent `[υ; ω]`), both updated in place, the
/// window's landmarks and free keyframes refined with the cameras (see the
/// module documentation; the window itself is not changed). A camera's
/// move is clamped to the settings' step limits. `reals` and `indices` are
/// scratch ([`extrinsics_scratch_len`]).
pub fn refine_extrinsics(
    T_rig_cam: &mut [Se3],
    information: &mut [Matrix6<f64>],
    window: &ExtrinsicsWindow<'_>,
    reals: &mut [f64],
    indices: &mut [usize],
    settings: &ExtrinsicsRefinement,
) -> Result<ExtrinsicsReport, ExtrinsicsError> {
    let ExtrinsicsWindow {
        keyframes,
        landmarks,
        observations,
        outliers,
    } = *window;
    check(T_rig_cam, information, window, settings)?;
    let (nc, nk, nl) = (T_rig_cam.len(), keyframes.len(), landmarks.len());
    let need = extrinsics_scratch_len(nc, nk, nl, observations.len());
    if reals.len() < need.reals || indices.len() < need.indices {
        return Err(ExtrinsicsError::Scratch);
    }
    let (points, rest) = reals.split_at_mut(3 * nl);
    let (poses, reals) = rest.split_at_mut(POSE_REALS * nk);
    let (order, rest) = indices.split_at_mut(observations.len());
    let (starts, rest) = rest.split_at_mut(nl + 1);
    let pose_block = &mut rest[..nk];
    group_by_landmark(observations, outliers, order, starts);
    let cameras_of = |group: &[usize]| -> u32 {
        group
            .iter()
            .fold(0, |m, &i| m | 1 << observations[i].camera)
    };
    let shared = |j: usize| {
        let group = &order[starts[j]..starts[j + 1]];
        (cameras_of(group).count_ones() >= settings.min_landmark_cameras).then_some(group)
    };

    // The cameras that move (not the reference, enough observations) and
    // the keyframes that move with them (free, enough observations).
    let mut used = [0usize; MAX_CAMERAS];
    pose_block.fill(0);
    let mut report = ExtrinsicsReport::default();
    for group in (0..nl).filter_map(shared) {
        report.landmarks += 1;
        for &i in group {
            used[observations[i].camera] += 1;
            pose_block[observations[i].keyframe] += 1;
        }
    }
    let mut moving = 0u32;
    for (c, &u) in used.iter().enumerate().take(nc) {
        if settings.reference != Some(c) && u >= settings.min_observations {
            moving |= 1 << c;
            report.cameras += 1;
            report.observations += u;
        }
    }
    if moving == 0 {
        return Ok(ExtrinsicsReport::default());
    }
    let mut nf = 0;
    for (b, kf) in pose_block.iter_mut().zip(keyframes) {
        let free = settings.free_poses && !kf.fixed && *b >= settings.min_observations;
        *b = if free { nf } else { HELD };
        nf += usize::from(free);
    }
    if nf > MAX_FREE_KEYFRAMES {
        return Err(ExtrinsicsError::TooManyKeyframes);
    }
    let is_moving = |c: &usize| moving & (1 << c) != 0;
    let blocks = nf + nc;
    let n = 6 * blocks;
    let (system, rest) = reals.split_at_mut(n * n);
    let (rhs, rest) = rest.split_at_mut(n);
    let (beliefs, rest) = rest.split_at_mut(36 * nc);
    let coupling = &mut rest[..18 * blocks];

    let before: [Se3; MAX_CAMERAS] =
        core::array::from_fn(|c| T_rig_cam.get(c).copied().unwrap_or_else(Se3::identity));
    for (c, b) in beliefs.chunks_exact_mut(36).enumerate() {
        b.copy_from_slice((information[c] * settings.memory).as_slice());
    }
    for (p, l) in points.chunks_exact_mut(3).zip(landmarks) {
        p.copy_from_slice(l.position_world.as_slice());
    }
    for (p, kf) in poses.chunks_exact_mut(POSE_REALS).zip(keyframes) {
        write_pose(p, &kf.T_world_rig);
    }
    let w_landmark = 1.0 / (settings.sigma_landmark * settings.sigma_landmark);
    let point = |points: &[f64], j: usize| Vector3::from_column_slice(&points[3 * j..3 * j + 3]);

    for _ in 0..settings.iterations {
        // The cameras' beliefs, then every shared landmark's observations
        // with the landmark eliminated.
        system.fill(0.0);
        rhs.fill(0.0);
        for c in 0..nc {
            let b = nf + c;
            if is_moving(&c) {
                let belief = Matrix6::from_column_slice(&beliefs[36 * c..36 * c + 36]);
                let e = before[c].inverse().compose(&T_rig_cam[c]).log();
                add_block(system, n, b, b, &belief);
                rhs[6 * b..6 * b + 6].copy_from_slice((belief * e).as_slice());
            } else {
                add_block(system, n, b, b, &Matrix6::identity());
            }
        }
        let lin = Linearisation {
            poses,
            pose_block,
            observations,
            T_rig_cam,
            moving,
            first_camera: nf,
            w_bearing: 1.0 / (settings.sigma_bearing * settings.sigma_bearing),
            huber_scale: settings.huber_scale,
            w_landmark,
        };
        for (j, landmark) in landmarks.iter().enumerate() {
            let Some(group) = shared(j) else { continue };
            let terms = OwnTerms {
                system: &mut *system,
                rhs: &mut *rhs,
            };
            let X = point(points, j);
            lin.landmark(
                group,
                &X,
                &landmark.position_world,
                blocks,
                coupling,
                Some(terms),
            );
        }
        if super::ldlt_factor(system, n).is_err() {
            break;
        }
        for c in (0..nc).filter(is_moving) {
            information[c] = marginal_block(system, n, nf + c, 6 * nf);
        }
        for g in rhs.iter_mut() {
            *g = -*g;
        }
        if super::ldlt_solve(system, n, rhs).is_err() || !rhs.iter().all(|v| v.is_finite()) {
            break;
        }
        // The landmarks' steps (back-substitution, at the blocks before
        // their step), then the poses' and the cameras'.
        for (j, landmark) in landmarks.iter().enumerate() {
            let Some(group) = shared(j) else { continue };
            let X = point(points, j);
            let Some(lb) =
                lin.landmark(group, &X, &landmark.position_world, blocks, coupling, None)
            else {
                continue;
            };
            let mut g = lb.gradient;
            for b in (0..blocks).filter(|b| lb.blocks & (1 << b) != 0) {
                g += coupling_block(coupling, b)
                    * Vector6::from_column_slice(&rhs[6 * b..6 * b + 6]);
            }
            let step = -(lb.v_inverse * g);
            for (p, s) in points[3 * j..3 * j + 3].iter_mut().zip(step.iter()) {
                *p += s;
            }
        }
        for (k, &b) in pose_block.iter().enumerate().filter(|(_, &b)| b != HELD) {
            let step = Vector6::from_column_slice(&rhs[6 * b..6 * b + 6]);
            let pose = &mut poses[POSE_REALS * k..POSE_REALS * (k + 1)];
            let moved = renormalised(&read_pose(pose).compose(&Se3::exp(&step)));
            write_pose(pose, &moved);
        }
        for c in (0..nc).filter(is_moving) {
            let b = nf + c;
            let step = Vector6::from_column_slice(&rhs[6 * b..6 * b + 6]);
            T_rig_cam[c] = renormalised(&T_rig_cam[c].compose(&Se3::exp(&step)));
        }
    }
    for c in (0..nc).filter(is_moving) {
        let moved = clamp_move(&before[c], &T_rig_cam[c], settings);
        let m = before[c].inverse().compose(&moved).log();
        report.max_translation = report.max_translation.max(m.fixed_rows::<3>(0).norm());
        report.max_rotation = report.max_rotation.max(m.fixed_rows::<3>(3).norm());
        T_rig_cam[c] = moved;
    }
    Ok(report)
}

/// Block `b` (6 × 6) of the Schur complement of the system's first `lead`
/// rows and columns, from its LDLᵀ `factor` (`n` square, row-major): the
/// trailing part of the factor is that complement's own, `L₂₂ D₂ L₂₂ᵀ`.
fn marginal_block(factor: &[f64], n: usize, b: usize, lead: usize) -> Matrix6<f64> {
    let l = |i: usize, k: usize| match i.cmp(&k) {
        core::cmp::Ordering::Greater => factor[i * n + k],
        core::cmp::Ordering::Equal => 1.0,
        core::cmp::Ordering::Less => 0.0,
    };
    Matrix6::from_fn(|r, s| {
        let (i, j) = (6 * b + r, 6 * b + s);
        (lead..=i.min(j))
            .map(|k| l(i, k) * factor[k * n + k] * l(j, k))
            .sum()
    })
}

/// The checks of [`refine_extrinsics`] on its settings and input.
fn check(
    T_rig_cam: &[Se3],
    information: &[Matrix6<f64>],
    window: &ExtrinsicsWindow<'_>,
    settings: &ExtrinsicsRefinement,
) -> Result<(), ExtrinsicsError> {
    let positive = |x: f64| x > 0.0 && x.is_finite();
    if !(positive(settings.sigma_rotation)
        && positive(settings.sigma_translation)
        && positive(settings.sigma_bearing)
        && positive(settings.sigma_landmark)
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
    if T_rig_cam.len() > MAX_CAMERAS {
        return Err(ExtrinsicsError::TooManyCameras);
    }
    if window.outliers.len() != window.observations.len() {
        return Err(ExtrinsicsError::OutlierFlagsLength);
    }
    for (observation, o) in window.observations.iter().enumerate() {
        if o.keyframe >= window.keyframes.len()
            || o.camera >= T_rig_cam.len()
            || o.landmark >= window.landmarks.len()
        {
            return Err(ExtrinsicsError::Index { observation });
        }
    }
    Ok(())
}

/// Counting sort of the inlier observations by landmark: landmark `j`'s
/// are `order[starts[j]..starts[j + 1]]` (`starts` has one entry more than
/// there are landmarks).
fn group_by_landmark(
    observations: &[BaObservation],
    outliers: &[bool],
    order: &mut [usize],
    starts: &mut [usize],
) {
    starts.fill(0);
    let inliers = || observations.iter().zip(outliers).filter(|(_, &out)| !out);
    for (o, _) in inliers() {
        starts[o.landmark + 1] += 1;
    }
    for j in 1..starts.len() {
        starts[j] += starts[j - 1];
    }
    // `starts[j]` is where landmark j's next observation goes; it ends at
    // the next landmark's start and is shifted back below.
    for (i, (o, _)) in observations
        .iter()
        .zip(outliers)
        .enumerate()
        .filter(|(_, (_, &out))| !out)
    {
        order[starts[o.landmark]] = i;
        starts[o.landmark] += 1;
    }
    for j in (1..starts.len()).rev() {
        starts[j] = starts[j - 1];
    }
    starts[0] = 0;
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

#[cfg(test)]
mod tests;
