//! Pose-only bundle adjustment of the rig: the landmarks are fixed, the six
//! degrees of freedom of `T_world_rig` are refined against the bearings of
//! all cameras.
//!
//! Each correspondence contributes the tangent-plane residual
//! [`bearing_residual`] of its bearing (`|r| = sin` of the angular error,
//! valid over the whole fisheye view), robustified by a [`RobustKernel`]
//! whose scale is in the same unit (radians, to first order). The solver is
//! Levenberg–Marquardt (Marquardt's diagonal scaling) with the **right**
//! perturbation `T_world_rig ← T_world_rig · Se3::exp(δ)`, `δ = [υ; ω]` in
//! the rig frame, and iteratively reweighted normal equations.
//!
//! As in ORB-SLAM's pose optimisation, the solve runs in rounds: after each
//! round every correspondence (excluded ones included) is classified by its
//! angle against [`PoseBaParams::inlier_threshold`], and the next round
//! uses only the inliers, so a correspondence wrongly dropped early can
//! come back. The rounds stop early when a converged round leaves the
//! inlier set unchanged. The last classification is the output.

use super::{bearing_residual, tangent_basis, Correspondence};
use crate::math::{NormalEquations, Se3};
use nalgebra::{Matrix2x6, Matrix3, Vector2, Vector3};

/// A robust loss `ρ(s)` of the squared residual `s = |r|²`, with `scale`
/// the residual (radians, ≈ sine of the angle) where it leaves the square.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum RobustKernel {
    /// No robustness: `ρ(s) = s`.
    Squared,
    /// Huber: quadratic below `scale`, linear above (convex: converges from
    /// far; ORB-SLAM's choice).
    Huber {
        /// Residual where the loss turns linear (radians).
        scale: f64,
    },
    /// Cauchy: `ρ(s) = k² ln(1 + s/k²)` (redescending: outliers weigh
    /// almost nothing, but the cost is not convex).
    Cauchy {
        /// Residual where the weight has halved (radians).
        scale: f64,
    },
}

impl RobustKernel {
    /// `ρ(s)` for the squared residual `s`.
    pub fn loss(&self, s: f64) -> f64 {
        match *self {
            Self::Squared => s,
            Self::Huber { scale } => {
                let k2 = scale * scale;
                if s <= k2 {
                    s
                } else {
                    2.0 * scale * libm::sqrt(s) - k2
                }
            }
            Self::Cauchy { scale } => {
                let k2 = scale * scale;
                k2 * libm::log1p(s / k2)
            }
        }
    }

    /// The weight `ρ'(s)` of the reweighted normal equations.
    pub fn weight(&self, s: f64) -> f64 {
        match *self {
            Self::Squared => 1.0,
            Self::Huber { scale } => {
                if s <= scale * scale {
                    1.0
                } else {
                    scale / libm::sqrt(s)
                }
            }
            Self::Cauchy { scale } => 1.0 / (1.0 + s / (scale * scale)),
        }
    }

    fn is_valid(&self) -> bool {
        match *self {
            Self::Squared => true,
            Self::Huber { scale } | Self::Cauchy { scale } => scale > 0.0 && scale.is_finite(),
        }
    }
}

/// Settings of [`refine_rig_pose`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PoseBaParams {
    /// The robust loss of every residual.
    pub kernel: RobustKernel,
    /// Angle (radians, in `(0, π/2)`) above which a correspondence is an
    /// outlier after a round.
    pub inlier_threshold: f64,
    /// Rounds of optimise-then-classify (≥ 1; ORB-SLAM: 4).
    pub rounds: u32,
    /// Levenberg–Marquardt iterations per round at most (≥ 1).
    pub iterations_per_round: u32,
    /// Start from the inliers marked in the flag slice (e.g. RANSAC's)
    /// instead of from every correspondence.
    pub start_from_flags: bool,
}

impl Default for PoseBaParams {
    /// Huber at 0.5°, outliers beyond 1°, 4 rounds of at most 10
    /// iterations, starting from every correspondence.
    fn default() -> Self {
        Self {
            kernel: RobustKernel::Huber {
                scale: 0.5f64.to_radians(),
            },
            inlier_threshold: 1f64.to_radians(),
            rounds: 4,
            iterations_per_round: 10,
            start_from_flags: false,
        }
    }
}

