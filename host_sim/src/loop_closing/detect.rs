//! The loop detector over the captured keyframes: rig-level bag-of-words
//! query of the keyframe database, a reference score from the keyframe's
//! previous neighbour, temporal consistency, and the circular-shift
//! geometric check.

use super::LoopKeyframe;
use crate::vo::CAMS;
use crate::vocab::places::RIG_WORDS;
use crate::vocab::{default_vocabulary, rig_vectors, RigBow};
use nalgebra::Vector3;
use omnislam_core::loop_closure::{
    check_loop, l1_score, CandidateFeature, ConsistencyParams, GeometricCheckParams, IndexBlock,
    KeyframeDatabase, LoopMatch, QueryFeature, QueryParams, TemporalConsistency,
};
use omnislam_core::math::{Rng, Se3};
use omnislam_core::vo::{Correspondence, RansacParams};
use serde::Serialize;
use std::time::Instant;

/// Most keyframes the detector's database holds.
pub const MAX_KEYFRAMES: usize = 4096;
/// Candidates kept per query.
const CANDIDATES: usize = 8;

/// Settings of [`detect_loops`].
#[derive(Clone, Copy, Debug)]
pub struct DetectParams {
    /// The query's last `recent` keyframes are never candidates …
    pub recent: u32,
    /// … nor those less than this far back along the odometry's path (m):
    /// a street seen ahead stays in the 220° views for tens of metres, so
    /// keyframes just behind score higher than most revisits (a U-turn
    /// passes places 20–60 m of path back: the odometry-agreement rule, not
    /// this one, keeps the longer-range ones out).
    pub recent_path_m: f64,
    /// A candidate scores at least this fraction of the score between the
    /// query and its previous keyframe (which sees the same street from a
    /// few metres on, so the fraction is small) …
    pub reference_ratio: f32,
    /// … and at least this L1 score.
    pub min_score: f32,
    /// A loop is a revisit of a place: a checked pose farther than this
    /// (m) from the candidate is rejected (on a straight street the check
    /// otherwise accepts keyframes 50 m back from far, poorly triangulated
    /// landmarks, with metres of error).
    pub max_distance_m: f64,
    /// A loop must agree with the odometry: the checked `T_cand_query` and
    /// the odometry's own differ in translation by at most this (m) …
    pub drift_m: f64,
    /// … plus this share of the path the odometry travelled between the
    /// two keyframes (its drift). A street seen from 35 m further back can
    /// pass the check with a pose metres off when its landmarks are far;
    /// the odometry, a few per cent off at most, rules that out.
    pub drift_share: f64,
    /// Most loops one query keyframe may close (its consistent candidates
    /// are checked in score order until this many pass): loops of one query
    /// against neighbouring candidates rest on different candidate depth
    /// maps, so their errors partly average out in the pose graph.
    pub loops_per_query: usize,
    /// The loops of one query must agree on where it is: each puts the
    /// query at its candidate's odometry pose composed with its
    /// `T_cand_query`, and a loop whose position is farther than this (m)
    /// from the median of its query's loops (two or more) is dropped. The
    /// candidates of one query are neighbouring keyframes, whose relative
    /// odometry is good to centimetres; a check that locked onto a wrong
    /// pose (one camera without inliers, metres off) stands out.
    pub query_agreement_m: f64,
    /// Check a loop both ways: after the query's features against the
    /// candidate's landmarks (forward), the candidate's features against
    /// the query's landmarks (reverse). The two rest on landmarks made from
    /// different images, so their errors are independent: where both pass
    /// and agree within [`DetectParams::two_way_agreement_m`] the loop
    /// takes the midpoint of the two poses; where the reverse passes and
    /// disagrees, one of them locked onto a wrong pose and the loop is
    /// dropped; where the reverse fails, the forward check stands alone if
    /// it has [`DetectParams::one_way_min_cameras`] supporting cameras (a
    /// check held by two neighbouring cameras can be metres off). See
    /// `docs/loop-closure.md` for the figures.
    pub two_way: bool,
    /// Largest translation (m) between the forward and the reverse pose
    /// of a two-way loop.
    pub two_way_agreement_m: f64,
    /// Supporting cameras a loop needs when its reverse check fails.
    pub one_way_min_cameras: usize,
    /// Temporal consistency of the candidates.
    pub consistency: ConsistencyParams,
    /// The geometric check.
    pub check: GeometricCheckParams,
    /// Seed of the geometric check's RANSAC.
    pub seed: u64,
}

