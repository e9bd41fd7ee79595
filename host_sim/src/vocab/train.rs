//! `omnislam vocab train` as a library call: ORB descriptors of every
//! frame set of the given datasets, a tree by hierarchical k-medians, each
//! word's IDF over the frame sets, written as a vocabulary file.

use super::features::RigDescriptors;
use super::kmeans::build_tree;
use crate::progress::Progress;
use anyhow::Context;
use omnislam_core::loop_closure::vocabulary::{
    file_len, write_vocabulary, Node, Vocabulary, MAX_BRANCHING, MAX_DEPTH,
};
use omnislam_core::vo::orb::Descriptor;
use serde::Serialize;
use std::path::PathBuf;
use std::time::Instant;

/// What to train on and how.
#[derive(Clone, Debug)]
pub struct TrainJob {
    /// Dataset folders (OmniMVS layout); every frame set of each is one
    /// training document.
    pub data: Vec<PathBuf>,
    /// The vocabulary file to write.
    pub out: PathBuf,
    /// Branching factor `k`.
    pub branching: usize,
    /// Depth `L` (levels below the root).
    pub depth: usize,
    /// ORB features per camera image.
    pub features: usize,
    /// Seed of the k-means++ draws.
    pub seed: u64,
    /// Use only every `stride`-th frame set of each dataset (1: all).
    pub stride: usize,
}

impl TrainJob {
    /// Training on `data` into `out` with the shipped vocabulary's
    /// settings: `k = 8`, `L = 5`, 600 features per camera, seed 1, every
    /// frame set.
    pub fn new(data: Vec<PathBuf>, out: PathBuf) -> Self {
        Self {
            data,
            out,
            branching: 8,
            depth: 5,
            features: 600,
            seed: 1,
            stride: 1,
        }
    }
}

/// What a training run did.
#[derive(Clone, Debug, Serialize)]
pub struct TrainReport {
    /// Training documents (frame sets).
    pub documents: usize,
    /// Training descriptors.
    pub descriptors: usize,
    /// Nodes of the tree, root included.
    pub nodes: usize,
    /// Words (leaves).
    pub words: usize,
    /// File size (bytes).
    pub bytes: usize,
    /// Seconds extracting ORB.
    pub extract_s: f64,
    /// Seconds clustering.
    pub cluster_s: f64,
    /// Seconds computing the IDF and writing.
    pub weight_s: f64,
}

/// The vocabulary file of `nodes`, checked by reading it back.
pub fn encode(branching: usize, depth: usize, nodes: &[Node]) -> anyhow::Result<Vec<u8>> {
    let len = file_len(nodes.len()).context("too many nodes")?;
    let mut bytes = vec![0u8; len];
    write_vocabulary(branching as u32, depth as u32, nodes, &mut bytes)
        .map_err(|e| anyhow::anyhow!("writing the vocabulary: {e:?}"))?;
    Vocabulary::from_bytes(&bytes)
        .map_err(|e| anyhow::anyhow!("the trained vocabulary does not check: {e:?}"))?;
    Ok(bytes)
}

/// Sets each leaf's weight to its inverse document frequency
/// `ln(N / nᵢ)`, `nᵢ` the documents that have word `i` (through the
/// tree's own descent, as queries will see it); a word no document has
/// gets `ln N`.
pub fn set_idf(
    branching: usize,
    depth: usize,
    nodes: &mut [Node],
    documents: &[Vec<Descriptor>],
) -> anyhow::Result<()> {
    let bytes = encode(branching, depth, nodes)?;
    let vocabulary = Vocabulary::from_bytes(&bytes)
        .map_err(|e| anyhow::anyhow!("the vocabulary does not check: {e:?}"))?;
    let mut seen_in = vec![0u32; nodes.len()];
    let mut last_doc = vec![usize::MAX; nodes.len()];
    for (doc, descriptors) in documents.iter().enumerate() {
        for d in descriptors {
            let w = vocabulary.word(d) as usize;
            if last_doc[w] != doc {
                last_doc[w] = doc;
                seen_in[w] += 1;
            }
        }
    }
    let n = documents.len().max(1) as f64;
    for (node, &seen) in nodes.iter_mut().zip(&seen_in) {
        if node.is_leaf() {
            node.weight = (n / f64::from(seen.max(1))).ln() as f32;
        }
    }
    Ok(())
}

/// Trains the vocabulary of `job` and writes it; reports the frame sets
/// extracted to `progress`, then the clustering levels as messages.
pub fn train(job: &TrainJob, progress: &dyn Progress) -> anyhow::Result<TrainReport> {
    if !(2..=MAX_BRANCHING as usize).contains(&job.branching) {
        anyhow::bail!("--k must be 2 … {MAX_BRANCHING}, got {}", job.branching);
    }
    if !(1..=MAX_DEPTH as usize).contains(&job.depth) {
        anyhow::bail!("--levels must be 1 … {MAX_DEPTH}, got {}", job.depth);
    }
    if job.data.is_empty() {
        anyhow::bail!("no --data folder");
    }
    let stride = job.stride.max(1);
    let t = Instant::now();
    let mut sources = Vec::new();
    let mut total = 0;
    for dir in &job.data {
        let source = RigDescriptors::open(dir, job.features)?;
        let indices: Vec<usize> = (0..source.len()).step_by(stride).collect();
        total += indices.len();
        sources.push((source, indices));
    }
    progress.start(total);
    let mut documents = Vec::with_capacity(total);
    for (source, indices) in &mut sources {
        let done = documents.len();
        documents.extend(source.extract(indices, progress, done)?);
    }
    progress.finish();
    let extract_s = t.elapsed().as_secs_f64();
    let all: Vec<Descriptor> = documents.iter().flatten().copied().collect();
    if all.is_empty() {
        anyhow::bail!("no ORB features in the training frame sets");
    }
    progress.message(&format!(
        "clustering {} descriptors of {} frame sets (k = {}, L = {})",
        all.len(),
        documents.len(),
        job.branching,
        job.depth
    ));
    let t = Instant::now();
    let mut nodes = build_tree(&all, job.branching, job.depth, job.seed, |level| {
        progress.message(&format!("  level {level}"));
    });
    let cluster_s = t.elapsed().as_secs_f64();
    let t = Instant::now();
    set_idf(job.branching, job.depth, &mut nodes, &documents)?;
    let bytes = encode(job.branching, job.depth, &nodes)?;
    if let Some(parent) = job.out.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent)
            .with_context(|| format!("creating {}", parent.display()))?;
    }
    std::fs::write(&job.out, &bytes).with_context(|| format!("writing {}", job.out.display()))?;
    Ok(TrainReport {
        documents: documents.len(),
        descriptors: all.len(),
        nodes: nodes.len(),
        words: nodes.iter().filter(|n| n.is_leaf()).count(),
        bytes: bytes.len(),
        extract_s,
        cluster_s,
        weight_s: t.elapsed().as_secs_f64(),
    })
}