/// Why [`refine_rig_pose`] gave no pose.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum PoseBaError {
    /// The flag slice is shorter than the correspondences.
    FlagsTooShort {
        /// Flags needed (one per correspondence).
        needed: usize,
        /// Length of the slice given.
        have: usize,
    },
    /// A correspondence names a camera the rig does not have.
    CameraOutOfRange {
        /// The offending camera index.
        camera: usize,
        /// Number of cameras in the rig.
        cameras: usize,
    },
    /// A parameter is out of range, or the initial pose is not finite.
    InvalidParameters,
    /// Fewer than three usable correspondences at the start (the pose has
    /// six degrees of freedom, each bearing constrains two).
    TooFewCorrespondences {
        /// Usable correspondences (finite, in front of their camera).
        have: usize,
    },
    /// The normal equations could not be solved even with strong damping
    /// (the correspondences do not constrain all six degrees of freedom).
    Degenerate,
}

/// The refined pose and how it was reached.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PoseBaResult<const N: usize> {
    /// The refined rig pose (rig → world).
    pub T_world_rig: Se3,
    /// Levenberg–Marquardt iterations over all rounds (rejected steps count).
    pub iterations: u32,
    /// Rounds run: fewer than asked when a converged round left the inlier
    /// set unchanged (the next would repeat it) or left under three inliers.
    pub rounds: u32,
    /// Robust cost `½ Σ ρ(|r|²)` of the first round's correspondences at the
    /// initial pose.
    pub initial_cost: f64,
    /// Robust cost of the last round's correspondences at the final pose.
    pub final_cost: f64,
    /// Root mean square angle (radians, as |r| = sine) of the final inliers.
    pub rms_inlier_error: f64,
    /// Inliers after the last round.
    pub inliers: usize,
    /// Inliers of each camera after the last round.
    pub inliers_per_camera: [usize; N],
}

/// A rig pose prepared for evaluating many correspondences: the transforms
/// rig ← world and camera ← world of every camera as rotation matrices.
struct PreparedPose<const N: usize> {
    r_rig_world: Matrix3<f64>,
    t_rig_world: Vector3<f64>,
    r_cam_rig: [Matrix3<f64>; N],
    t_cam_rig: [Vector3<f64>; N],
    r_cam_world: [Matrix3<f64>; N],
    t_cam_world: [Vector3<f64>; N],
}

impl<const N: usize> PreparedPose<N> {
    fn new(T_cam_rig: &[Se3; N], T_world_rig: &Se3) -> Self {
        let T_rig_world = T_world_rig.inverse();
        let T_cam_world: [Se3; N] = core::array::from_fn(|k| T_cam_rig[k].compose(&T_rig_world));
        Self {
            r_rig_world: T_rig_world.rotation.matrix(),
            t_rig_world: T_rig_world.translation,
            r_cam_rig: core::array::from_fn(|k| T_cam_rig[k].rotation.matrix()),
            t_cam_rig: core::array::from_fn(|k| T_cam_rig[k].translation),
            r_cam_world: core::array::from_fn(|k| T_cam_world[k].rotation.matrix()),
            t_cam_world: core::array::from_fn(|k| T_cam_world[k].translation),
        }
    }

    /// `|r|²` of one correspondence (camera index checked by the caller):
    /// `|b × p|² / |p|²`, the squared norm of [`bearing_residual`] for a unit
    /// bearing, without its basis; `None` when the point is 90° or more
    /// from the bearing, at the camera centre, or not finite.
    fn squared_residual(&self, c: &Correspondence) -> Option<f64> {
        let p = self.r_cam_world[c.camera] * c.point + self.t_cam_world[c.camera];
        let n2 = p.norm_squared();
        if !(c.bearing.dot(&p) > 0.0) || !(n2 > 0.0) {
            return None;
        }
        let s = c.bearing.cross(&p).norm_squared() / n2;
        s.is_finite().then_some(s)
    }

