//! Place recognition over a simulated sequence with ground truth: every
//! frame set's rig-level bag-of-words vector queried against the frame
//! sets before it in the keyframe database, the best candidate checked
//! against the true positions. `omnislam vocab eval` and the tests use it.

use super::features::RigDescriptors;
use crate::dataset::Dataset;
use crate::progress::Progress;
use anyhow::Context;
use omnislam_core::loop_closure::database::{Candidate, IndexBlock, KeyframeDatabase, QueryParams};
use omnislam_core::loop_closure::vocabulary::{BowVector, Vocabulary};
use omnislam_core::vo::orb::Descriptor;
use serde::Serialize;
use std::path::Path;
use std::time::Instant;

/// Most words of a rig-level vector (four cameras of up to 1 024 features).
pub const RIG_WORDS: usize = 4096;
/// Most frame sets [`evaluate_places`] puts in its database.
pub const MAX_FRAME_SETS: usize = 8192;

/// A rig-level bag-of-words vector.
pub type RigBow = BowVector<RIG_WORDS>;

/// The rig-level vectors of `documents` (one descriptor list per frame
/// set).
pub fn rig_vectors(
    vocabulary: &Vocabulary<'_>,
    documents: &[Vec<Descriptor>],
) -> anyhow::Result<Vec<Box<RigBow>>> {
    documents
        .iter()
        .map(|d| {
            let mut bow = Box::new(RigBow::new());
            vocabulary
                .transform(d, &mut bow)
                .map_err(|e| anyhow::anyhow!("bag of words: {e:?}"))?;
            Ok(bow)
        })
        .collect()
}

/// Settings of [`evaluate_places`].
#[derive(Clone, Copy, Debug, Serialize)]
pub struct PlaceEval {
    /// Two frame sets show the same place when the rig was within this
    /// distance (metres).
    pub radius_m: f64,
    /// Frame sets just before a query that are not candidates (its recent
    /// neighbours).
    pub recent: usize,
    /// ORB features per camera.
    pub features: usize,
}

impl Default for PlaceEval {
    /// 10 m, the 10 frame sets before, 600 features.
    fn default() -> Self {
        Self {
            radius_m: 10.0,
            recent: 10,
            features: 600,
        }
    }
}

/// The query of one frame set.
#[derive(Clone, Debug, Serialize)]
pub struct PlaceQuery {
    /// The frame set (position in the dataset).
    pub frame: usize,
    /// Whether an earlier frame set (before the recent ones) is within the
    /// radius: a true revisit exists.
    pub revisit: bool,
    /// The best candidate and its score.
    pub best: Option<(usize, f32)>,
    /// Distance from the query to the best candidate (metres).
    pub best_distance_m: Option<f64>,
    /// Rank (0 = best) of the first candidate within the radius.
    pub true_rank: Option<usize>,
    /// Query time (ms).
    pub query_ms: f64,
}

/// What [`evaluate_places`] measured.
#[derive(Clone, Debug, Serialize)]
pub struct PlaceReport {
    /// Frame sets.
    pub frames: usize,
    /// Queries with a true revisit.
    pub revisits: usize,
    /// Of which the best candidate is within the radius.
    pub recalled: usize,
    /// `recalled / revisits`.
    pub recall_at_1: f64,
    /// Of the revisits, the true place among the best 5.
    pub recall_at_5: f64,
    /// Mean distinct words of a frame set's rig-level vector.
    pub mean_words: f64,
    /// Mean best score of the queries with a revisit.
    pub mean_score_revisit: f64,
    /// Mean best score of the queries without one.
    pub mean_score_new_place: f64,
    /// Highest best score of the queries without one.
    pub max_score_new_place: f64,
    /// Mean query time (ms) over the run (the database growing from 0 to
    /// `frames` keyframes).
    pub mean_query_ms: f64,
    /// Query times with [`TIMING_KEYFRAMES`] keyframes in the database
    /// ([`query_times`]).
    pub query_at_1000: QueryTimes,
    /// Per query.
    pub queries: Vec<PlaceQuery>,
}

/// Keyframes in the database of the timing in [`PlaceReport`].
pub const TIMING_KEYFRAMES: usize = 1000;

/// Times of a query (ms): wall clock, and time on the CPU (the thread's
/// run time from `/proc/thread-self/schedstat`, which leaves out the time
/// other processes of a shared machine took; 0 where it cannot be read).
#[derive(Clone, Copy, Debug, Default, Serialize)]
pub struct QueryTimes {
    /// Mean wall-clock time.
    pub mean_ms: f64,
    /// Largest wall-clock time.
    pub max_ms: f64,
    /// Mean time on the CPU.
    pub mean_cpu_ms: f64,
    /// Largest time on the CPU.
    pub max_cpu_ms: f64,
}

/// Nanoseconds this thread has run on a CPU (Linux), if readable.
fn thread_cpu_ns() -> Option<u64> {
    std::fs::read_to_string("/proc/thread-self/schedstat")
        .ok()?
        .split_whitespace()
        .next()?
        .parse()
        .ok()
}

