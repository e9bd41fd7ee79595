//! The geometric check on a synthetic rig-centred point cloud seen from two
//! poses.

extern crate std;

use super::*;
use crate::math::{Rng, Se3};
use crate::vo::orb::Descriptor;
use crate::vo::Correspondence;
use nalgebra::Vector3;

const N: usize = 4;
const POINTS: usize = 400;

/// Four cameras facing out around the rig's vertical axis (the camera and
/// rig `y` axis, pointing down): camera `k` is turned by `k · 90°`, 5 cm
/// from the centre.
fn rig() -> [Se3; N] {
    core::array::from_fn(|k| {
        let yaw = k as f64 * core::f64::consts::FRAC_PI_2;
        let axis = Vector3::new(libm::sin(yaw), 0.0, libm::cos(yaw));
        Se3::from_axis_angle_translation(&(Vector3::y() * yaw), &(axis * 0.05))
    })
}

fn random_descriptor(rng: &mut Rng) -> Descriptor {
    let mut d = Descriptor::default();
    for i in 0..256 {
        if rng.next_u32() & 1 == 1 {
            d.set_bit(i);
        }
    }
    d
}

/// `d` with `bits` random bits flipped.
fn perturbed(d: &Descriptor, bits: usize, rng: &mut Rng) -> Descriptor {
    let mut out = *d;
    for _ in 0..bits {
        let i = rng.index(256);
        out.0[i / 8] ^= 1 << (i % 8);
    }
    out
}

/// Random points 3–12 m around the rig, within ±30° of the horizon.
fn cloud(rng: &mut Rng) -> [(Vector3<f64>, Descriptor); POINTS] {
    core::array::from_fn(|_| {
        let az = rng.uniform(-core::f64::consts::PI, core::f64::consts::PI);
        let el = rng.uniform(-0.5, 0.5);
        let r = rng.uniform(3.0, 12.0);
        let p = Vector3::new(
            r * libm::cos(el) * libm::sin(az),
            r * libm::sin(el),
            r * libm::cos(el) * libm::cos(az),
        );
        (p, random_descriptor(rng))
    })
}

/// The camera whose optical axis is nearest to `p_rig`, and `p` in it.
fn nearest_camera(T_rig_cam: &[Se3; N], p_rig: &Vector3<f64>) -> (usize, Vector3<f64>) {
    let mut best = (0, Vector3::zeros(), f64::MIN);
    for (k, T) in T_rig_cam.iter().enumerate() {
        let p_cam = T.inverse().transform_point(p_rig);
        let cos = p_cam.z / p_cam.norm();
        if cos > best.2 {
            best = (k, p_cam, cos);
        }
    }
    (best.0, best.1)
}

struct Features {
    query: [std::vec::Vec<QueryFeature>; N],
    candidate: [std::vec::Vec<CandidateFeature>; N],
}

impl Features {
    fn check(&self, seed: u64) -> ShiftOutcome<N> {
        let q: [&[QueryFeature]; N] = core::array::from_fn(|c| self.query[c].as_slice());
        let k: [&[CandidateFeature]; N] = core::array::from_fn(|c| self.candidate[c].as_slice());
        let mut corr = [Correspondence {
            camera: 0,
            bearing: Vector3::z(),
            point: Vector3::zeros(),
        }; POINTS];
        let mut flags = [false; POINTS];
        check_loop(
            &q,
            &k,
            &rig(),
            &GeometricCheckParams::default(),
            &mut Rng::new(seed),
            &mut corr,
            &mut flags,
        )
        .unwrap()
    }
}

/// The candidate keyframe (at the origin) sees `candidate_cloud`, the query
/// rig at `T_cand_query` sees `query_cloud`; every point in the camera
/// nearest to it, query bearings with ~0.1° noise and descriptors with 8
/// bits flipped.
fn features(
    candidate_cloud: &[(Vector3<f64>, Descriptor)],
    query_cloud: &[(Vector3<f64>, Descriptor)],
    T_cand_query: &Se3,
    rng: &mut Rng,
) -> Features {
    let T_rig_cam = rig();
    let mut f = Features {
        query: Default::default(),
        candidate: Default::default(),
    };
    for (p, d) in candidate_cloud {
        let (c, _) = nearest_camera(&T_rig_cam, p);
        f.candidate[c].push(CandidateFeature {
            point: *p,
            descriptor: *d,
        });
    }
    let T_query_cand = T_cand_query.inverse();
    for (p, d) in query_cloud {
        let (c, p_cam) = nearest_camera(&T_rig_cam, &T_query_cand.transform_point(p));
        let noise = Vector3::new(rng.normal(), rng.normal(), rng.normal()) * 0.001;
        f.query[c].push(QueryFeature {
            bearing: (p_cam.normalize() + noise).normalize(),
            descriptor: perturbed(d, 8, rng),
        });
    }
    f
}