    /// Residual [`bearing_residual`] and its Jacobian with respect to the
    /// right perturbation of `T_world_rig`; `None` as for
    /// [`PreparedPose::squared_residual`] or when a value is not finite.
    fn residual_and_jacobian(&self, c: &Correspondence) -> Option<(Vector2<f64>, Matrix2x6<f64>)> {
        let k = c.camera;
        let p_rig = self.r_rig_world * c.point + self.t_rig_world;
        let p_cam = self.r_cam_rig[k] * p_rig + self.t_cam_rig[k];
        let basis = tangent_basis(&c.bearing);
        let (r, dr_dp) = bearing_residual(&basis, &c.bearing, &p_cam)?;
        // p_rig(δ) = exp(−δ) · p_rig ≈ p_rig − υ + [p_rig]× ω, so
        // ∂r/∂δ = A · [−I | [p_rig]×] with A = ∂r/∂p_cam · R_cam_rig; a row
        // aᵀ of A gives aᵀ [p_rig]× = (a × p_rig)ᵀ.
        let a = dr_dp * self.r_cam_rig[k];
        let mut jac = Matrix2x6::zeros();
        for row in 0..2 {
            let ar = Vector3::new(a[(row, 0)], a[(row, 1)], a[(row, 2)]);
            let rot = ar.cross(&p_rig);
            for j in 0..3 {
                jac[(row, j)] = -ar[j];
                jac[(row, 3 + j)] = rot[j];
            }
        }
        if r.iter().chain(jac.iter()).all(|v| v.is_finite()) {
            Some((r, jac))
        } else {
            None
        }
    }
}

/// Robust cost `½ Σ ρ(|r|²)` over the active correspondences; an invalid
/// residual (behind the camera) costs `ρ(1)`, the loss of a 90° error, so
/// the cost stays comparable between poses.
fn cost<const N: usize>(
    correspondences: &[Correspondence],
    active: &[bool],
    pose: &PreparedPose<N>,
    kernel: &RobustKernel,
) -> f64 {
    let mut total = 0.0;
    for (c, _) in correspondences.iter().zip(active).filter(|(_, &a)| a) {
        total += 0.5 * kernel.loss(pose.squared_residual(c).unwrap_or(1.0));
    }
    total
}

