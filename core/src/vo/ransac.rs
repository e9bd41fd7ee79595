//! Multi-view P3P RANSAC: the pose of the whole rig from 2D–3D
//! correspondences of all its cameras.
//!
//! A hypothesis comes from a minimal sample of three correspondences of
//! **one** camera, solved by [`p3p`] in that camera and carried to the rig
//! by its extrinsics: `T_world_rig = (T_rig_cam · T_cam_world)⁻¹`. It is then
//! scored on the correspondences of **every** camera by angular error.
//!
//! Generalised-pose RANSAC has a known failure: a hypothesis whose inliers
//! all come from one camera (a vehicle or a wall filling one view) can beat
//! the true pose on the count. Two rules guard against it:
//! * **Sampling cycles over the cameras.** Iteration `i` samples camera
//!   `eligible[(o + i) mod E]` (the `E` cameras with at least three
//!   correspondences, `o` a random offset), so every camera seeds hypotheses
//!   and at least one full cycle always runs.
//! * **Scoring ranks by the number of supporting cameras first.** A camera
//!   supports a hypothesis when it has at least
//!   [`RansacParams::min_camera_inliers`] inliers; among hypotheses with
//!   as many supporting cameras, the lower MSAC cost wins
//!   (`Σ min(sin² e, sin² τ)`, `e` the angular error, `τ` the threshold).
//!
//! The number of iterations adapts to the best hypothesis so far: with
//! `wᶜ` the inlier ratio of camera `c`, one cycle draws no all-inlier sample
//! with probability `Πᶜ (1 − wᶜ³)`, so `⌈log(1 − p) / log Πᶜ (1 − wᶜ³)⌉`
//! cycles reach confidence `p`; bounded by [`RansacParams::max_iterations`].

use super::{p3p, Correspondence};
use crate::math::{Rng, Se3};
use nalgebra::{Matrix3, Vector3};

/// Settings of [`ransac_rig_pose`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RansacParams {
    /// Inlier threshold on the angle between a bearing and the direction to
    /// its landmark (radians, in `(0, π/2)`).
    pub threshold: f64,
    /// Probability (in `(0, 1)`) of drawing at least one all-inlier sample,
    /// from which the adaptive number of iterations follows.
    pub confidence: f64,
    /// Upper bound on the number of samples drawn (≥ 1). Every camera with
    /// three correspondences seeds a sample only if this is at least their
    /// number.
    pub max_iterations: u32,
    /// Inliers a camera needs to count as supporting a hypothesis.
    pub min_camera_inliers: usize,
}

impl Default for RansacParams {
    /// 1° threshold (≈ 3.6 px on a 220° fisheye 800 px wide), 99.9 %
    /// confidence, at most 500 samples, five inliers to support.
    fn default() -> Self {
        Self {
            threshold: 1f64.to_radians(),
            confidence: 0.999,
            max_iterations: 500,
            min_camera_inliers: 5,
        }
    }
}

/// Why [`ransac_rig_pose`] gave no pose.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum RansacError {
    /// Fewer than three correspondences in all.
    TooFewCorrespondences {
        /// How many there were.
        have: usize,
    },
    /// No camera has three correspondences: no minimal sample exists.
    NoCameraWithThree,
    /// The inlier flag slice is shorter than the correspondences.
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
    /// A parameter is out of its range (threshold, confidence, iterations).
    InvalidParameters,
    /// Every sample drawn was degenerate: no hypothesis to score.
    NoHypothesis,
}

/// The pose found by [`ransac_rig_pose`] and its support.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RansacPose<const N: usize> {
    /// The rig's pose (rig → world).
    pub T_world_rig: Se3,
    /// Inlier correspondences in all cameras.
    pub inliers: usize,
    /// Inliers of each camera.
    pub inliers_per_camera: [usize; N],
    /// Cameras with at least [`RansacParams::min_camera_inliers`] inliers.
    pub supporting_cameras: usize,
    /// MSAC cost `Σ min(sin² e, sin² τ)` over all correspondences.
    pub cost: f64,
    /// Samples drawn.
    pub iterations: u32,
}

/// The support of one hypothesis.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Score<const N: usize> {
    inliers_per_camera: [usize; N],
    supporting_cameras: usize,
    cost: f64,
}

