//! Inter-view matching: the same scene point among the features of two
//! cameras of the rig whose views overlap (neighbours at 90° share a wedge
//! of about 130° of their 220° views).
//!
//! Two searches, as in ROVO+:
//! * **guided by depth** ([`match_by_point`]): a feature whose point is known
//!   (from the depth map) is looked for in the other camera near the
//!   direction of that point, within a small angle;
//! * **along the epipolar curve** ([`match_along_epipolar`]): without depth,
//!   the partner must lie (within an angle) on the plane through both camera
//!   centres and the feature's ray (for fisheye images the epipolar *curve*;
//!   on the unit sphere a great circle), and the pair is triangulated.
//!
//! Both take the best descriptor distance with Lowe's ratio test and a mutual
//! check (each feature's best partner must choose it back), so one feature
//! joins at most one pair. Descriptor distances come from the caller
//! (`distance(i, j)`), so the matcher knows rays, not descriptors.

use super::super::{triangulate_midpoint, Triangulated};
use nalgebra::Vector3;

/// The features of one camera as rays of the rig frame.
#[derive(Clone, Copy, Debug)]
pub struct ViewRays<'a> {
    /// The camera centre (rig frame, metres).
    pub origin: Vector3<f64>,
    /// Unit directions of its features (rig frame).
    pub dirs: &'a [Vector3<f64>],
}

/// Thresholds of inter-view matching.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct InterViewParams {
    /// Largest angle (radians) between a partner's ray and the epipolar
    /// plane, or between a partner's ray and the predicted point.
    pub max_angle: f64,
    /// Largest descriptor distance of a match (ORB: bits of 256).
    pub max_distance: u32,
    /// Lowe's ratio: the best distance must be below `ratio` times the
    /// second best among the candidates.
    pub ratio: f32,
    /// Smallest parallax (radians) of a triangulated pair.
    pub min_parallax: f64,
    /// Farthest triangulated point (metres from the first camera).
    pub max_depth: f64,
}

impl Default for InterViewParams {
    /// 0.5° (≈ 2 px of the hybrid images), 50 bits, ratio 0.8, 1° parallax
    /// (about 50 m at the rig's 0.85 m between neighbours), 40 m.
    fn default() -> Self {
        Self {
            max_angle: 0.5f64.to_radians(),
            max_distance: 50,
            ratio: 0.8,
            min_parallax: 1f64.to_radians(),
            max_depth: 40.0,
        }
    }
}

/// Best and second-best candidate of a search.
#[derive(Clone, Copy)]
struct Best {
    index: usize,
    distance: u32,
    second: u32,
}

fn best_of(candidates: impl Iterator<Item = (usize, u32)>) -> Option<Best> {
    let mut best: Option<Best> = None;
    for (index, distance) in candidates {
        best = Some(match best {
            None => Best {
                index,
                distance,
                second: u32::MAX,
            },
            Some(b) if distance < b.distance => Best {
                index,
                distance,
                second: b.distance,
            },
            Some(b) => Best {
                second: b.second.min(distance),
                ..b
            },
        });
    }
    best
}

fn accepted(b: &Best, params: &InterViewParams) -> bool {
    b.distance <= params.max_distance
        && (b.second == u32::MAX || (b.distance as f32) < params.ratio * b.second as f32)
}

/// The candidate `(index, distance)` of least descriptor distance, when it
/// passes [`InterViewParams::max_distance`] and Lowe's ratio.
pub(super) fn best_match(
    candidates: impl Iterator<Item = (usize, u32)>,
    params: &InterViewParams,
) -> Option<usize> {
    best_of(candidates)
        .filter(|b| accepted(b, params))
        .map(|b| b.index)
}

/// `sin` of the angle between the unit `dir` and the plane of unit normal `n`.
fn off_plane(n: &Vector3<f64>, dir: &Vector3<f64>) -> f64 {
    n.dot(dir).abs()
}

/// Pairs features of `a` and `b` along their epipolar great circles and
/// triangulates them: `out[i] = Some((j, point))` when feature `i` of `a`
/// and `j` of `b` match (`out` holds one entry per feature of `a`; missing
/// entries are `None`). Returns the number of pairs.
pub fn match_along_epipolar(
    a: &ViewRays<'_>,
    b: &ViewRays<'_>,
    distance: impl Fn(usize, usize) -> u32,
    params: &InterViewParams,
    out: &mut [Option<(usize, Triangulated)>],
) -> usize {
    let baseline = b.origin - a.origin;
    if !(baseline.norm() > 0.0) {
        out.iter_mut().for_each(|o| *o = None);
        return 0;
    }
    let sin_max = libm::sin(params.max_angle);
    let normal = |d: &Vector3<f64>| {
        let n = baseline.cross(d);
        let len = n.norm();
        (len > 1e-12).then(|| n / len)
    };
    let mut pairs = 0;
    for (i, slot) in out.iter_mut().enumerate() {
        *slot = None;
        let Some(da) = a.dirs.get(i) else { continue };
        let Some(n) = normal(da) else { continue };
        let Some(best) = best_of(
            b.dirs
                .iter()
                .enumerate()
                .filter(|(_, db)| off_plane(&n, db) <= sin_max)
                .map(|(j, _)| (j, distance(i, j))),
        ) else {
            continue;
        };
        if !accepted(&best, params) {
            continue;
        }
        // Mutual: among a's features on j's epipolar circle, i is the best.
        let db = &b.dirs[best.index];
        let Some(nb) = normal(db) else { continue };
        let back = best_of(
            a.dirs
                .iter()
                .enumerate()
                .filter(|(_, d)| off_plane(&nb, d) <= sin_max)
                .map(|(k, _)| (k, distance(k, best.index))),
        );
        if back.map(|bk| bk.index) != Some(i) {
            continue;
        }
        if let Some(t) = triangulate_midpoint(
            &a.origin,
            da,
            &b.origin,
            db,
            params.min_parallax,
            params.max_depth,
        ) {
            *slot = Some((best.index, t));
            pairs += 1;
        }
    }
    pairs
}

