//! Recovery of the tracks when KLT lost most of them: a pose from the
//! tracks' descriptors matched to fresh ORB features, and KLT again from
//! that pose.
//!
//! KLT starts each feature where the constant-velocity prediction puts it.
//! A turn that speeds up (a U-turn entered at speed, a hand-held rig
//! jolted) moves the features tens of pixels from there, most tracks fail,
//! and the few that converge — often onto the wrong corner near the
//! prediction — can agree on a pose metres off. Matching descriptors needs
//! no prediction: every track with a landmark looks for the fresh ORB
//! corner of its camera with the nearest descriptor (the inter-view
//! matching's distance, a looser ratio), and multi-view P3P RANSAC finds
//! the pose those matches agree on. Descriptors taken when each feature was
//! first seen match only a tenth or so of the tracks in such a turn, too
//! few to trust as the pose, but enough to predict it: KLT then runs again
//! from that prediction and the pose is estimated from its tracks as
//! usual. It costs one ORB extraction per camera and a second KLT, on
//! those frame sets only.

use super::interview::best_match;
use super::odometry::{CameraFrame, OdometryScratch};
use super::{InterViewParams, Odometry};
use crate::math::Se3;
use crate::vo::{ransac_rig_pose, Correspondence, RansacParams};

/// Fewest RANSAC inliers of the descriptor matches for a prediction.
const RECOVERY_MIN_INLIERS: usize = 12;

/// Samples RANSAC may draw: a fifth of the matches or fewer are right in
/// such a turn, and a P3P sample of three is all right once in 125 draws.
const RECOVERY_ITERATIONS: u32 = 4000;

/// Lowe's ratio of the recovery's matching: looser than the inter-view
/// matching's, as RANSAC sorts the matches and a prediction needs only some.
const RECOVERY_RATIO: f32 = 0.9;

impl<const CAMS: usize, const T: usize, const M: usize, const K: usize, const O: usize>
    Odometry<CAMS, T, M, K, O>
{
    /// The pose (rig → world) that the tracks' descriptors matched to the
    /// ORB features of `cur` agree on, when RANSAC finds one with at least
    /// [`RECOVERY_MIN_INLIERS`]; a prediction for KLT, not a pose to report.
    pub(super) fn recovered_prediction<const L: usize>(
        &mut self,
        cur: &[Option<CameraFrame<'_, L>>; CAMS],
        scratch: &mut OdometryScratch<'_>,
    ) -> Option<Se3> {
        let matching = InterViewParams {
            ratio: RECOVERY_RATIO,
            ..self.params.interview
        };
        self.correspondences.clear();
        for (c, frame) in cur.iter().enumerate() {
            let (Some(frame), Some(hybrid)) = (frame, self.hybrid.get(c)) else {
                continue;
            };
            let Some(image) = frame.pyramid.level(0) else {
                continue;
            };
            let mask = frame.mask.map(|m| m.view().data());
            if self
                .orb
                .extract(image, mask, scratch.orb, &mut self.keypoints)
                .is_err()
            {
                continue;
            }
            for t in self.tracks.iter().filter(|t| usize::from(t.camera) == c) {
                let Some(landmark) = t.landmark.and_then(|id| self.landmarks.get(id)) else {
                    continue;
                };
                let candidates = self
                    .keypoints
                    .iter()
                    .enumerate()
                    .map(|(k, kp)| (k, kp.descriptor.hamming(&t.descriptor)));
                let Some(kp) = best_match(candidates, &matching).map(|k| &self.keypoints[k]) else {
                    continue;
                };
                if let Some(bearing) = hybrid.pixel_to_bearing(f64::from(kp.x), f64::from(kp.y)) {
                    // Capacity: at most T tracks, so at most T matches.
                    let _ = self.correspondences.push(Correspondence {
                        camera: c,
                        bearing,
                        point: landmark.point,
                    });
                }
            }
        }
        if self.correspondences.len() < RECOVERY_MIN_INLIERS {
            return None;
        }
        self.inliers.clear();
        let _ = self.inliers.resize(self.correspondences.len(), false);
        let found = ransac_rig_pose(
            &self.correspondences,
            &self.T_rig_cam,
            &RansacParams {
                max_iterations: self.params.ransac.max_iterations.max(RECOVERY_ITERATIONS),
                ..self.params.ransac
            },
            &mut self.rng,
            &mut self.inliers,
        )
        .ok()?;
        (found.inliers >= RECOVERY_MIN_INLIERS).then_some(found.T_world_rig)
    }
}
