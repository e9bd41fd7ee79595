//! The odometry's tracks against the simulator's truth (`omnislam vo
//! --track-truth`): how far KLT's tracks are from the scene points they
//! started on.
//!
//! A track is born where ORB found its corner (age 0); its scene point is
//! where the ray of that pixel, cast from the true camera pose into the
//! simulator's world, meets the first surface. In every later frame set the
//! track's pixel is compared with where that point projects through the
//! true pose (both in the hybrid image, pixels), for the tracks that have a
//! landmark (those the pose is estimated from). Tracks are known by their
//! camera and birth descriptor. The error of a track grows with its age
//! (KLT follows the patch from frame to frame, so its errors add up), and
//! its first step says how well one KLT step matches a deforming patch,
//! which depends most on the point's range: both are summarised here.
//!
//! Corners on a silhouette (a foreground edge against the background) have
//! a birth point on one surface and a patch that moves with the other, so
//! a share of tracks is off by pixels from the start; medians and the 90th
//! percentile are reported, not means.

use crate::dataset::Dataset;
use crate::sim::ground_truth::distance_along;
use crate::sim::scenes::{self, SceneKind, SceneParams};
use crate::sim::world::World;
use anyhow::{bail, Context};
use nalgebra::Vector3;
use omnislam_core::math::Se3;
use omnislam_core::vo::hybrid::HybridProjection;
use omnislam_core::vo::odometry::Track;
use serde::Serialize;
use std::collections::HashMap;

/// Upper ends (exclusive) of the age groups, frame sets; the last is open.
const AGE_ENDS: [u32; 6] = [2, 4, 8, 16, 32, 64];
/// Upper ends (exclusive) of the range groups of first steps, metres.
const RANGE_ENDS: [f64; 3] = [5.0, 10.0, 20.0];

/// A track's birth: its scene point (world, metres).
#[derive(Clone, Copy, Debug)]
struct Birth {
    point: Vector3<f64>,
    /// The track's error in the frame set before, pixels.
    last_error: Option<[f64; 2]>,
}

/// Collects the comparison over a run.
pub struct TrackTruth {
    world: World,
    /// By camera and birth descriptor; `None` when two tracks were born
    /// with the same (they are told apart by nothing, so neither counts).
    births: HashMap<(u8, [u8; 32]), Option<Birth>>,
    /// Per age group: `|error|` of every comparison, and the change of the
    /// error from one frame set to the next.
    errors: Vec<Vec<f64>>,
    steps: Vec<Vec<f64>>,
    /// First steps (age 1) per range group.
    first: Vec<Vec<f64>>,
}

/// The figures of one group.
#[derive(Clone, Debug, Serialize)]
pub struct ErrorFigures {
    /// The group: `"age 1"`, `"age 2-3"`, …, `"range < 5 m"`, ….
    pub group: String,
    /// Comparisons.
    pub count: usize,
    /// Median `|error|`, pixels.
    pub median_px: f64,
    /// 90th percentile of `|error|`, pixels.
    pub p90_px: f64,
    /// Share of comparisons more than 2 px off.
    pub beyond_2px: f64,
    /// Median change of the error from the frame set before, pixels (age
    /// groups only: the error KLT adds per step).
    pub median_step_px: Option<f64>,
}

/// What [`TrackTruth::summary`] reports.
#[derive(Clone, Debug, Serialize)]
pub struct TrackTruthSummary {
    /// Tracks whose birth point was found (and whose birth descriptor no
    /// other track of the camera shared).
    pub tracks: usize,
    /// By the track's age.
    pub by_age: Vec<ErrorFigures>,
    /// First steps (age 1) by the scene point's range from the camera.
    pub first_step_by_range: Vec<ErrorFigures>,
}

impl TrackTruth {
    /// The comparison for a dataset that `omnislam sim` wrote (its
    /// `scene.json` names the scene, the seed and the loop length, from
    /// which the world is built again).
    pub fn for_dataset(data: &Dataset) -> anyhow::Result<Self> {
        let Some(scene) = data.scene_json()? else {
            bail!("--track-truth needs a dataset of `omnislam sim` (no scene.json)");
        };
        let p = &scene["scene_params"];
        let kind: SceneKind = p["kind"]
            .as_str()
            .context("scene.json: scene_params.kind")?
            .parse()
            .map_err(anyhow::Error::msg)?;
        let seed = p["seed"]
            .as_u64()
            .context("scene.json: scene_params.seed")?;
        let params = SceneParams {
            loop_length: p["loop_length"].as_f64(),
            ..SceneParams::new(kind, seed)
        };
        Ok(Self {
            world: scenes::build(&params).world,
            births: HashMap::new(),
            errors: vec![Vec::new(); AGE_ENDS.len() + 1],
            steps: vec![Vec::new(); AGE_ENDS.len() + 1],
            first: vec![Vec::new(); RANGE_ENDS.len() + 1],
        })
    }