/// Refines `T_world_rig` from `initial` by robust pose-only bundle
/// adjustment over the correspondences of all cameras (see the module
/// documentation). `T_rig_cam` are the cameras' cam→rig poses.
///
/// `inlier_flags` (at least one per correspondence) is the working set
/// between rounds and holds the final inliers on return; it is read first
/// when [`PoseBaParams::start_from_flags`] is set. Nothing is allocated.
pub fn refine_rig_pose<const N: usize>(
    correspondences: &[Correspondence],
    T_rig_cam: &[Se3; N],
    initial: &Se3,
    params: &PoseBaParams,
    inlier_flags: &mut [bool],
) -> Result<PoseBaResult<N>, PoseBaError> {
    let threshold_ok =
        params.inlier_threshold > 0.0 && params.inlier_threshold < core::f64::consts::FRAC_PI_2;
    let pose_ok = initial
        .translation
        .iter()
        .chain(initial.rotation.quaternion().coords.iter())
        .all(|v| v.is_finite());
    if !threshold_ok
        || !params.kernel.is_valid()
        || params.rounds == 0
        || params.iterations_per_round == 0
        || !pose_ok
    {
        return Err(PoseBaError::InvalidParameters);
    }
    let n = correspondences.len();
    if inlier_flags.len() < n {
        return Err(PoseBaError::FlagsTooShort {
            needed: n,
            have: inlier_flags.len(),
        });
    }
    if let Some(c) = correspondences.iter().find(|c| c.camera >= N) {
        return Err(PoseBaError::CameraOutOfRange {
            camera: c.camera,
            cameras: N,
        });
    }
    let flags = &mut inlier_flags[..n];
    if !params.start_from_flags {
        flags.fill(true);
    }
    let T_cam_rig: [Se3; N] = core::array::from_fn(|k| T_rig_cam[k].inverse());
    let kernel = params.kernel;
    let usable = {
        let prepared = PreparedPose::new(&T_cam_rig, initial);
        correspondences
            .iter()
            .zip(flags.iter())
            .filter(|(c, &a)| a && prepared.squared_residual(c).is_some())
            .count()
    };
    if usable < 3 {
        return Err(PoseBaError::TooFewCorrespondences { have: usable });
    }
    let sin_t = libm::sin(params.inlier_threshold);
    let sin2_threshold = sin_t * sin_t;

    let mut pose = *initial;
    let initial_cost = cost(
        correspondences,
        flags,
        &PreparedPose::new(&T_cam_rig, &pose),
        &kernel,
    );
    let mut final_cost = initial_cost;
    let mut iterations = 0u32;
    let mut rounds = 0u32;
    for round in 0..params.rounds {
        rounds += 1;
        let mut current = cost(
            correspondences,
            flags,
            &PreparedPose::new(&T_cam_rig, &pose),
            &kernel,
        );
        let mut lambda = 1e-4;
        let mut it = 0;
        let mut converged = false;
        while it < params.iterations_per_round && !converged {
            let prepared = PreparedPose::new(&T_cam_rig, &pose);
            let mut ne = NormalEquations::<6>::new();
            for (c, _) in correspondences.iter().zip(flags.iter()).filter(|(_, &a)| a) {
                if let Some((r, jac)) = prepared.residual_and_jacobian(c) {
                    ne.add(&jac, &r, kernel.weight(r.norm_squared()));
                }
            }
            if ne.count < 3 {
                break;
            }
            // Raise the damping until a step lowers the cost; every try is
            // an iteration.
            let mut accepted = false;
            let mut solved = false;
            while it < params.iterations_per_round && lambda <= 1e8 {
                it += 1;
                iterations += 1;
                if let Ok(step) = ne.levenberg_marquardt_step(lambda) {
                    solved = true;
                    let candidate = pose.compose(&Se3::exp(&step));
                    let c_new = cost(
                        correspondences,
                        flags,
                        &PreparedPose::new(&T_cam_rig, &candidate),
                        &kernel,
                    );
                    if c_new <= current {
                        converged = step.norm() < 1e-10 || current - c_new <= 1e-10 * current;
                        pose = candidate;
                        current = c_new;
                        lambda = (lambda / 3.0).max(1e-9);
                        accepted = true;
                        break;
                    }
                }
                lambda *= 4.0;
            }
            if !solved && round == 0 && iterations == it {
                // Not even the first linearisation could be solved.
                return Err(PoseBaError::Degenerate);
            }
            if !accepted {
                // No step lowers the cost: a minimum, to the damping's reach.
                converged = true;
                break;
            }
        }
        let converged_round = converged;
        final_cost = current;
        // Classify every correspondence at the new pose.
        let prepared = PreparedPose::new(&T_cam_rig, &pose);
        let mut inliers = 0;
        let mut changed = false;
        for (c, f) in correspondences.iter().zip(flags.iter_mut()) {
            let inlier = matches!(
                prepared.squared_residual(c),
                Some(s) if s <= sin2_threshold
            );
            changed |= inlier != *f;
            *f = inlier;
            inliers += usize::from(inlier);
        }
        // The same set again would give the same optimum: done.
        if inliers < 3 || (!changed && converged_round) {
            break;
        }
    }
    let prepared = PreparedPose::new(&T_cam_rig, &pose);
    let mut inliers_per_camera = [0usize; N];
    let mut sum_sq = 0.0;
    for (c, _) in correspondences.iter().zip(flags.iter()).filter(|(_, &f)| f) {
        inliers_per_camera[c.camera] += 1;
        sum_sq += prepared.squared_residual(c).unwrap_or(0.0);
    }
    let inliers: usize = inliers_per_camera.iter().sum();
    Ok(PoseBaResult {
        T_world_rig: pose,
        iterations,
        rounds,
        initial_cost,
        final_cost,
        rms_inlier_error: if inliers > 0 {
            libm::sqrt(sum_sq / inliers as f64)
        } else {
            0.0
        },
        inliers,
        inliers_per_camera,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::{Rng, So3};
    use crate::vo::ransac::tests::{
        bearing_in_cone, four_camera_rig, noisy, pose_error, random_rig_pose, scene,
    };
    use nalgebra::Vector3;
    use nalgebra::Vector6;

    const EMPTY: Correspondence = Correspondence {
        camera: 0,
        bearing: Vector3::new(0.0, 0.0, 1.0),
        point: Vector3::new(0.0, 0.0, 0.0),
    };

    /// `truth` perturbed by `angle` radians about a random axis and `shift`
    /// metres in a random direction.
    fn perturbed(rng: &mut Rng, truth: &Se3, angle: f64, shift: f64) -> Se3 {
        let axis = Vector3::new(rng.normal(), rng.normal(), rng.normal()).normalize();
        let dir = Vector3::new(rng.normal(), rng.normal(), rng.normal()).normalize();
        Se3::new(
            So3::exp(&(axis * angle)).compose(&truth.rotation),
            truth.translation + dir * shift,
        )
    }

    #[test]
    fn jacobian_matches_finite_differences() {
        let rig = four_camera_rig();
        let mut rng = Rng::new(41);
        let T = random_rig_pose(&mut rng);
        let T_cam_rig: [Se3; 4] = core::array::from_fn(|k| rig[k].inverse());
        let mut checked = 0;
        for (k, T_rig_cam) in rig.iter().enumerate() {
            let T_world_cam = T.compose(T_rig_cam);
            for _ in 0..25 {
                let b = bearing_in_cone(&mut rng, 110f64.to_radians());
                let point = T_world_cam.transform_point(&(b * rng.uniform(1.0, 30.0)));
                // The bearing off its point by a few degrees: a non-zero residual.
                let c = Correspondence {
                    camera: k,
                    bearing: noisy(&mut rng, &b, 0.05),
                    point,
                };
                let Some((r0, jac)) = PreparedPose::new(&T_cam_rig, &T).residual_and_jacobian(&c)
                else {
                    continue;
                };
                // The basis-free squared residual is |r|².
                let s = PreparedPose::new(&T_cam_rig, &T)
                    .squared_residual(&c)
                    .unwrap();
                assert!((s - r0.norm_squared()).abs() <= 1e-15);
                let h = 1e-6;
                for j in 0..6 {
                    let mut d = Vector6::zeros();
                    d[j] = h;
                    let r = |d: &Vector6<f64>| {
                        let Tp = T.compose(&Se3::exp(d));
                        PreparedPose::new(&T_cam_rig, &Tp)
                            .residual_and_jacobian(&c)
                            .unwrap()
                            .0
                    };
                    let fd = (r(&d) - r(&(-d))) / (2.0 * h);
                    let err = (fd - jac.column(j)).norm();
                    assert!(
                        err <= 1e-7 * (1.0 + fd.norm()),
                        "camera {k} column {j}: {err:e}"
                    );
                }
                checked += 1;
            }
        }
        assert!(checked >= 90);
    }

    #[test]
    fn kernels_weights_are_the_derivatives_of_their_losses() {
        for kernel in [
            RobustKernel::Squared,
            RobustKernel::Huber { scale: 0.01 },
            RobustKernel::Cauchy { scale: 0.01 },
        ] {
            for s in [1e-6, 5e-5, 1e-4, 2e-4, 1e-2, 0.5] {
                let h = s * 1e-6;
                let fd = (kernel.loss(s + h) - kernel.loss(s - h)) / (2.0 * h);
                assert!((fd - kernel.weight(s)).abs() < 1e-6, "{kernel:?} at {s}");
            }
            assert_eq!(kernel.loss(0.0), 0.0);
        }
    }

    #[test]
    fn converges_from_5_degrees_and_half_a_metre_with_noise_and_outliers() {
        let rig = four_camera_rig();
        let mut rng = Rng::new(43);
        let mut corr = [EMPTY; 4 * 100];
        let mut truth = [false; 4 * 100];
        let mut flags = [false; 4 * 100];
        let params = PoseBaParams::default();
        for trial in 0..30 {
            let T_true = random_rig_pose(&mut rng);
            let n = scene(&mut rng, &T_true, 100, 1e-3, 0.2, &mut corr, &mut truth);
            let start = perturbed(&mut rng, &T_true, 5f64.to_radians(), 0.5);
            let res = refine_rig_pose(&corr[..n], &rig, &start, &params, &mut flags).unwrap();
            let (dr, dt) = pose_error(&res.T_world_rig, &T_true);
            assert!(
                dr < 0.03f64.to_radians() && dt < 0.01,
                "trial {trial}: {:.4}°, {dt:.4} m after {} iterations",
                dr.to_degrees(),
                res.iterations
            );
            let true_inliers = truth[..n].iter().filter(|&&t| t).count();
            let found = (0..n).filter(|&i| flags[i] && truth[i]).count();
            let false_pos = (0..n).filter(|&i| flags[i] && !truth[i]).count();
            assert!(found as f64 >= 0.98 * true_inliers as f64, "trial {trial}");
            assert!(false_pos as f64 <= 0.01 * n as f64, "trial {trial}");
            assert_eq!(res.inliers, flags[..n].iter().filter(|&&f| f).count());
            assert!(res.final_cost < res.initial_cost);
            assert!(res.rms_inlier_error < 2e-3);
            assert!(res.rounds >= 2 && res.rounds <= 4);
        }
    }

    #[test]
    fn ransac_then_refinement_reaches_the_noise_floor() {
        use crate::vo::{ransac_rig_pose, RansacParams};
        let rig = four_camera_rig();
        let mut rng = Rng::new(67);
        let mut corr = [EMPTY; 4 * 150];
        let mut truth = [false; 4 * 150];
        let mut flags = [false; 4 * 150];
        let ransac = RansacParams {
            threshold: 0.01,
            ..RansacParams::default()
        };
        let params = PoseBaParams {
            start_from_flags: true,
            ..PoseBaParams::default()
        };
        for trial in 0..10 {
            let T_true = random_rig_pose(&mut rng);
            let n = scene(&mut rng, &T_true, 150, 1e-3, 0.5, &mut corr, &mut truth);
            let est = ransac_rig_pose(&corr[..n], &rig, &ransac, &mut rng, &mut flags).unwrap();
            let res =
                refine_rig_pose(&corr[..n], &rig, &est.T_world_rig, &params, &mut flags).unwrap();
            let (dr0, dt0) = pose_error(&est.T_world_rig, &T_true);
            let (dr, dt) = pose_error(&res.T_world_rig, &T_true);
            assert!(
                dr < 0.02f64.to_radians() && dt < 0.005,
                "trial {trial}: {dr} rad {dt} m"
            );
            assert!(
                dr + dt < dr0 + dt0,
                "trial {trial}: refinement made it worse"
            );
        }
    }

    #[test]
    fn cauchy_kernel_converges_too() {
        let rig = four_camera_rig();
        let mut rng = Rng::new(47);
        let mut corr = [EMPTY; 4 * 100];
        let mut truth = [false; 4 * 100];
        let mut flags = [false; 4 * 100];
        let params = PoseBaParams {
            kernel: RobustKernel::Cauchy {
                scale: 2f64.to_radians(),
            },
            ..PoseBaParams::default()
        };
        for trial in 0..10 {
            let T_true = random_rig_pose(&mut rng);
            let n = scene(&mut rng, &T_true, 100, 1e-3, 0.2, &mut corr, &mut truth);
            let start = perturbed(&mut rng, &T_true, 5f64.to_radians(), 0.5);
            let res = refine_rig_pose(&corr[..n], &rig, &start, &params, &mut flags).unwrap();
            let (dr, dt) = pose_error(&res.T_world_rig, &T_true);
            assert!(
                dr < 0.03f64.to_radians() && dt < 0.01,
                "trial {trial}: {dr} rad {dt} m"
            );
        }
    }

    #[test]
    fn exact_on_noise_free_data() {
        let rig = four_camera_rig();
        let mut rng = Rng::new(53);
        let mut corr = [EMPTY; 4 * 30];
        let mut truth = [false; 4 * 30];
        let mut flags = [false; 4 * 30];
        let T_true = random_rig_pose(&mut rng);
        let n = scene(&mut rng, &T_true, 30, 0.0, 0.0, &mut corr, &mut truth);
        let start = perturbed(&mut rng, &T_true, 5f64.to_radians(), 0.5);
        let params = PoseBaParams {
            kernel: RobustKernel::Squared,
            rounds: 1,
            iterations_per_round: 30,
            ..PoseBaParams::default()
        };
        let res = refine_rig_pose(&corr[..n], &rig, &start, &params, &mut flags).unwrap();
        let (dr, dt) = pose_error(&res.T_world_rig, &T_true);
        assert!(dr < 1e-9 && dt < 1e-9, "{dr:e} rad {dt:e} m");
        assert_eq!(res.inliers, n);
        assert!(res.final_cost < 1e-20);
    }

    #[test]
    fn starting_from_flags_uses_only_the_marked_correspondences() {
        let rig = four_camera_rig();
        let mut rng = Rng::new(59);
        let mut corr = [EMPTY; 4 * 50];
        let mut truth = [false; 4 * 50];
        let T_true = random_rig_pose(&mut rng);
        let n = scene(&mut rng, &T_true, 50, 1e-3, 0.6, &mut corr, &mut truth);
        let start = perturbed(&mut rng, &T_true, 2f64.to_radians(), 0.2);
        let params = PoseBaParams {
            start_from_flags: true,
            rounds: 1,
            ..PoseBaParams::default()
        };
        let mut flags = truth;
        let res = refine_rig_pose(&corr[..n], &rig, &start, &params, &mut flags).unwrap();
        // Initial cost over the true inliers only: at most that of all.
        let mut all = [true; 4 * 50];
        let res_all = refine_rig_pose(
            &corr[..n],
            &rig,
            &start,
            &PoseBaParams {
                start_from_flags: true,
                rounds: 1,
                ..PoseBaParams::default()
            },
            &mut all,
        )
        .unwrap();
        assert!(res.initial_cost < res_all.initial_cost);
        let (dr, dt) = pose_error(&res.T_world_rig, &T_true);
        assert!(dr < 0.05f64.to_radians() && dt < 0.02, "{dr} rad {dt} m");
    }

    #[test]
    fn bad_input_is_a_typed_error() {
        let rig = four_camera_rig();
        let mut flags = [false; 4];
        let p = PoseBaParams::default();
        let c = |camera: usize, x: f64| Correspondence {
            camera,
            bearing: Vector3::new(x, 0.1, 1.0).normalize(),
            point: Vector3::new(x, 0.1, 1.0) * 3.0,
        };
        let T = Se3::identity();
        assert_eq!(
            refine_rig_pose(
                &[c(0, 0.0), c(0, 0.1), c(0, 0.2)],
                &rig,
                &T,
                &p,
                &mut flags[..2]
            ),
            Err(PoseBaError::FlagsTooShort { needed: 3, have: 2 })
        );
        assert_eq!(
            refine_rig_pose(&[c(0, 0.0), c(7, 0.1)], &rig, &T, &p, &mut flags),
            Err(PoseBaError::CameraOutOfRange {
                camera: 7,
                cameras: 4
            })
        );
        assert_eq!(
            refine_rig_pose(&[c(0, 0.0), c(0, 0.1)], &rig, &T, &p, &mut flags),
            Err(PoseBaError::TooFewCorrespondences { have: 2 })
        );
        let mut nan_pose = T;
        nan_pose.translation.x = f64::NAN;
        for (bad, pose) in [
            (PoseBaParams { rounds: 0, ..p }, T),
            (
                PoseBaParams {
                    inlier_threshold: 2.0,
                    ..p
                },
                T,
            ),
            (
                PoseBaParams {
                    kernel: RobustKernel::Huber { scale: -1.0 },
                    ..p
                },
                T,
            ),
            (p, nan_pose),
        ] {
            assert_eq!(
                refine_rig_pose(
                    &[c(0, 0.0), c(0, 0.1), c(0, 0.2)],
                    &rig,
                    &T,
                    &bad,
                    &mut flags
                )
                .err()
                .or(refine_rig_pose(
                    &[c(0, 0.0), c(0, 0.1), c(0, 0.2)],
                    &rig,
                    &pose,
                    &bad,
                    &mut flags
                )
                .err()),
                Some(PoseBaError::InvalidParameters)
            );
        }
        // Non-finite correspondences are excluded, never propagated.
        let mut rng = Rng::new(61);
        let mut corr = [EMPTY; 4 * 30];
        let mut truth = [false; 4 * 30];
        let T_true = random_rig_pose(&mut rng);
        let n = scene(&mut rng, &T_true, 30, 1e-3, 0.0, &mut corr, &mut truth);
        corr[3].point.x = f64::NAN;
        corr[40].bearing.y = f64::INFINITY;
        let mut flags = [false; 4 * 30];
        let start = perturbed(&mut rng, &T_true, 3f64.to_radians(), 0.3);
        let res = refine_rig_pose(&corr[..n], &rig, &start, &p, &mut flags).unwrap();
        assert!(!flags[3] && !flags[40]);
        let (dr, dt) = pose_error(&res.T_world_rig, &T_true);
        assert!(dr < 0.1f64.to_radians() && dt < 0.02);
    }
}
