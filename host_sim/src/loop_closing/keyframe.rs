//! What a keyframe keeps for loop closing: its pose, its features with
//! landmarks in its own rig frame, and its rig-level descriptors.

use crate::vo::{RigOdometry, CAMS};
use omnislam_core::loop_closure::{CandidateFeature, QueryFeature};
use omnislam_core::math::Se3;
use omnislam_core::vo::orb::Descriptor;

/// A keyframe as the loop closer sees it.
#[derive(Clone, Debug)]
pub struct LoopKeyframe {
    /// Index of its frame set in the run.
    pub frame: usize,
    /// Its pose estimated by the odometry (rig → world).
    pub T_world_rig: Se3,
    /// Per camera, the tracks with a landmark: bearing and descriptor (the
    /// query side of the geometric check).
    pub query: [Vec<QueryFeature>; CAMS],
    /// Per camera, the same tracks with their landmark in this keyframe's
    /// rig frame (the candidate side).
    pub candidate: [Vec<CandidateFeature>; CAMS],
}

impl LoopKeyframe {
    /// The keyframe the odometry has just made at frame set `frame`.
    pub fn capture(frame: usize, odometry: &RigOdometry) -> Self {
        let T_world_rig = *odometry.pose();
        let T_rig_world = T_world_rig.inverse();
        let mut kf = Self {
            frame,
            T_world_rig,
            query: Default::default(),
            candidate: Default::default(),
        };
        for t in odometry.tracks() {
            let (Some(id), c) = (t.landmark, t.camera as usize) else {
                continue;
            };
            let Some(landmark) = odometry.landmarks().get(id) else {
                continue;
            };
            if c >= CAMS {
                continue;
            }
            kf.query[c].push(QueryFeature {
                bearing: t.bearing,
                descriptor: t.descriptor,
            });
            kf.candidate[c].push(CandidateFeature {
                point: T_rig_world.transform_point(&landmark.point),
                descriptor: t.descriptor,
            });
        }
        kf
    }

    /// The descriptors of all four cameras (the rig-level query).
    pub fn descriptors(&self) -> Vec<Descriptor> {
        self.query
            .iter()
            .flat_map(|q| q.iter().map(|f| f.descriptor))
            .collect()
    }

    /// Features with a landmark, all cameras.
    pub fn features(&self) -> usize {
        self.query.iter().map(Vec::len).sum()
    }
}
