//! A synthetic window for the local bundle adjustment's tests (test builds
//! only): the default 4-camera rig, keyframes along a curved path, landmarks
//! at 3–30 m around it, noisy bearings and marked outliers.

// std for Vec and printing; this module exists in test builds only.
extern crate std;

use super::problem::{BaKeyframe, BaLandmark, BaObservation};
use super::{local_bundle_adjustment, scratch_len, LocalBaError, LocalBaOptions};
use super::{LocalBaProblem, LocalBaReport};
use crate::math::{Se3, SplitMix64};
use crate::vo::tangent_basis;
use nalgebra::Vector3;
use std::vec;
use std::vec::Vec;

/// splitmix64: a fixed pseudo-random sequence.
pub(crate) struct Rng(pub SplitMix64);

impl Rng {
    /// Uniform in `[0, 1)`.
    pub fn uniform(&mut self) -> f64 {
        self.0.next_f64()
    }

    /// Uniform in `[a, b)`.
    pub fn range(&mut self, a: f64, b: f64) -> f64 {
        a + (b - a) * self.uniform()
    }

    /// Standard normal (Box–Muller).
    pub fn gauss(&mut self) -> f64 {
        let u = self.uniform().max(1e-300);
        let v = self.uniform();
        libm::sqrt(-2.0 * libm::log(u)) * libm::cos(2.0 * core::f64::consts::PI * v)
    }

    /// Uniform on the unit sphere.
    pub fn unit(&mut self) -> Vector3<f64> {
        loop {
            let v = Vector3::new(
                self.range(-1.0, 1.0),
                self.range(-1.0, 1.0),
                self.range(-1.0, 1.0),
            );
            let n = v.norm();
            if n > 0.1 && n <= 1.0 {
                return v / n;
            }
        }
    }
}

/// The default rig's mounts: 0.6 m from the centre, facing +z, +x, −z, −x.
pub(crate) fn default_rig() -> Vec<Se3> {
    let h = core::f64::consts::FRAC_PI_2;
    [
        (0.0, Vector3::new(0.0, 0.0, 0.6)),
        (h, Vector3::new(0.6, 0.0, 0.0)),
        (2.0 * h, Vector3::new(0.0, 0.0, -0.6)),
        (-h, Vector3::new(-0.6, 0.0, 0.0)),
    ]
    .iter()
    .map(|&(yaw, t)| Se3::from_axis_angle_translation(&Vector3::new(0.0, yaw, 0.0), &t))
    .collect()
}

/// How a scene is made.
#[derive(Clone, Copy, Debug)]
pub(crate) struct SceneSpec {
    pub keyframes: usize,
    pub landmarks: usize,
    /// Keyframes (consecutive) that see one landmark: a range.
    pub track: (usize, usize),
    /// Probability that a camera in whose view a landmark lies observes it.
    pub detect: f64,
    /// Bearing noise, radians (standard deviation per tangent axis).
    pub noise: f64,
    /// Fraction of observations replaced by outliers (3°–15° off).
    pub outliers: f64,
    pub seed: u64,
}

/// Ground truth and observations.
pub(crate) struct Scene {
    pub T_rig_cam: Vec<Se3>,
    pub poses: Vec<Se3>,
    pub points: Vec<Vector3<f64>>,
    pub observations: Vec<BaObservation>,
    pub is_outlier: Vec<bool>,
}

/// Keyframe `i` of the path: 0.6 m steps forward, a gentle curve and yaw.
fn path_pose(i: usize) -> Se3 {
    let s = i as f64;
    Se3::from_axis_angle_translation(
        &Vector3::new(0.01 * s, 0.06 * s, 0.0),
        &Vector3::new(0.8 * libm::sin(0.15 * s), 0.03 * s, 0.6 * s),
    )
}