impl Default for DetectParams {
    /// The last 10 keyframes and 20 m of path excluded, a tenth of the
    /// neighbour's score and at least 0.04, groups of ±3 keyframes
    /// confirmed by 2 consecutive queries, the core's check matching at
    /// ratio 0.9 and 80 bits and accepting 70 inliers with 2 cameras of 4
    /// holding 12 each (with keyframes described afresh, true revisits of
    /// the simulator's street reach 73–440 inliers and false ones at most
    /// 43, none with a second camera above 14: `docs/loop-closure.md`),
    /// loops at most 10 m long and within 1 m + 5 % of the path between
    /// them of the odometry, up to 5 loops per query (on the simulator's
    /// whole revisit route 5 brought the closed error from 0.104 to
    /// 0.073 m: `docs/loop-closure.md`), each checked both ways (agreeing
    /// within 0.1 m, or 3 supporting cameras where the reverse fails).
    fn default() -> Self {
        Self {
            recent: 10,
            recent_path_m: 20.0,
            reference_ratio: 0.1,
            min_score: 0.04,
            max_distance_m: 10.0,
            drift_m: 1.0,
            drift_share: 0.05,
            loops_per_query: 5,
            query_agreement_m: 0.3,
            two_way: true,
            two_way_agreement_m: 0.1,
            one_way_min_cameras: 3,
            consistency: ConsistencyParams {
                span: 3,
                required: 2,
                max_gap: 1,
            },
            check: GeometricCheckParams {
                ratio: 0.9,
                max_distance: 80,
                min_inliers: 70,
                min_cameras: 2,
                ransac: RansacParams {
                    min_camera_inliers: 12,
                    ..GeometricCheckParams::default().ransac
                },
                ..GeometricCheckParams::default()
            },
            seed: 1,
        }
    }
}

/// An accepted loop: the query keyframe seen again at the candidate.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct LoopEdge {
    /// Index of the query keyframe (among the keyframes).
    pub query: usize,
    /// Index of the candidate keyframe.
    pub candidate: usize,
    /// Frame set of the query keyframe.
    pub query_frame: usize,
    /// Frame set of the candidate keyframe.
    pub candidate_frame: usize,
    /// Circular shift: query camera `c` saw what candidate camera
    /// `(c + shift) mod 4` saw.
    pub shift: usize,
    /// Inliers of the refined pose, all cameras.
    pub inliers: usize,
    /// Inliers per query camera.
    pub inliers_per_camera: [usize; CAMS],
    /// Bag-of-words L1 score of the pair.
    pub score: f32,
    /// Whether the reverse check confirmed it ([`DetectParams::two_way`]):
    /// its pose is then the midpoint of both checks'.
    pub two_way: bool,
    /// The query rig in the candidate rig's frame (query → candidate).
    #[serde(skip)]
    pub T_cand_query: Se3,
}

/// What [`detect_loops`] found.
#[derive(Clone, Debug, Default, Serialize)]
pub struct Detection {
    /// Accepted loops, in query order.
    pub loops: Vec<LoopEdge>,
    /// Keyframes queried (those with a keyframe before the recent ones).
    pub queries: usize,
    /// Candidates that passed temporal consistency and were checked.
    pub checked: usize,
    /// Of those, rejected by the geometric check or dropped for
    /// disagreeing with the query's other loops.
    pub rejected: usize,
    /// Loops dropped because the query's other loops put it elsewhere
    /// ([`DetectParams::query_agreement_m`]).
    pub disagreeing: usize,
    /// Checks confirmed both ways ([`DetectParams::two_way`]; before the
    /// agreement of a query's loops, like the next two).
    pub two_way: usize,
    /// Loops kept on their forward check alone (the reverse failed, the
    /// forward check had enough cameras).
    pub one_way: usize,
    /// Loops that passed the forward check and were dropped by the reverse
    /// one (it disagreed, or failed where the forward check had too few
    /// cameras); counted in `rejected` too.
    pub contradicted: usize,
    /// Mean database query time, ms.
    pub query_ms: f64,
    /// Mean geometric check time per checked candidate, ms.
    pub check_ms: f64,
}