impl<const N: usize> Score<N> {
    /// More supporting cameras first, then the lower cost.
    fn better_than(&self, other: &Self) -> bool {
        self.supporting_cameras > other.supporting_cameras
            || (self.supporting_cameras == other.supporting_cameras && self.cost < other.cost)
    }
}

/// Squared sine of the angle between the unit `bearing` and `p_cam`, or
/// `None` when the point is behind the bearing (angle ≥ 90°) or not finite.
fn sine_squared(bearing: &Vector3<f64>, p_cam: &Vector3<f64>) -> Option<f64> {
    let n2 = p_cam.norm_squared();
    if !(bearing.dot(p_cam) > 0.0) || !(n2 > 0.0) || !n2.is_finite() {
        return None;
    }
    Some(bearing.cross(p_cam).norm_squared() / n2)
}

/// Scores `T_world_rig` on all correspondences; writes the inlier flags
/// when `flags` is given. Camera indices must have been checked.
fn score<const N: usize>(
    correspondences: &[Correspondence],
    T_cam_rig: &[Se3; N],
    T_world_rig: &Se3,
    sin2_threshold: f64,
    min_camera_inliers: usize,
    mut flags: Option<&mut [bool]>,
) -> Score<N> {
    let T_rig_world = T_world_rig.inverse();
    let T_cam_world: [Se3; N] = core::array::from_fn(|k| T_cam_rig[k].compose(&T_rig_world));
    // Matrices: cheaper than quaternions over thousands of points.
    let r_cam_world: [Matrix3<f64>; N] = core::array::from_fn(|k| T_cam_world[k].rotation.matrix());
    let mut inliers_per_camera = [0usize; N];
    let mut cost = 0.0;
    for (i, c) in correspondences.iter().enumerate() {
        let p_cam = r_cam_world[c.camera] * c.point + T_cam_world[c.camera].translation;
        let e2 = sine_squared(&c.bearing, &p_cam);
        let inlier = matches!(e2, Some(e2) if e2 < sin2_threshold);
        cost += match e2 {
            Some(e2) if e2 < sin2_threshold => e2,
            _ => sin2_threshold,
        };
        if inlier {
            inliers_per_camera[c.camera] += 1;
        }
        if let Some(f) = flags.as_deref_mut() {
            f[i] = inlier;
        }
    }
    let supporting_cameras = inliers_per_camera
        .iter()
        .filter(|&&n| n >= min_camera_inliers.max(1))
        .count();
    Score {
        inliers_per_camera,
        supporting_cameras,
        cost,
    }
}

/// Marks in `flags` the correspondences whose angular error under
/// `T_world_rig` is below `threshold` (radians, in `(0, π/2)`) and returns
/// the inliers of each camera: RANSAC's own test, for a pose found
/// otherwise (e.g. predicted from the previous frame).
pub fn classify_inliers<const N: usize>(
    correspondences: &[Correspondence],
    T_rig_cam: &[Se3; N],
    T_world_rig: &Se3,
    threshold: f64,
    flags: &mut [bool],
) -> Result<[usize; N], RansacError> {
    check_input(correspondences, N, flags.len())?;
    if !(threshold > 0.0 && threshold < core::f64::consts::FRAC_PI_2) {
        return Err(RansacError::InvalidParameters);
    }
    let T_cam_rig: [Se3; N] = core::array::from_fn(|k| T_rig_cam[k].inverse());
    let s = libm::sin(threshold);
    let score = score(
        correspondences,
        &T_cam_rig,
        T_world_rig,
        s * s,
        1,
        Some(flags),
    );
    Ok(score.inliers_per_camera)
}

fn check_input(
    correspondences: &[Correspondence],
    cameras: usize,
    flags: usize,
) -> Result<(), RansacError> {
    if flags < correspondences.len() {
        return Err(RansacError::FlagsTooShort {
            needed: correspondences.len(),
            have: flags,
        });
    }
    if let Some(c) = correspondences.iter().find(|c| c.camera >= cameras) {
        return Err(RansacError::CameraOutOfRange {
            camera: c.camera,
            cameras,
        });
    }
    Ok(())
}