fn pose_error(a: &Se3, b: &Se3) -> (f64, f64) {
    let d = a.inverse().compose(b).log();
    (
        Vector3::new(d[0], d[1], d[2]).norm(),
        Vector3::new(d[3], d[4], d[5]).norm(),
    )
}

fn revisit(yaw: f64) -> Se3 {
    Se3::from_axis_angle_translation(&(Vector3::y() * yaw), &Vector3::new(0.6, 0.05, -0.4))
}

#[test]
fn opposite_direction_closes_with_shift_two_only() {
    let mut rng = Rng::new(7);
    let points = cloud(&mut rng);
    let truth = revisit(core::f64::consts::PI);
    let f = features(&points, &points, &truth, &mut rng);
    let out = f.check(3);
    assert!(out.accepted, "{out:?}");
    let best = out.accepted_match().unwrap();
    assert_eq!(best.shift, 2);
    assert!(best.supporting_cameras >= 2);
    let (dt, dr) = pose_error(&best.T_cand_query, &truth);
    assert!(dt < 0.05 && dr < 0.5f64.to_radians(), "{dt} m, {dr} rad");
    let min = GeometricCheckParams::default().min_inliers;
    for s in [0, 1, 3] {
        assert!(out.inliers_per_shift[s] < min, "shift {s}: {out:?}");
    }
}

#[test]
fn quarter_turn_closes_with_the_shift_it_implies() {
    let mut rng = Rng::new(11);
    let points = cloud(&mut rng);
    let truth = revisit(core::f64::consts::FRAC_PI_2);
    // Query camera 0's axis lands on the candidate camera whose axis is
    // nearest to it.
    let T_rig_cam = rig();
    let axis0 = truth
        .rotation
        .act(&T_rig_cam[0].rotation.act(&Vector3::z()));
    let (expected, _) = nearest_camera(&T_rig_cam, &(axis0 * 10.0));
    let f = features(&points, &points, &truth, &mut rng);
    let out = f.check(5);
    let best = out.accepted_match().expect("accepted");
    assert_eq!(best.shift, expected);
    let (dt, dr) = pose_error(&best.T_cand_query, &truth);
    assert!(dt < 0.05 && dr < 0.5f64.to_radians(), "{dt} m, {dr} rad");
}

#[test]
fn same_direction_closes_with_shift_zero() {
    let mut rng = Rng::new(13);
    let points = cloud(&mut rng);
    let truth = revisit(0.1);
    let out = features(&points, &points, &truth, &mut rng).check(1);
    assert_eq!(out.accepted_match().map(|m| m.shift), Some(0));
}

#[test]
fn a_different_place_is_rejected() {
    let mut rng = Rng::new(17);
    let here = cloud(&mut rng);
    let elsewhere = cloud(&mut rng);
    let f = features(&here, &elsewhere, &revisit(core::f64::consts::PI), &mut rng);
    let out = f.check(3);
    assert!(!out.accepted, "{out:?}");
}

#[test]
fn a_short_buffer_is_an_error() {
    let mut rng = Rng::new(19);
    let points = cloud(&mut rng);
    let f = features(&points, &points, &revisit(0.0), &mut rng);
    let q: [&[QueryFeature]; N] = core::array::from_fn(|c| f.query[c].as_slice());
    let k: [&[CandidateFeature]; N] = core::array::from_fn(|c| f.candidate[c].as_slice());
    let mut corr = [Correspondence {
        camera: 0,
        bearing: Vector3::z(),
        point: Vector3::zeros(),
    }; 10];
    let mut flags = [false; 10];
    let r = check_loop(
        &q,
        &k,
        &rig(),
        &GeometricCheckParams::default(),
        &mut Rng::new(1),
        &mut corr,
        &mut flags,
    );
    assert!(matches!(
        r,
        Err(GeometricCheckError::BufferTooShort { have: 10, .. })
    ));
}
