//! Two-ray triangulation: a landmark from two bearings whose cameras are
//! known (two cameras of the rig, or one camera at two poses).
//!
//! The midpoint of the shortest segment between the rays is the point; it is
//! refused when the rays are nearly parallel (too little parallax to fix
//! the depth), when it lies behind either camera, or when it is farther
//! than the caller's limit. The caller then checks the angular error in each
//! view ([`crate::vo::angular_error`]).

use nalgebra::Vector3;

/// A triangulated point with the angle between its two rays.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Triangulated {
    /// The point, in the frame of the ray origins (metres).
    pub point: Vector3<f64>,
    /// Angle between the two rays at the point, radians.
    pub parallax: f64,
}

/// Midpoint triangulation of the rays `o1 + s·d1` and `o2 + t·d2` (unit
/// `d1`, `d2`, all in one frame); `None` when the parallax is below
/// `min_parallax` radians, either depth is not positive, or the point lies
/// farther than `max_distance` from `o1`.
pub fn triangulate_midpoint(
    o1: &Vector3<f64>,
    d1: &Vector3<f64>,
    o2: &Vector3<f64>,
    d2: &Vector3<f64>,
    min_parallax: f64,
    max_distance: f64,
) -> Option<Triangulated> {
    let cos = d1.dot(d2).clamp(-1.0, 1.0);
    let parallax = libm::acos(cos);
    if !(parallax >= min_parallax) {
        return None;
    }
    // Minimise |r + s·d1 − t·d2|², r = o1 − o2: s − c·t = −r·d1 and c·s − t = −r·d2.
    let r = o1 - o2;
    let (a, b) = (-r.dot(d1), -r.dot(d2));
    let det = cos * cos - 1.0;
    if det.abs() < 1e-15 {
        return None;
    }
    let s = (-a + cos * b) / det;
    let t = (b - cos * a) / det;
    if !(s > 0.0 && t > 0.0) {
        return None;
    }
    let point = (o1 + d1 * s + o2 + d2 * t) * 0.5;
    if !((point - o1).norm() <= max_distance) {
        return None;
    }
    Some(Triangulated { point, parallax })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exact_rays_meet_at_the_point() {
        let x = Vector3::new(1.5, -0.4, 6.0);
        let (o1, o2) = (Vector3::new(0.6, 0.0, 0.0), Vector3::new(0.0, 0.1, 0.6));
        let t = triangulate_midpoint(
            &o1,
            &(x - o1).normalize(),
            &o2,
            &(x - o2).normalize(),
            0.01,
            100.0,
        )
        .unwrap();
        assert!((t.point - x).norm() < 1e-9);
        let expect = libm::acos((x - o1).normalize().dot(&(x - o2).normalize()));
        assert!((t.parallax - expect).abs() < 1e-12);
    }

    #[test]
    fn skew_rays_give_the_midpoint() {
        let (o1, d1) = (Vector3::zeros(), Vector3::z());
        let (o2, d2) = (
            Vector3::new(1.0, 0.2, 0.0),
            Vector3::new(-1.0, 0.0, 1.0).normalize(),
        );
        let t = triangulate_midpoint(&o1, &d1, &o2, &d2, 0.01, 100.0).unwrap();
        assert!((t.point - Vector3::new(0.0, 0.1, 1.0)).norm() < 1e-12);
    }

    #[test]
    fn parallel_behind_and_far_rays_are_refused() {
        let o1 = Vector3::zeros();
        let o2 = Vector3::new(1.0, 0.0, 0.0);
        let x = Vector3::new(0.5, 0.0, 2.0);
        let (d1, d2) = ((x - o1).normalize(), (x - o2).normalize());
        assert!(triangulate_midpoint(&o1, &d1, &o2, &d1, 1e-3, 100.0).is_none());
        assert!(triangulate_midpoint(&o1, &-d1, &o2, &-d2, 1e-3, 100.0).is_none());
        assert!(triangulate_midpoint(&o1, &d1, &o2, &d2, 1e-3, 1.0).is_none());
        assert!(triangulate_midpoint(&o1, &d1, &o2, &d2, 1.0, 100.0).is_none());
        let nan = Vector3::new(f64::NAN, 0.0, 1.0);
        assert!(triangulate_midpoint(&o1, &nan, &o2, &d2, 1e-3, 100.0).is_none());
    }
}