/// Three distinct correspondences of `camera`, drawn uniformly among its
/// `count` ones (`count ≥ 3`): one pass over the slice, no index buffer.
fn sample_camera(
    correspondences: &[Correspondence],
    camera: usize,
    count: usize,
    rng: &mut Rng,
) -> Option<[usize; 3]> {
    // Three distinct ranks among 0..count, sorted.
    let r0 = rng.index(count);
    let mut r1 = rng.index(count - 1);
    if r1 >= r0 {
        r1 += 1;
    }
    let (lo, hi) = if r0 < r1 { (r0, r1) } else { (r1, r0) };
    let mut r2 = rng.index(count - 2);
    if r2 >= lo {
        r2 += 1;
    }
    if r2 >= hi {
        r2 += 1;
    }
    let mut ranks = [lo, hi, r2];
    ranks.sort_unstable();
    let mut out = [0usize; 3];
    let mut found = 0;
    let mut rank = 0;
    for (i, c) in correspondences.iter().enumerate() {
        if c.camera != camera {
            continue;
        }
        if rank == ranks[found] {
            out[found] = i;
            found += 1;
            if found == 3 {
                return Some(out);
            }
        }
        rank += 1;
    }
    None
}

/// Samples needed for `confidence` given the per-camera inlier ratios of
/// the best hypothesis (see the module documentation), at least one cycle
/// over the `eligible` cameras.
fn needed_iterations<const N: usize>(
    inliers_per_camera: &[usize; N],
    counts: &[usize; N],
    eligible: usize,
    confidence: f64,
    max_iterations: u32,
) -> u32 {
    // log of the probability that one cycle draws no all-inlier sample.
    let mut log_fail = 0.0;
    for (n_in, n) in inliers_per_camera.iter().zip(counts) {
        if *n < 3 {
            continue;
        }
        let w = *n_in as f64 / *n as f64;
        let good = w * w * w;
        if good >= 1.0 {
            return (eligible as u32).min(max_iterations);
        }
        log_fail += libm::log1p(-good);
    }
    if !(log_fail < 0.0) {
        return max_iterations;
    }
    let cycles = libm::ceil(libm::log1p(-confidence) / log_fail).max(1.0);
    let total = cycles * eligible as f64;
    if total >= max_iterations as f64 {
        max_iterations
    } else {
        total as u32
    }
}