/// Times of a query of each of `vectors` against a database of
/// `keyframes` keyframes made by cycling through `vectors` (a long run's
/// database, from a short sequence).
pub fn query_times(
    vocabulary: &Vocabulary<'_>,
    vectors: &[Box<RigBow>],
    keyframes: usize,
) -> anyhow::Result<QueryTimes> {
    if vectors.is_empty() {
        return Ok(QueryTimes::default());
    }
    let keyframes = keyframes.min(MAX_FRAME_SETS);
    let words: usize = (0..keyframes)
        .map(|i| vectors[i % vectors.len()].len())
        .sum();
    let mut heads = vec![0u32; vocabulary.node_count() as usize];
    let mut entries =
        vec![IndexBlock::EMPTY; IndexBlock::needed(words, vocabulary.word_count() as usize)];
    let mut db: Box<KeyframeDatabase<'_, MAX_FRAME_SETS>> =
        Box::new(KeyframeDatabase::new(&mut heads, &mut entries));
    for i in 0..keyframes {
        db.add(i as u32, vectors[i % vectors.len()].as_ref())
            .map_err(|e| anyhow::anyhow!("database: {e:?}"))?;
    }
    let mut out = Default::default();
    let mut t = QueryTimes::default();
    for v in vectors {
        let cpu = thread_cpu_ns();
        let wall = Instant::now();
        db.query::<RIG_WORDS, 64>(v.as_ref(), &QueryParams::new(u32::MAX, 0.0), &mut out);
        let ms = wall.elapsed().as_secs_f64() * 1e3;
        let cpu_ms = match (cpu, thread_cpu_ns()) {
            (Some(a), Some(b)) => b.saturating_sub(a) as f64 / 1e6,
            _ => 0.0,
        };
        t.mean_ms += ms;
        t.max_ms = t.max_ms.max(ms);
        t.mean_cpu_ms += cpu_ms;
        t.max_cpu_ms = t.max_cpu_ms.max(cpu_ms);
    }
    t.mean_ms /= vectors.len() as f64;
    t.mean_cpu_ms /= vectors.len() as f64;
    Ok(t)
}

/// Queries every frame set of the dataset at `data` (which must have
/// `trajectory_gt.tum`) against the frame sets before its recent ones.
pub fn evaluate_places(
    data: &Path,
    vocabulary: &Vocabulary<'_>,
    eval: &PlaceEval,
    progress: &dyn Progress,
) -> anyhow::Result<PlaceReport> {
    let gt = Dataset::open(data)?
        .load_gt_trajectory()?
        .with_context(|| format!("{} has no trajectory_gt.tum", data.display()))?;
    let mut source = RigDescriptors::open(data, eval.features)?;
    let n = source.len().min(gt.len()).min(MAX_FRAME_SETS);
    progress.start(n);
    let indices: Vec<usize> = (0..n).collect();
    let documents = source.extract(&indices, progress, 0)?;
    progress.finish();
    let vectors = rig_vectors(vocabulary, &documents)?;
    let position = |i: usize| gt[i].T_world_rig.translation;

    let mut heads = vec![0u32; vocabulary.node_count() as usize];
    let total: usize = vectors.iter().map(|v| v.len()).sum();
    let mut entries =
        vec![IndexBlock::EMPTY; IndexBlock::needed(total, vocabulary.word_count() as usize)];
    let mut db: Box<KeyframeDatabase<'_, MAX_FRAME_SETS>> =
        Box::new(KeyframeDatabase::new(&mut heads, &mut entries));
    // The query's fixed-capacity output (the best 64), its type named by
    // the turbofish of `query`.
    let mut candidates = Default::default();
    let mut queries = Vec::with_capacity(n);
    for (i, bow) in vectors.iter().enumerate() {
        let before = i.saturating_sub(eval.recent);
        let revisit = (0..before).any(|j| (position(j) - position(i)).norm() < eval.radius_m);
        let params = QueryParams {
            before_id: before as u32,
            min_score: 0.0,
            min_common_ratio: 0.0,
        };
        let t = Instant::now();
        db.query::<RIG_WORDS, 64>(bow.as_ref(), &params, &mut candidates);
        let query_ms = t.elapsed().as_secs_f64() * 1e3;
        let candidates: &[Candidate] = &candidates;
        let best = candidates.first().map(|c| (c.keyframe as usize, c.score));
        let true_rank = candidates
            .iter()
            .position(|c| (position(c.keyframe as usize) - position(i)).norm() < eval.radius_m);
        queries.push(PlaceQuery {
            frame: i,
            revisit,
            best,
            best_distance_m: best.map(|(j, _)| (position(j) - position(i)).norm()),
            true_rank,
            query_ms,
        });
        db.add(i as u32, bow.as_ref())
            .map_err(|e| anyhow::anyhow!("database: {e:?}"))?;
    }
    let with: Vec<&PlaceQuery> = queries.iter().filter(|q| q.revisit).collect();
    let without: Vec<&PlaceQuery> = queries
        .iter()
        .filter(|q| !q.revisit && q.best.is_some())
        .collect();
    let recalled = with.iter().filter(|q| q.true_rank == Some(0)).count();
    let top5 = with
        .iter()
        .filter(|q| q.true_rank.is_some_and(|r| r < 5))
        .count();
    let mean = |qs: &[&PlaceQuery]| {
        let s: f64 = qs
            .iter()
            .filter_map(|q| q.best.map(|b| f64::from(b.1)))
            .sum();
        s / qs.len().max(1) as f64
    };
    Ok(PlaceReport {
        frames: n,
        revisits: with.len(),
        recalled,
        recall_at_1: recalled as f64 / with.len().max(1) as f64,
        recall_at_5: top5 as f64 / with.len().max(1) as f64,
        mean_words: vectors.iter().map(|v| v.len()).sum::<usize>() as f64 / n.max(1) as f64,
        mean_score_revisit: mean(&with),
        mean_score_new_place: mean(&without),
        max_score_new_place: without
            .iter()
            .filter_map(|q| q.best.map(|b| f64::from(b.1)))
            .fold(0.0, f64::max),
        mean_query_ms: queries.iter().map(|q| q.query_ms).sum::<f64>() / n.max(1) as f64,
        query_at_1000: query_times(vocabulary, &vectors, TIMING_KEYFRAMES)?,
        queries,
    })
}
