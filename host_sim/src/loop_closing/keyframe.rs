//! What a keyframe keeps for loop closing: its pose, ORB features detected
//! afresh in its four images (the query side), and its features with a
//! landmark in its own rig frame (the candidate side).

use crate::vo::{orb_scratch_bytes, RigOdometry, CAMS, LEVELS};
use omnislam_core::loop_closure::{CandidateFeature, QueryFeature};
use omnislam_core::math::Se3;
use omnislam_core::vo::hybrid::HybridProjection;
use omnislam_core::vo::odometry::CameraFrame;
use omnislam_core::vo::orb::{Descriptor, Keypoint, OrbExtractor, OrbParams};

/// Most ORB features per camera the loop closer detects at a keyframe.
pub const MAX_KEYPOINTS: usize = 1024;

/// A keyframe as the loop closer sees it.
#[derive(Clone, Debug)]
pub struct LoopKeyframe {
    /// Index of its frame set in the run.
    pub frame: usize,
    /// Its pose estimated by the odometry (rig → world).
    pub T_world_rig: Se3,
    /// Per camera, the ORB features of its image: bearing and descriptor
    /// (the query side of the geometric check and the bag of words).
    pub query: [Vec<QueryFeature>; CAMS],
    /// Per camera, the tracks with a landmark, the landmark in this
    /// keyframe's rig frame (the candidate side).
    pub candidate: [Vec<CandidateFeature>; CAMS],
}

/// The ORB detector of the loop closer, with its buffers.
///
/// A track keeps the descriptor of its first sight (the odometry's
/// inter-view matching and recovery want that one), so by a keyframe it
/// describes a patch seen up to tens of metres before. The loop closer
/// describes each keyframe afresh instead: it detects ORB features in the
/// keyframe's hybrid images with the odometry's own settings (the same
/// corners the odometry snapped its tracks to) and gives a track the
/// descriptor of the corner it sits on.
pub struct KeyframeOrb {
    extractor: OrbExtractor,
    hybrid: [HybridProjection; CAMS],
    scratch: Vec<u8>,
    keypoints: Box<heapless::Vec<Keypoint, MAX_KEYPOINTS>>,
}

impl KeyframeOrb {
    /// A detector of `params` for images of the `hybrid` projections.
    pub fn new(hybrid: &[HybridProjection; CAMS], params: OrbParams) -> anyhow::Result<Self> {
        anyhow::ensure!(
            params.features <= MAX_KEYPOINTS,
            "{} ORB features per camera, the loop closer holds {MAX_KEYPOINTS}",
            params.features
        );
        Ok(Self {
            extractor: OrbExtractor::new(params),
            hybrid: *hybrid,
            scratch: vec![0; orb_scratch_bytes(hybrid, &params)?],
            keypoints: Box::default(),
        })
    }
}

impl LoopKeyframe {
    /// The keyframe the odometry has just made at frame set `frame` from
    /// the images `cur`.
    pub fn capture(
        frame: usize,
        odometry: &RigOdometry,
        cur: &[Option<CameraFrame<'_, LEVELS>>; CAMS],
        orb: &mut KeyframeOrb,
    ) -> Self {
        let T_world_rig = *odometry.pose();
        let T_rig_world = T_world_rig.inverse();
        let mut kf = Self {
            frame,
            T_world_rig,
            query: Default::default(),
            candidate: Default::default(),
        };
        for (c, f) in cur.iter().enumerate() {
            let Some(f) = f else { continue };
            let Some(image) = f.pyramid.level(0) else {
                continue;
            };
            let mask = f.mask.map(|m| m.view().data());
            if orb
                .extractor
                .extract(image, mask, &mut orb.scratch, &mut orb.keypoints)
                .is_err()
            {
                continue;
            }
            for kp in orb.keypoints.iter() {
                let Some(bearing) =
                    orb.hybrid[c].pixel_to_bearing(f64::from(kp.x), f64::from(kp.y))
                else {
                    continue;
                };
                kf.query[c].push(QueryFeature {
                    bearing,
                    descriptor: kp.descriptor,
                });
            }
            for t in odometry
                .tracks()
                .iter()
                .filter(|t| usize::from(t.camera) == c)
            {
                let Some(landmark) = t.landmark.and_then(|id| odometry.landmarks().get(id)) else {
                    continue;
                };
                kf.candidate[c].push(CandidateFeature {
                    point: T_rig_world.transform_point(&landmark.point),
                    descriptor: corner_at(&orb.keypoints, t.pixel).unwrap_or(t.descriptor),
                });
            }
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

    /// Query features, all cameras.
    pub fn features(&self) -> usize {
        self.query.iter().map(Vec::len).sum()
    }
}

/// The descriptor of the corner at `pixel` (within a hundredth of a pixel:
/// a track snapped to a corner sits exactly on it), if there is one.
fn corner_at(keypoints: &[Keypoint], pixel: [f32; 2]) -> Option<Descriptor> {
    keypoints
        .iter()
        .find(|k| (k.x - pixel[0]).abs() < 0.01 && (k.y - pixel[1]).abs() < 0.01)
        .map(|k| k.descriptor)
}