/// Looks for the features of `a` whose points are known (`points[i]`, rig
/// frame) among the features of `b`: the candidates are those within
/// `max_angle` of the direction from `b`'s centre to the point;
/// `out[i] = Some(j)` on a match. Returns the number of matches.
pub fn match_by_point(
    points: &[Option<Vector3<f64>>],
    b: &ViewRays<'_>,
    distance: impl Fn(usize, usize) -> u32,
    params: &InterViewParams,
    out: &mut [Option<usize>],
) -> usize {
    let cos_max = libm::cos(params.max_angle);
    let mut matches = 0;
    for (i, slot) in out.iter_mut().enumerate() {
        *slot = None;
        let Some(Some(p)) = points.get(i) else {
            continue;
        };
        let to = p - b.origin;
        let len = to.norm();
        if !(len > 0.0) {
            continue;
        }
        let u = to / len;
        let Some(best) = best_of(
            b.dirs
                .iter()
                .enumerate()
                .filter(|(_, d)| d.dot(&u) >= cos_max)
                .map(|(j, _)| (j, distance(i, j))),
        ) else {
            continue;
        };
        if accepted(&best, params) {
            *slot = Some(best.index);
            matches += 1;
        }
    }
    matches
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Points seen by two cameras 0.85 m apart; descriptors are the point's
    /// index (distance 0 for the same point, 100 otherwise).
    fn scene() -> ([Vector3<f64>; 6], Vector3<f64>, Vector3<f64>) {
        (
            [
                Vector3::new(3.0, 0.2, 4.0),
                Vector3::new(5.0, -1.0, 3.0),
                Vector3::new(2.0, 0.5, 8.0),
                Vector3::new(9.0, 0.0, 9.0),
                Vector3::new(4.0, 1.5, 2.0),
                Vector3::new(6.0, -0.3, 5.5),
            ],
            Vector3::new(0.0, 0.0, 0.6),
            Vector3::new(0.6, 0.0, 0.0),
        )
    }

    #[test]
    fn epipolar_search_finds_and_triangulates_every_point() {
        let (pts, oa, ob) = scene();
        let da: [Vector3<f64>; 6] = core::array::from_fn(|i| (pts[i] - oa).normalize());
        // b sees them in reverse order.
        let db: [Vector3<f64>; 6] = core::array::from_fn(|j| (pts[5 - j] - ob).normalize());
        let a = ViewRays {
            origin: oa,
            dirs: &da,
        };
        let b = ViewRays {
            origin: ob,
            dirs: &db,
        };
        let dist = |i: usize, j: usize| if i == 5 - j { 0 } else { 100 };
        let mut out = [None; 6];
        let n = match_along_epipolar(&a, &b, dist, &InterViewParams::default(), &mut out);
        assert_eq!(n, 6);
        for (i, o) in out.iter().enumerate() {
            let (j, t) = o.unwrap();
            assert_eq!(j, 5 - i);
            assert!((t.point - pts[i]).norm() < 1e-9);
        }
    }

    #[test]
    fn off_curve_and_ambiguous_partners_are_refused() {
        let (pts, oa, ob) = scene();
        let da: [Vector3<f64>; 6] = core::array::from_fn(|i| (pts[i] - oa).normalize());
        // Every b ray turned 5° about the baseline: onto another epipolar plane.
        let axis = nalgebra::Unit::new_normalize(ob - oa);
        let r = nalgebra::Rotation3::from_axis_angle(&axis, 5f64.to_radians());
        let db: [Vector3<f64>; 6] = core::array::from_fn(|j| r * (pts[j] - ob).normalize());
        let a = ViewRays {
            origin: oa,
            dirs: &da,
        };
        let b = ViewRays {
            origin: ob,
            dirs: &db,
        };
        let mut out = [None; 6];
        let same = |i: usize, j: usize| if i == j { 0 } else { 100 };
        assert_eq!(
            match_along_epipolar(&a, &b, same, &InterViewParams::default(), &mut out),
            0
        );
        // Exact rays but every descriptor alike: the ratio test refuses
        // wherever two candidates lie on one epipolar circle; none is wrong.
        let db: [Vector3<f64>; 6] = core::array::from_fn(|j| (pts[j] - ob).normalize());
        let b = ViewRays {
            origin: ob,
            dirs: &db,
        };
        let params = InterViewParams {
            max_angle: 20f64.to_radians(),
            ..InterViewParams::default()
        };
        match_along_epipolar(&a, &b, |_, _| 10, &params, &mut out);
        assert!(out
            .iter()
            .flatten()
            .all(|(j, t)| (t.point - pts[*j]).norm() < 1e-9));
    }

    #[test]
    fn depth_guided_search_takes_the_partner_near_the_point() {
        let (pts, _, ob) = scene();
        let db: [Vector3<f64>; 6] = core::array::from_fn(|j| (pts[j] - ob).normalize());
        let b = ViewRays {
            origin: ob,
            dirs: &db,
        };
        let mut points = [None; 6];
        points[1] = Some(pts[1]);
        points[4] = Some(pts[4] + Vector3::new(0.0, 0.0, 0.5)); // depth 0.5 m off: outside 0.5°
        let mut out = [None; 6];
        let n = match_by_point(
            &points,
            &b,
            |i, j| if i == j { 3 } else { 90 },
            &InterViewParams::default(),
            &mut out,
        );
        assert_eq!(n, 1);
        assert_eq!(out[1], Some(1));
        assert_eq!(out[4], None);
    }
}