pub(crate) fn make_scene(spec: &SceneSpec) -> Scene {
    let mut rng = Rng(SplitMix64::new(spec.seed));
    let T_rig_cam = default_rig();
    let poses: Vec<Se3> = (0..spec.keyframes).map(path_pose).collect();
    let mut points = Vec::new();
    let mut observations = Vec::new();
    let mut is_outlier = Vec::new();
    let max_angle = libm::cos(100f64.to_radians());
    while points.len() < spec.landmarks {
        let len = spec.track.0 + (rng.0.next_u64() as usize) % (spec.track.1 - spec.track.0 + 1);
        let len = len.min(spec.keyframes);
        let first = (rng.0.next_u64() as usize) % (spec.keyframes - len + 1);
        let centre = poses[first + len / 2].translation;
        let mut dir = rng.unit();
        dir.y *= 0.4; // mostly around the horizon
        let dist = libm::exp(rng.range(libm::log(3.0), libm::log(30.0)));
        let X = centre + dir.normalize() * dist;
        let j = points.len();
        let mut obs = Vec::new();
        for (k, pose) in poses.iter().enumerate().skip(first).take(len) {
            for (c, rc) in T_rig_cam.iter().enumerate() {
                let p = (*pose * *rc).inverse().transform_point(&X);
                if p.norm() < 1.0 || p.normalize().z < max_angle || rng.uniform() > spec.detect {
                    continue;
                }
                let b = p.normalize();
                let basis = tangent_basis(&b);
                let n = basis.transpose() * nalgebra::Vector2::new(rng.gauss(), rng.gauss());
                let mut bearing = (b + n * spec.noise).normalize();
                let outlier = rng.uniform() < spec.outliers;
                if outlier {
                    let axis = basis.transpose()
                        * nalgebra::Vector2::new(rng.gauss(), rng.gauss()).normalize();
                    let angle = rng.range(3.0, 15.0).to_radians();
                    bearing = Se3::from_axis_angle_translation(&(axis * angle), &Vector3::zeros())
                        .transform_vector(&bearing);
                }
                obs.push((
                    BaObservation {
                        keyframe: k,
                        camera: c,
                        landmark: j,
                        bearing,
                    },
                    outlier,
                ));
            }
        }
        // Keep landmarks that two inlier observations see.
        if obs.iter().filter(|(_, o)| !o).count() < 2 {
            continue;
        }
        points.push(X);
        for (o, out) in obs {
            observations.push(o);
            is_outlier.push(out);
        }
    }
    Scene {
        T_rig_cam,
        poses,
        points,
        observations,
        is_outlier,
    }
}

/// Rotates by `deg` degrees about a random axis and shifts by `metres` in a
/// random direction.
pub(crate) fn perturb_pose(rng: &mut Rng, t: &Se3, deg: f64, metres: f64) -> Se3 {
    let d =
        Se3::from_axis_angle_translation(&(rng.unit() * deg.to_radians()), &(rng.unit() * metres));
    *t * d
}

/// Keyframes (those in `fixed` at the truth, the others perturbed) and
/// landmarks shifted by `landmark_m` in random directions.
pub(crate) fn initial_state(
    scene: &Scene,
    seed: u64,
    fixed: &[usize],
    deg: f64,
    metres: f64,
    landmark_m: f64,
) -> (Vec<BaKeyframe>, Vec<BaLandmark>) {
    let mut rng = Rng(SplitMix64::new(seed));
    let kfs = scene
        .poses
        .iter()
        .enumerate()
        .map(|(k, t)| {
            let fix = fixed.contains(&k);
            BaKeyframe {
                T_world_rig: if fix {
                    *t
                } else {
                    perturb_pose(&mut rng, t, deg, metres)
                },
                fixed: fix,
            }
        })
        .collect();
    let lms = scene
        .points
        .iter()
        .map(|x| BaLandmark {
            position_world: x + rng.unit() * landmark_m,
            fixed: false,
        })
        .collect();
    (kfs, lms)
}

/// Runs the adjustment with scratch from the heap; returns the report and
/// the outlier flags.
pub(crate) fn run(
    scene: &Scene,
    keyframes: &mut [BaKeyframe],
    landmarks: &mut [BaLandmark],
    outliers: &mut [bool],
    options: &LocalBaOptions,
) -> Result<LocalBaReport, LocalBaError> {
    let need = scratch_len(
        keyframes.len(),
        scene.T_rig_cam.len(),
        landmarks.len(),
        scene.observations.len(),
    );
    let mut reals = vec![0.0; need.reals];
    let mut indices = vec![0usize; need.indices];
    let mut problem = LocalBaProblem {
        T_rig_cam: &scene.T_rig_cam,
        keyframes,
        landmarks,
        observations: &scene.observations,
        outliers,
    };
    local_bundle_adjustment(&mut problem, options, &mut reals, &mut indices)
}

/// Rotation (degrees) and translation (metres) error of `est` against `gt`.
pub(crate) fn pose_error(est: &Se3, gt: &Se3) -> (f64, f64) {
    let d = gt.inverse() * *est;
    (
        d.rotation.angle().to_degrees(),
        (est.translation - gt.translation).norm(),
    )
}
