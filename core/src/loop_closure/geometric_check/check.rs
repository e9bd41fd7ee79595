//! [`check_loop`]: descriptor matching per circular shift, P3P RANSAC and
//! pose-only refinement, and the acceptance rule.

use crate::math::{Rng, Se3};
use crate::vo::orb::Descriptor;
use crate::vo::{
    ransac_rig_pose, refine_rig_pose, Correspondence, PoseBaParams, RansacError, RansacParams,
};
use nalgebra::Vector3;

/// A feature of the query keyframe: what one camera saw.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct QueryFeature {
    /// Unit bearing in the observing camera's frame.
    pub bearing: Vector3<f64>,
    /// Its ORB descriptor.
    pub descriptor: Descriptor,
}

/// A feature of the candidate keyframe with its landmark.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CandidateFeature {
    /// The landmark in the candidate keyframe's rig frame (metres).
    pub point: Vector3<f64>,
    /// Its ORB descriptor.
    pub descriptor: Descriptor,
}

/// Settings of [`check_loop`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GeometricCheckParams {
    /// Lowe's ratio: a match is kept when strictly closer than this times
    /// the second nearest in the same candidate camera (in `(0, 1]`).
    pub ratio: f32,
    /// Hamming distance above which no match is kept (bits).
    pub max_distance: u32,
    /// The RANSAC of each shift; its `min_camera_inliers` is also the
    /// inliers a camera needs after refinement to count as supporting.
    pub ransac: RansacParams,
    /// The refinement of the best hypothesis of each shift (its
    /// `start_from_flags` is forced on: it starts from RANSAC's inliers).
    pub refine: PoseBaParams,
    /// Inliers (all cameras) the best shift needs to be accepted.
    pub min_inliers: usize,
    /// Supporting cameras the best shift needs to be accepted (≥ 1).
    pub min_cameras: usize,
}

impl Default for GeometricCheckParams {
    /// Ratio 0.8, at most 64 bits; RANSAC at 1.5° (the landmarks carry the
    /// odometry's triangulation error), 99.9 %, 300 samples, 8 inliers to
    /// support a camera; 4 rounds of refinement; 40 inliers over 2 cameras
    /// to accept.
    fn default() -> Self {
        Self {
            ratio: 0.8,
            max_distance: 64,
            ransac: RansacParams {
                threshold: 1.5f64.to_radians(),
                confidence: 0.999,
                max_iterations: 300,
                min_camera_inliers: 8,
            },
            refine: PoseBaParams {
                inlier_threshold: 1.5f64.to_radians(),
                ..PoseBaParams::default()
            },
            min_inliers: 40,
            min_cameras: 2,
        }
    }
}

/// Why [`check_loop`] could not check a candidate (a rejected candidate is
/// not an error: see [`ShiftOutcome::accepted`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum GeometricCheckError {
    /// A parameter is out of range (ratio, `min_cameras`, or the RANSAC's
    /// and refinement's own).
    InvalidParameters,
    /// The correspondence or flag buffer is too short for one shift's
    /// matches; the check would have dropped some.
    BufferTooShort {
        /// Matches of the shift that overflowed so far.
        needed: usize,
        /// The shorter of the two buffers.
        have: usize,
    },
}

/// A shift's geometric support.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LoopMatch<const N: usize> {
    /// The shift `s`: query camera `c` saw what candidate camera
    /// `(c + s) mod N` saw.
    pub shift: usize,
    /// The query keyframe's rig in the candidate keyframe's rig frame
    /// (query rig → candidate rig).
    pub T_cand_query: Se3,
    /// Descriptor matches of the shift.
    pub matches: usize,
    /// Inliers after refinement, all cameras.
    pub inliers: usize,
    /// Inliers of each query camera after refinement.
    pub inliers_per_camera: [usize; N],
    /// Query cameras with at least `ransac.min_camera_inliers` inliers.
    pub supporting_cameras: usize,
    /// Root mean square angle of the inliers (radians).
    pub rms_error: f64,
}

/// What [`check_loop`] found over all shifts.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ShiftOutcome<const N: usize> {
    /// The best shift (most supporting cameras, then most inliers), if any
    /// shift gave a pose.
    pub best: Option<LoopMatch<N>>,
    /// Whether the best shift passes the acceptance rule.
    pub accepted: bool,
    /// Inliers of each shift after refinement (0 where no pose was found).
    pub inliers_per_shift: [usize; N],
    /// Descriptor matches of each shift.
    pub matches_per_shift: [usize; N],
}