/// Detects loops among `keyframes` (in order), each query seeing only the
/// keyframes before it. `T_rig_cam` are the rig's cam→rig poses.
pub fn detect_loops(
    keyframes: &[LoopKeyframe],
    T_rig_cam: &[Se3; CAMS],
    params: &DetectParams,
) -> anyhow::Result<Detection> {
    anyhow::ensure!(
        keyframes.len() <= MAX_KEYFRAMES,
        "{} keyframes, the loop detector holds {MAX_KEYFRAMES}",
        keyframes.len()
    );
    let vocabulary = default_vocabulary().map_err(|e| anyhow::anyhow!("vocabulary: {e:?}"))?;
    let documents: Vec<_> = keyframes.iter().map(LoopKeyframe::descriptors).collect();
    let bows: Vec<Box<RigBow>> = rig_vectors(&vocabulary, &documents)?;
    let mut heads = vec![0u32; vocabulary.node_count() as usize];
    let total: usize = bows.iter().map(|b| b.len()).sum();
    let mut blocks =
        vec![IndexBlock::EMPTY; IndexBlock::needed(total, vocabulary.word_count() as usize)];
    let mut db: Box<KeyframeDatabase<'_, MAX_KEYFRAMES>> =
        Box::new(KeyframeDatabase::new(&mut heads, &mut blocks));
    let mut consistency: TemporalConsistency<32> = TemporalConsistency::new(params.consistency);
    let mut rng = Rng::new(params.seed);
    // The reverse checks draw from their own stream, so the forward checks
    // (and which loops they find) are the same with `two_way` on or off.
    let mut reverse_rng = Rng::new(params.seed ^ 0x9e37_79b9_7f4a_7c15);
    let mut out = Detection::default();
    // Path length of the odometry at each keyframe.
    let mut path = Vec::with_capacity(keyframes.len());
    let mut length = 0.0;
    for (i, k) in keyframes.iter().enumerate() {
        if i > 0 {
            length += (k.T_world_rig.translation - keyframes[i - 1].T_world_rig.translation).norm();
        }
        path.push(length);
    }
    let (mut query_s, mut check_s) = (0.0, 0.0);
    for (i, bow) in bows.iter().enumerate() {
        let id = i as u32;
        let before = (path.partition_point(|&p| p <= path[i] - params.recent_path_m) as u32)
            .min(id.saturating_sub(params.recent));
        if before > 0 {
            let reference = l1_score(bow.as_ref(), bows[i - 1].as_ref());
            let min_score = (reference * params.reference_ratio).max(params.min_score);
            let t = Instant::now();
            let mut candidates = Default::default();
            db.query::<RIG_WORDS, CANDIDATES>(
                bow,
                &QueryParams::new(before, min_score),
                &mut candidates,
            );
            query_s += t.elapsed().as_secs_f64();
            out.queries += 1;
            let mut accepted = Default::default();
            consistency
                .update::<CANDIDATES>(id, &candidates, &mut accepted)
                .map_err(|e| anyhow::anyhow!("temporal consistency: {e:?}"))?;
            let mut closed = 0;
            let first = out.loops.len();
            for c in accepted.iter() {
                if closed == params.loops_per_query {
                    break;
                }
                let cand = &keyframes[c.keyframe as usize];
                let t = Instant::now();
                let result = check_pair(&keyframes[i], cand, T_rig_cam, &params.check, &mut rng)?;
                check_s += t.elapsed().as_secs_f64();
                out.checked += 1;
                let travelled = path[i] - path[c.keyframe as usize];
                let forward = result.filter(|m| {
                    m.T_cand_query.translation.norm() <= params.max_distance_m
                        && agrees_with_odometry(m, &keyframes[i], cand, travelled, params)
                });
                let confirmed = match forward {
                    Some(m) if params.two_way => {
                        let t = Instant::now();
                        let reverse = check_pair(
                            cand,
                            &keyframes[i],
                            T_rig_cam,
                            &params.check,
                            &mut reverse_rng,
                        )?;
                        check_s += t.elapsed().as_secs_f64();
                        match two_way_verdict(&m, reverse.as_ref(), params) {
                            LoopVerdict::TwoWay(both) => {
                                out.two_way += 1;
                                Some((both, true))
                            }
                            LoopVerdict::OneWay(forward) => {
                                out.one_way += 1;
                                Some((forward, false))
                            }
                            LoopVerdict::Rejected => {
                                out.contradicted += 1;
                                None
                            }
                        }
                    }
                    other => other.map(|m| (m, false)),
                };
                match confirmed {
                    Some((m, two_way)) => {
                        out.loops.push(LoopEdge {
                            query: i,
                            candidate: c.keyframe as usize,
                            query_frame: keyframes[i].frame,
                            candidate_frame: cand.frame,
                            shift: m.shift,
                            inliers: m.inliers,
                            inliers_per_camera: m.inliers_per_camera,
                            score: c.score,
                            two_way,
                            T_cand_query: m.T_cand_query,
                        });
                        closed += 1;
                    }
                    None => out.rejected += 1,
                }
            }
            let positions: Vec<Vector3<f64>> = out.loops[first..]
                .iter()
                .map(|l| {
                    keyframes[l.candidate]
                        .T_world_rig
                        .compose(&l.T_cand_query)
                        .translation
                })
                .collect();
            let agree = agreeing(&positions, params.query_agreement_m);
            let mut k = 0;
            out.loops.retain(|_| {
                k += 1;
                k <= first || agree[k - 1 - first]
            });
            let dropped = agree.iter().filter(|&&a| !a).count();
            out.rejected += dropped;
            out.disagreeing += dropped;
        }
        db.add(id, bow.as_ref())
            .map_err(|e| anyhow::anyhow!("keyframe database, keyframe {i}: {e:?}"))?;
    }
    out.query_ms = query_s * 1e3 / out.queries.max(1) as f64;
    out.check_ms = check_s * 1e3 / out.checked.max(1) as f64;
    Ok(out)
}