/// The rig pose `T_world_rig` best supported by `correspondences`, by P3P
/// RANSAC over the cameras of the rig (see the module documentation for the
/// sampling and scoring rules).
///
/// `T_rig_cam` are the cameras' cam→rig poses; correspondences name their
/// camera by index into it and carry unit bearings. `inlier_flags` (at least
/// one per correspondence) receives the inliers of the returned pose; `rng`
/// is the caller's, so a run is deterministic. Nothing is allocated: the
/// scratch is `O(N)` on the stack.
pub fn ransac_rig_pose<const N: usize>(
    correspondences: &[Correspondence],
    T_rig_cam: &[Se3; N],
    params: &RansacParams,
    rng: &mut Rng,
    inlier_flags: &mut [bool],
) -> Result<RansacPose<N>, RansacError> {
    if !(params.threshold > 0.0 && params.threshold < core::f64::consts::FRAC_PI_2)
        || !(params.confidence > 0.0 && params.confidence < 1.0)
        || params.max_iterations == 0
    {
        return Err(RansacError::InvalidParameters);
    }
    check_input(correspondences, N, inlier_flags.len())?;
    if correspondences.len() < 3 {
        return Err(RansacError::TooFewCorrespondences {
            have: correspondences.len(),
        });
    }
    let mut counts = [0usize; N];
    for c in correspondences {
        counts[c.camera] += 1;
    }
    let mut eligible = [0usize; N];
    let mut n_eligible = 0;
    for (k, &n) in counts.iter().enumerate() {
        if n >= 3 {
            eligible[n_eligible] = k;
            n_eligible += 1;
        }
    }
    if n_eligible == 0 {
        return Err(RansacError::NoCameraWithThree);
    }
    let T_cam_rig: [Se3; N] = core::array::from_fn(|k| T_rig_cam[k].inverse());
    let sin_t = libm::sin(params.threshold);
    let sin2 = sin_t * sin_t;

    let offset = rng.index(n_eligible);
    let mut best: Option<(Se3, Score<N>)> = None;
    let mut needed = params.max_iterations;
    let mut iterations = 0u32;
    while iterations < needed {
        let camera = eligible[(offset + iterations as usize) % n_eligible];
        iterations += 1;
        let Some(idx) = sample_camera(correspondences, camera, counts[camera], rng) else {
            continue;
        };
        let bearings = idx.map(|i| correspondences[i].bearing);
        let points = idx.map(|i| correspondences[i].point);
        for T_cam_world in p3p(&bearings, &points) {
            let T_world_rig = T_rig_cam[camera].compose(&T_cam_world).inverse();
            let s = score(
                correspondences,
                &T_cam_rig,
                &T_world_rig,
                sin2,
                params.min_camera_inliers,
                None,
            );
            if best.as_ref().is_none_or(|(_, b)| s.better_than(b)) {
                needed = needed_iterations(
                    &s.inliers_per_camera,
                    &counts,
                    n_eligible,
                    params.confidence,
                    params.max_iterations,
                );
                best = Some((T_world_rig, s));
            }
        }
    }
    let Some((T_world_rig, _)) = best else {
        return Err(RansacError::NoHypothesis);
    };
    let s = score(
        correspondences,
        &T_cam_rig,
        &T_world_rig,
        sin2,
        params.min_camera_inliers,
        Some(inlier_flags),
    );
    Ok(RansacPose {
        T_world_rig,
        inliers: s.inliers_per_camera.iter().sum(),
        inliers_per_camera: s.inliers_per_camera,
        supporting_cameras: s.supporting_cameras,
        cost: s.cost,
        iterations,
    })
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::math::So3;

    /// The default rig's layout: four cameras 0.6 m from the centre, facing
    /// +z, +x, −z, −x (rotations about the rig's y axis, y down).
    pub(crate) fn four_camera_rig() -> [Se3; 4] {
        core::array::from_fn(|k| {
            let yaw = core::f64::consts::FRAC_PI_2 * k as f64;
            let r = So3::exp(&Vector3::new(0.0, yaw, 0.0));
            Se3::new(r, r.act(&Vector3::new(0.0, 0.0, 0.6)))
        })
    }

    /// A unit bearing at most `max_off_axis` radians from +z.
    pub(crate) fn bearing_in_cone(rng: &mut Rng, max_off_axis: f64) -> Vector3<f64> {
        let z = rng.uniform(libm::cos(max_off_axis), 1.0);
        let r = libm::sqrt((1.0 - z * z).max(0.0));
        let phi = rng.uniform(0.0, 2.0 * core::f64::consts::PI);
        Vector3::new(r * libm::cos(phi), r * libm::sin(phi), z)
    }

    /// `b` rotated by a random small angle (each tangent component normal
    /// with deviation `sigma`, radians).
    pub(crate) fn noisy(rng: &mut Rng, b: &Vector3<f64>, sigma: f64) -> Vector3<f64> {
        let w = Vector3::new(rng.normal(), rng.normal(), rng.normal()) * sigma;
        So3::exp(&(w - b * b.dot(&w))).act(b)
    }

    pub(crate) fn random_rig_pose(rng: &mut Rng) -> Se3 {
        let axis = Vector3::new(rng.normal(), rng.normal(), rng.normal()).normalize();
        let angle = rng.uniform(0.0, core::f64::consts::PI);
        let t = Vector3::new(
            rng.uniform(-10.0, 10.0),
            rng.uniform(-2.0, 2.0),
            rng.uniform(-10.0, 10.0),
        );
        Se3::new(So3::exp(&(axis * angle)), t)
    }

    /// `per_camera` correspondences in each camera of [`four_camera_rig`] seen from
    /// `T_world_rig`, bearings up to 110° off axis with noise `sigma`; a
    /// fraction `outliers` have a random bearing instead. Returns the truth
    /// flags (true: inlier by construction) alongside.
    pub(crate) fn scene(
        rng: &mut Rng,
        T_world_rig: &Se3,
        per_camera: usize,
        sigma: f64,
        outliers: f64,
        out: &mut [Correspondence],
        truth: &mut [bool],
    ) -> usize {
        let mut n = 0;
        for (k, T_rig_cam) in four_camera_rig().iter().enumerate() {
            let T_world_cam = T_world_rig.compose(T_rig_cam);
            for _ in 0..per_camera {
                let b = bearing_in_cone(rng, 110f64.to_radians());
                let point = T_world_cam.transform_point(&(b * rng.uniform(1.0, 30.0)));
                let outlier = rng.f64() < outliers;
                let bearing = if outlier {
                    bearing_in_cone(rng, 110f64.to_radians())
                } else {
                    noisy(rng, &b, sigma)
                };
                out[n] = Correspondence {
                    camera: k,
                    bearing,
                    point,
                };
                truth[n] = !outlier;
                n += 1;
            }
        }
        n
    }

    pub(crate) fn pose_error(a: &Se3, b: &Se3) -> (f64, f64) {
        let d = a.inverse().compose(b);
        (
            d.rotation.log().norm(),
            (a.translation - b.translation).norm(),
        )
    }

    const EMPTY: Correspondence = Correspondence {
        camera: 0,
        bearing: Vector3::new(0.0, 0.0, 1.0),
        point: Vector3::new(0.0, 0.0, 0.0),
    };

    #[test]
    fn recovers_the_rig_pose_with_half_of_the_correspondences_outliers() {
        let rig = four_camera_rig();
        let mut rng = Rng::new(17);
        let mut corr = [EMPTY; 4 * 150];
        let mut truth = [false; 4 * 150];
        let mut flags = [false; 4 * 150];
        let params = RansacParams {
            threshold: 0.01,
            ..RansacParams::default()
        };
        for trial in 0..30 {
            let T_true = random_rig_pose(&mut rng);
            let n = scene(&mut rng, &T_true, 150, 1e-3, 0.5, &mut corr, &mut truth);
            let est = ransac_rig_pose(&corr[..n], &rig, &params, &mut rng, &mut flags).unwrap();
            let (dr, dt) = pose_error(&est.T_world_rig, &T_true);
            assert!(
                dr < 1f64.to_radians() && dt < 0.1,
                "trial {trial}: {dr} rad, {dt} m"
            );
            let true_inliers = truth[..n].iter().filter(|&&t| t).count();
            let found = (0..n).filter(|&i| flags[i] && truth[i]).count();
            let false_pos = (0..n).filter(|&i| flags[i] && !truth[i]).count();
            assert!(found as f64 >= 0.9 * true_inliers as f64, "trial {trial}");
            assert!(false_pos as f64 <= 0.02 * n as f64, "trial {trial}");
            assert_eq!(est.supporting_cameras, 4);
            assert_eq!(est.inliers, flags[..n].iter().filter(|&&f| f).count());
            assert_eq!(est.inliers, est.inliers_per_camera.iter().sum::<usize>());
            assert!(est.iterations >= 4 && est.iterations <= params.max_iterations);
        }
    }

    #[test]
    fn a_consistent_wrong_object_in_one_camera_does_not_win() {
        // Camera 0 sees 200 points of an object that moved rigidly (they fit
        // a wrong rig pose perfectly) and 20 static ones; cameras 1–3 see 40
        // static points each and 20 outliers. The object's hypothesis has
        // more inliers (200 against 140) but one supporting camera.
        let rig = four_camera_rig();
        let mut rng = Rng::new(23);
        let mut corr = [EMPTY; 420];
        let mut flags = [false; 420];
        for trial in 0..10 {
            let T_true = random_rig_pose(&mut rng);
            let T_object = T_true.compose(&Se3::exp(&nalgebra::Vector6::new(
                0.8, 0.1, -0.5, 0.05, 0.2, -0.1,
            )));
            let mut n = 0;
            for (k, T_rig_cam) in rig.iter().enumerate() {
                let (stat, obj, out) = if k == 0 { (20, 200, 0) } else { (40, 0, 20) };
                for j in 0..stat + obj + out {
                    let b = bearing_in_cone(&mut rng, 110f64.to_radians());
                    let depth = rng.uniform(1.0, 30.0);
                    let pose = if j < stat { &T_true } else { &T_object };
                    let point = pose.compose(T_rig_cam).transform_point(&(b * depth));
                    let bearing = if j >= stat + obj {
                        bearing_in_cone(&mut rng, 110f64.to_radians())
                    } else {
                        noisy(&mut rng, &b, 1e-3)
                    };
                    corr[n] = Correspondence {
                        camera: k,
                        bearing,
                        point,
                    };
                    n += 1;
                }
            }
            let params = RansacParams {
                threshold: 0.01,
                ..RansacParams::default()
            };
            let est = ransac_rig_pose(&corr[..n], &rig, &params, &mut rng, &mut flags).unwrap();
            let (dr, dt) = pose_error(&est.T_world_rig, &T_true);
            assert!(
                dr < 1f64.to_radians() && dt < 0.1,
                "trial {trial}: {dr} rad, {dt} m"
            );
            assert_eq!(est.supporting_cameras, 4, "trial {trial}");
        }
    }

    #[test]
    fn a_single_good_camera_among_bad_ones_is_found() {
        // Cameras 0–2 have only random bearings; camera 3 alone is
        // consistent: cycling the sampled camera reaches it.
        let rig = four_camera_rig();
        let mut rng = Rng::new(29);
        let mut corr = [EMPTY; 4 * 60];
        let mut truth = [false; 4 * 60];
        let mut flags = [false; 4 * 60];
        let T_true = random_rig_pose(&mut rng);
        let n = scene(&mut rng, &T_true, 60, 1e-3, 0.0, &mut corr, &mut truth);
        for c in corr[..n].iter_mut().filter(|c| c.camera < 3) {
            c.bearing = bearing_in_cone(&mut rng, 110f64.to_radians());
        }
        let params = RansacParams {
            threshold: 0.01,
            ..RansacParams::default()
        };
        let est = ransac_rig_pose(&corr[..n], &rig, &params, &mut rng, &mut flags).unwrap();
        let (dr, dt) = pose_error(&est.T_world_rig, &T_true);
        assert!(dr < 2f64.to_radians() && dt < 0.2, "{dr} rad, {dt} m");
        assert!(est.inliers_per_camera[3] >= 55);
    }

    #[test]
    fn non_finite_correspondences_are_never_inliers() {
        let rig = four_camera_rig();
        let mut rng = Rng::new(43);
        let mut corr = [EMPTY; 4 * 60];
        let mut truth = [false; 4 * 60];
        let mut flags = [true; 4 * 60];
        let T_true = random_rig_pose(&mut rng);
        let n = scene(&mut rng, &T_true, 60, 1e-3, 0.2, &mut corr, &mut truth);
        let bad = [0, 7, 61, 130, 200];
        for (j, &i) in bad.iter().enumerate() {
            if j % 2 == 0 {
                corr[i].bearing.x = f64::NAN;
            } else {
                corr[i].point.z = f64::INFINITY;
            }
        }
        let params = RansacParams {
            threshold: 0.01,
            ..RansacParams::default()
        };
        let est = ransac_rig_pose(&corr[..n], &rig, &params, &mut rng, &mut flags).unwrap();
        let (dr, dt) = pose_error(&est.T_world_rig, &T_true);
        assert!(dr < 1f64.to_radians() && dt < 0.1, "{dr} rad, {dt} m");
        assert!(est.cost.is_finite());
        for i in bad {
            assert!(!flags[i], "correspondence {i}");
        }
    }

    #[test]
    fn the_same_seed_gives_the_same_result() {
        let rig = four_camera_rig();
        let mut rng = Rng::new(31);
        let mut corr = [EMPTY; 4 * 80];
        let mut truth = [false; 4 * 80];
        let T_true = random_rig_pose(&mut rng);
        let n = scene(&mut rng, &T_true, 80, 1e-3, 0.5, &mut corr, &mut truth);
        let params = RansacParams::default();
        let mut f1 = [false; 4 * 80];
        let mut f2 = [false; 4 * 80];
        let a = ransac_rig_pose(&corr[..n], &rig, &params, &mut Rng::new(5), &mut f1).unwrap();
        let b = ransac_rig_pose(&corr[..n], &rig, &params, &mut Rng::new(5), &mut f2).unwrap();
        assert_eq!(a, b);
        assert_eq!(f1, f2);
    }

    #[test]
    fn bad_input_is_a_typed_error() {
        let rig = four_camera_rig();
        let mut rng = Rng::new(1);
        let p = RansacParams::default();
        let mut flags = [false; 8];
        let c = |camera: usize, x: f64| Correspondence {
            camera,
            bearing: Vector3::new(x, 0.1, 1.0).normalize(),
            point: Vector3::new(x, 0.1, 1.0) * 3.0,
        };
        assert_eq!(
            ransac_rig_pose(&[c(0, 0.0), c(1, 0.1)], &rig, &p, &mut rng, &mut flags),
            Err(RansacError::TooFewCorrespondences { have: 2 })
        );
        let spread = [
            c(0, 0.0),
            c(1, 0.1),
            c(2, 0.2),
            c(3, 0.3),
            c(0, 0.4),
            c(1, 0.5),
        ];
        assert_eq!(
            ransac_rig_pose(&spread, &rig, &p, &mut rng, &mut flags),
            Err(RansacError::NoCameraWithThree)
        );
        assert_eq!(
            ransac_rig_pose(&spread, &rig, &p, &mut rng, &mut flags[..5]),
            Err(RansacError::FlagsTooShort { needed: 6, have: 5 })
        );
        let wrong = [c(0, 0.0), c(4, 0.1), c(0, 0.2)];
        assert_eq!(
            ransac_rig_pose(&wrong, &rig, &p, &mut rng, &mut flags),
            Err(RansacError::CameraOutOfRange {
                camera: 4,
                cameras: 4
            })
        );
        for bad in [
            RansacParams {
                threshold: 0.0,
                ..p
            },
            RansacParams {
                threshold: f64::NAN,
                ..p
            },
            RansacParams {
                confidence: 1.0,
                ..p
            },
            RansacParams {
                max_iterations: 0,
                ..p
            },
        ] {
            assert_eq!(
                ransac_rig_pose(&spread, &rig, &bad, &mut rng, &mut flags),
                Err(RansacError::InvalidParameters)
            );
        }
        // Three collinear points: every sample is degenerate.
        let line = [
            Correspondence {
                camera: 0,
                bearing: Vector3::new(0.0, 0.0, 1.0),
                point: Vector3::new(0.0, 0.0, 1.0),
            },
            Correspondence {
                camera: 0,
                bearing: Vector3::new(0.0, 0.0, 1.0),
                point: Vector3::new(0.0, 0.0, 2.0),
            },
            Correspondence {
                camera: 0,
                bearing: Vector3::new(0.0, 0.0, 1.0),
                point: Vector3::new(0.0, 0.0, 3.0),
            },
        ];
        assert_eq!(
            ransac_rig_pose(&line, &rig, &p, &mut rng, &mut flags),
            Err(RansacError::NoHypothesis)
        );
    }

    #[test]
    fn samples_are_distinct_and_from_the_camera() {
        let mut rng = Rng::new(3);
        let corr: [Correspondence; 10] = core::array::from_fn(|i| Correspondence {
            camera: i % 3,
            ..EMPTY
        });
        let mut seen = [0u32; 10];
        for _ in 0..3000 {
            let s = sample_camera(&corr, 1, 3, &mut rng).unwrap();
            assert!(s[0] < s[1] && s[1] < s[2]);
            for i in s {
                assert_eq!(corr[i].camera, 1);
                seen[i] += 1;
            }
            let s = sample_camera(&corr, 0, 4, &mut rng).unwrap();
            assert!(s[0] < s[1] && s[1] < s[2]);
            for i in s {
                assert_eq!(corr[i].camera, 0);
                seen[i] += 1;
            }
        }
        // Camera 0 has four: each is in 3/4 of its samples.
        for i in [0, 3, 6, 9] {
            assert!((seen[i] as f64 - 2250.0).abs() < 150.0, "{seen:?}");
        }
    }

    #[test]
    fn classify_inliers_matches_the_angular_error() {
        let rig = four_camera_rig();
        let mut rng = Rng::new(37);
        let mut corr = [EMPTY; 4 * 50];
        let mut truth = [false; 4 * 50];
        let T = random_rig_pose(&mut rng);
        let n = scene(&mut rng, &T, 50, 5e-3, 0.3, &mut corr, &mut truth);
        let mut flags = [false; 4 * 50];
        let per = classify_inliers(&corr[..n], &rig, &T, 0.01, &mut flags).unwrap();
        let mut expect = [0usize; 4];
        for (i, c) in corr[..n].iter().enumerate() {
            let e = super::super::angular_error(&T.compose(&rig[c.camera]), &c.bearing, &c.point);
            assert_eq!(flags[i], e < 0.01, "correspondence {i}: error {e}");
            if e < 0.01 {
                expect[c.camera] += 1;
            }
        }
        assert_eq!(per, expect);
    }
}