impl<const N: usize> ShiftOutcome<N> {
    /// The accepted shift's support, or `None` when rejected.
    pub fn accepted_match(&self) -> Option<&LoopMatch<N>> {
        self.best.as_ref().filter(|_| self.accepted)
    }
}

/// The index of the nearest of `train` to `q` when it passes the distance
/// and ratio tests.
fn nearest(q: &Descriptor, train: &[CandidateFeature], ratio: f32, max: u32) -> Option<usize> {
    let (mut best, mut second, mut best_i) = (u32::MAX, u32::MAX, 0);
    for (i, t) in train.iter().enumerate() {
        let d = q.hamming(&t.descriptor);
        if d < best {
            second = best;
            best = d;
            best_i = i;
        } else if d < second {
            second = d;
        }
    }
    let passes_ratio = second == u32::MAX || (best as f32) < ratio * second as f32;
    (best <= max && passes_ratio).then_some(best_i)
}

/// Checks a loop candidate geometrically (see the module documentation).
///
/// `query[c]` are query camera `c`'s features, `candidate[c]` candidate
/// camera `c`'s with landmarks in the candidate's rig frame; `T_rig_cam`
/// the rig's cam→rig poses (the same rig for both). `correspondences` and
/// `flags` are the caller's scratch, long enough for one shift's matches
/// (at most the number of query features). `rng` seeds every shift's
/// RANSAC, so the check is deterministic.
pub fn check_loop<const N: usize>(
    query: &[&[QueryFeature]; N],
    candidate: &[&[CandidateFeature]; N],
    T_rig_cam: &[Se3; N],
    params: &GeometricCheckParams,
    rng: &mut Rng,
    correspondences: &mut [Correspondence],
    flags: &mut [bool],
) -> Result<ShiftOutcome<N>, GeometricCheckError> {
    if !(params.ratio > 0.0 && params.ratio <= 1.0) || params.min_cameras == 0 {
        return Err(GeometricCheckError::InvalidParameters);
    }
    let capacity = correspondences.len().min(flags.len());
    let mut outcome = ShiftOutcome {
        best: None,
        accepted: false,
        inliers_per_shift: [0; N],
        matches_per_shift: [0; N],
    };
    let refine = PoseBaParams {
        start_from_flags: true,
        ..params.refine
    };
    for shift in 0..N {
        let mut n = 0usize;
        for (c, features) in query.iter().enumerate() {
            let train = candidate[(c + shift) % N];
            for f in features.iter() {
                if let Some(j) = nearest(&f.descriptor, train, params.ratio, params.max_distance) {
                    if n == capacity {
                        return Err(GeometricCheckError::BufferTooShort {
                            needed: n + 1,
                            have: capacity,
                        });
                    }
                    correspondences[n] = Correspondence {
                        camera: c,
                        bearing: f.bearing,
                        point: train[j].point,
                    };
                    n += 1;
                }
            }
        }
        outcome.matches_per_shift[shift] = n;
        let corr = &correspondences[..n];
        let flags = &mut flags[..n];
        let hypothesis = match ransac_rig_pose(corr, T_rig_cam, &params.ransac, rng, flags) {
            Ok(h) => h,
            Err(RansacError::InvalidParameters) => {
                return Err(GeometricCheckError::InvalidParameters)
            }
            Err(_) => continue,
        };
        let refined =
            match refine_rig_pose(corr, T_rig_cam, &hypothesis.T_world_rig, &refine, flags) {
                Ok(r) => r,
                Err(crate::vo::PoseBaError::InvalidParameters) => {
                    return Err(GeometricCheckError::InvalidParameters)
                }
                Err(_) => continue,
            };
        let min_camera = params.ransac.min_camera_inliers.max(1);
        let supporting_cameras = refined
            .inliers_per_camera
            .iter()
            .filter(|&&k| k >= min_camera)
            .count();
        outcome.inliers_per_shift[shift] = refined.inliers;
        let candidate_match = LoopMatch {
            shift,
            T_cand_query: refined.T_world_rig,
            matches: n,
            inliers: refined.inliers,
            inliers_per_camera: refined.inliers_per_camera,
            supporting_cameras,
            rms_error: refined.rms_inlier_error,
        };
        let better = match &outcome.best {
            None => true,
            Some(b) => (supporting_cameras, refined.inliers) > (b.supporting_cameras, b.inliers),
        };
        if better {
            outcome.best = Some(candidate_match);
        }
    }
    outcome.accepted = outcome.best.is_some_and(|b| {
        b.inliers >= params.min_inliers && b.supporting_cameras >= params.min_cameras
    });
    Ok(outcome)
}
