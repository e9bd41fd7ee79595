//! `omnislam vocab`: train a place-recognition vocabulary from datasets,
//! describe a vocabulary file, and measure place recognition on a
//! simulated sequence.

use super::progress::Bar;
use crate::vocab::{evaluate_places, train, PlaceEval, TrainJob};
use clap::{Args, Subcommand};
use omnislam_core::loop_closure::vocabulary::Vocabulary;
use std::path::PathBuf;

/// Arguments of `omnislam vocab`.
#[derive(Debug, Args)]
pub struct VocabArgs {
    #[command(subcommand)]
    command: VocabCommand,
}

#[derive(Debug, Subcommand)]
enum VocabCommand {
    /// Train a vocabulary tree (hierarchical k-medians of the ORB
    /// descriptors of every frame set, IDF weights) and write its file.
    Train(TrainArgs),
    /// Check a vocabulary file and print its shape.
    Info(InfoArgs),
    /// Query every frame set of a simulated sequence against the earlier
    /// ones and measure the recall of true revisits (prints JSON).
    Eval(EvalArgs),
}

/// Arguments of `omnislam vocab train`.
#[derive(Debug, Args)]
pub struct TrainArgs {
    /// Dataset folders (OmniMVS layout), one or more.
    #[arg(long, num_args = 1.., required = true)]
    pub data: Vec<PathBuf>,
    /// The vocabulary file to write.
    #[arg(long)]
    pub out: PathBuf,
    /// Branching factor.
    #[arg(long, default_value_t = 8)]
    pub k: usize,
    /// Depth (levels below the root).
    #[arg(long, default_value_t = 5)]
    pub levels: usize,
    /// ORB features per camera image.
    #[arg(long, default_value_t = 600)]
    pub features: usize,
    /// Seed of the k-means++ draws.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Use every N-th frame set of each dataset.
    #[arg(long, default_value_t = 1)]
    pub stride: usize,
}

/// Arguments of `omnislam vocab info`.
#[derive(Debug, Args)]
pub struct InfoArgs {
    /// The vocabulary file (default: the built-in one).
    pub file: Option<PathBuf>,
}

/// Arguments of `omnislam vocab eval`.
#[derive(Debug, Args)]
pub struct EvalArgs {
    /// A dataset with ground truth (`omnislam sim`, e.g. `--revisit`).
    #[arg(long)]
    pub data: PathBuf,
    /// The vocabulary file (default: the built-in one).
    #[arg(long)]
    pub vocab: Option<PathBuf>,
    /// Same place: rig positions within this distance (metres).
    #[arg(long, default_value_t = 10.0)]
    pub radius: f64,
    /// Frame sets just before a query that are not candidates.
    #[arg(long, default_value_t = 10)]
    pub recent: usize,
    /// ORB features per camera image.
    #[arg(long, default_value_t = 600)]
    pub features: usize,
    /// Print every query too.
    #[arg(long)]
    pub per_query: bool,
}

/// The bytes of `file`, or the built-in vocabulary's.
fn vocabulary_bytes(file: &Option<PathBuf>) -> anyhow::Result<std::borrow::Cow<'static, [u8]>> {
    Ok(match file {
        Some(path) => std::fs::read(path)
            .map_err(|e| anyhow::anyhow!("reading {}: {e}", path.display()))?
            .into(),
        None => crate::vocab::DEFAULT_VOCABULARY.into(),
    })
}

/// Runs `omnislam vocab`.
pub fn run(args: &VocabArgs) -> anyhow::Result<()> {
    match &args.command {
        VocabCommand::Train(a) => {
            let job = TrainJob {
                branching: a.k,
                depth: a.levels,
                features: a.features,
                seed: a.seed,
                stride: a.stride,
                ..TrainJob::new(a.data.clone(), a.out.clone())
            };
            let bar = Bar::new("vocab {bar:40} {pos}/{len} frame sets {elapsed_precise} ETA {eta}");
            let r = train(&job, &bar)?;
            println!(
                "{} frame sets, {} descriptors: {} nodes, {} words, {} bytes; ORB {:.1} s, clustering {:.1} s, IDF {:.1} s",
                r.documents, r.descriptors, r.nodes, r.words, r.bytes, r.extract_s, r.cluster_s, r.weight_s
            );
            println!("wrote {}", job.out.display());
        }
        VocabCommand::Info(a) => {
            let bytes = vocabulary_bytes(&a.file)?;
            let v = Vocabulary::from_bytes(&bytes)
                .map_err(|e| anyhow::anyhow!("not a vocabulary: {e:?}"))?;
            // How often a word's own centroid descends to it: below 100 %
            // where a centroid is nearer another branch's centroid higher
            // up (k-medians partitions each level on its own).
            let home = (0..v.node_count())
                .filter(|&i| {
                    v.node(i)
                        .is_some_and(|n| n.is_leaf() && v.word(&n.descriptor) == i)
                })
                .count();
            println!(
                "k = {}, L = {}, {} nodes, {} words, {} bytes; {:.1} % of the words' centroids descend to their own word",
                v.branching(),
                v.depth(),
                v.node_count(),
                v.word_count(),
                bytes.len(),
                100.0 * home as f64 / f64::from(v.word_count().max(1))
            );
        }
        VocabCommand::Eval(a) => {
            let bytes = vocabulary_bytes(&a.vocab)?;
            let v = Vocabulary::from_bytes(&bytes)
                .map_err(|e| anyhow::anyhow!("not a vocabulary: {e:?}"))?;
            let eval = PlaceEval {
                radius_m: a.radius,
                recent: a.recent,
                features: a.features,
            };
            let bar = Bar::new("eval {bar:40} {pos}/{len} frame sets {elapsed_precise}").cleared();
            let mut report = evaluate_places(&a.data, &v, &eval, &bar)?;
            if !a.per_query {
                report.queries.clear();
            }
            println!("{}", serde_json::to_string_pretty(&report)?);
        }
    }
    Ok(())
}