    /// Compares the tracks of one frame set, the rig truly at `T_world_rig`
    /// with cameras at `T_rig_cam` and hybrid images `hybrid`.
    pub fn observe(
        &mut self,
        T_world_rig: &Se3,
        T_rig_cam: &[Se3],
        hybrid: &[HybridProjection],
        tracks: &[Track],
    ) {
        for t in tracks {
            let c = usize::from(t.camera);
            let (Some(extrinsics), Some(h)) = (T_rig_cam.get(c), hybrid.get(c)) else {
                continue;
            };
            let T_world_cam = T_world_rig.compose(extrinsics);
            let key = (t.camera, t.descriptor.0);
            if t.age == 0 {
                let dir = T_world_cam.rotation.act(&t.bearing);
                let o = T_world_cam.translation;
                if let Some(r) = distance_along(&self.world, [o.x, o.y, o.z], [dir.x, dir.y, dir.z])
                {
                    let birth = Birth {
                        point: o + dir * r,
                        last_error: None,
                    };
                    self.births
                        .entry(key)
                        .and_modify(|b| *b = None)
                        .or_insert(Some(birth));
                }
                continue;
            }
            if t.landmark.is_none() {
                continue;
            }
            let Some(Some(birth)) = self.births.get_mut(&key) else {
                continue;
            };
            let in_cam = T_world_cam.inverse().transform_point(&birth.point);
            let Some(truth) = h.bearing_to_pixel(&in_cam.normalize()) else {
                continue;
            };
            let e = [
                f64::from(t.pixel[0]) - truth.x,
                f64::from(t.pixel[1]) - truth.y,
            ];
            let size = e[0].hypot(e[1]);
            let group = AGE_ENDS.iter().take_while(|&&end| t.age >= end).count();
            self.errors[group].push(size);
            if let Some(l) = birth.last_error.replace(e) {
                self.steps[group].push((e[0] - l[0]).hypot(e[1] - l[1]));
            }
            if t.age == 1 {
                let range = in_cam.norm();
                let r = RANGE_ENDS.iter().take_while(|&&end| range >= end).count();
                self.first[r].push(size);
            }
        }
    }

    /// The figures so far.
    pub fn summary(&self) -> TrackTruthSummary {
        let mut by_age = Vec::new();
        for (g, errors) in self.errors.iter().enumerate() {
            let lo = if g == 0 { 1 } else { AGE_ENDS[g - 1] };
            let group = match AGE_ENDS.get(g) {
                Some(&2) => "age 1".to_string(),
                Some(end) => format!("age {lo}-{}", end - 1),
                None => format!("age {lo}+"),
            };
            // A first comparison has no step before it.
            let steps = (g > 0).then(|| &self.steps[g]);
            by_age.push(figures(group, errors, steps));
        }
        let mut first_step_by_range = Vec::new();
        for (g, errors) in self.first.iter().enumerate() {
            let group = match (g.checked_sub(1).map(|i| RANGE_ENDS[i]), RANGE_ENDS.get(g)) {
                (None, Some(hi)) => format!("range < {hi} m"),
                (Some(lo), Some(hi)) => format!("range {lo}-{hi} m"),
                (Some(lo), None) => format!("range >= {lo} m"),
                (None, None) => unreachable!("at least one range end"),
            };
            first_step_by_range.push(figures(group, errors, None));
        }
        TrackTruthSummary {
            tracks: self.births.values().flatten().count(),
            by_age,
            first_step_by_range,
        }
    }
}

/// Median, 90th percentile and share beyond 2 px of `errors`.
fn figures(group: String, errors: &[f64], steps: Option<&Vec<f64>>) -> ErrorFigures {
    let mut e = errors.to_vec();
    ErrorFigures {
        group,
        count: e.len(),
        median_px: quantile(&mut e, 0.5),
        p90_px: quantile(&mut e, 0.9),
        beyond_2px: e.iter().filter(|&&v| v > 2.0).count() as f64 / e.len().max(1) as f64,
        median_step_px: steps.map(|s| quantile(&mut s.clone(), 0.5)),
    }
}

/// The `q` quantile (nearest rank) of `v`, NaN when empty.
fn quantile(v: &mut [f64], q: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * q).round() as usize]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_and_groups() {
        let mut v = vec![3.0, 1.0, 2.0, 5.0, 4.0];
        assert_eq!(quantile(&mut v, 0.5), 3.0);
        assert_eq!(quantile(&mut v, 0.9), 5.0);
        assert!(quantile(&mut [], 0.5).is_nan());
        let f = figures("g".into(), &[0.5, 2.5, 3.0, 1.0], Some(&vec![0.1, 0.3]));
        assert_eq!(f.count, 4);
        assert_eq!(f.beyond_2px, 0.5);
        assert_eq!(f.median_step_px, Some(0.3));
    }
}