/// Which of one query's loop positions (world, m) lie within `max_m` of
/// their component-wise median: all of them when there are fewer than two
/// (nothing to compare with).
pub fn agreeing(positions: &[Vector3<f64>], max_m: f64) -> Vec<bool> {
    if positions.len() < 2 {
        return vec![true; positions.len()];
    }
    let median = |axis: usize| {
        let mut v: Vec<f64> = positions.iter().map(|p| p[axis]).collect();
        v.sort_by(f64::total_cmp);
        let n = v.len();
        if n % 2 == 1 {
            v[n / 2]
        } else {
            0.5 * (v[n / 2 - 1] + v[n / 2])
        }
    };
    let m = Vector3::new(median(0), median(1), median(2));
    positions.iter().map(|p| (p - m).norm() <= max_m).collect()
}

/// What the reverse check made of a loop ([`DetectParams::two_way`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum LoopVerdict {
    /// Both checks agree: the forward match at the midpoint of the poses.
    TwoWay(LoopMatch<CAMS>),
    /// The reverse failed; the forward match stands alone.
    OneWay(LoopMatch<CAMS>),
    /// The reverse disagreed, or failed where the forward check had too
    /// few supporting cameras.
    Rejected,
}

/// The verdict on a `forward` check (query → candidate) given its
/// `reverse` (candidate → query), under `params`' two-way settings.
pub fn two_way_verdict(
    forward: &LoopMatch<CAMS>,
    reverse: Option<&LoopMatch<CAMS>>,
    params: &DetectParams,
) -> LoopVerdict {
    match reverse {
        Some(r) => two_way_midpoint(forward, r, params.two_way_agreement_m)
            .map_or(LoopVerdict::Rejected, LoopVerdict::TwoWay),
        None if forward.supporting_cameras >= params.one_way_min_cameras => {
            LoopVerdict::OneWay(*forward)
        }
        None => LoopVerdict::Rejected,
    }
}

/// The loop of a `forward` check (query → candidate) confirmed by its
/// `reverse` (candidate → query): the forward match with the midpoint of
/// the two poses, or `None` when their translations differ by more than
/// `max_m` (m). The shift, inliers and cameras stay the forward check's.
pub fn two_way_midpoint(
    forward: &LoopMatch<CAMS>,
    reverse: &LoopMatch<CAMS>,
    max_m: f64,
) -> Option<LoopMatch<CAMS>> {
    let reverse_T_cand_query = reverse.T_cand_query.inverse();
    ((reverse_T_cand_query.translation - forward.T_cand_query.translation).norm() <= max_m).then(
        || LoopMatch {
            T_cand_query: forward.T_cand_query.interpolate(&reverse_T_cand_query, 0.5),
            ..*forward
        },
    )
}

/// Whether the loop `m` of `query` at `candidate` agrees with the
/// odometry's own `T_cand_query` within its drift over the `travelled`
/// metres between them ([`DetectParams::drift_m`],
/// [`DetectParams::drift_share`]).
pub fn agrees_with_odometry(
    m: &LoopMatch<CAMS>,
    query: &LoopKeyframe,
    candidate: &LoopKeyframe,
    travelled: f64,
    params: &DetectParams,
) -> bool {
    let odometry = candidate.T_world_rig.inverse().compose(&query.T_world_rig);
    let drift = params.drift_m + params.drift_share * travelled;
    (m.T_cand_query.translation - odometry.translation).norm() <= drift
}

/// The geometric check of `query` against `candidate`: the accepted
/// shift's support, or `None`.
pub fn check_pair(
    query: &LoopKeyframe,
    candidate: &LoopKeyframe,
    T_rig_cam: &[Se3; CAMS],
    params: &GeometricCheckParams,
    rng: &mut Rng,
) -> anyhow::Result<Option<LoopMatch<CAMS>>> {
    let q: [&[QueryFeature]; CAMS] = core::array::from_fn(|c| query.query[c].as_slice());
    let k: [&[CandidateFeature]; CAMS] =
        core::array::from_fn(|c| candidate.candidate[c].as_slice());
    let n = query.features();
    let mut correspondences = vec![
        Correspondence {
            camera: 0,
            bearing: Vector3::z(),
            point: Vector3::zeros(),
        };
        n
    ];
    let mut flags = vec![false; n];
    let outcome = check_loop(
        &q,
        &k,
        T_rig_cam,
        params,
        rng,
        &mut correspondences,
        &mut flags,
    )
    .map_err(|e| anyhow::anyhow!("geometric check: {e:?}"))?;
    Ok(outcome.accepted_match().copied())
}
