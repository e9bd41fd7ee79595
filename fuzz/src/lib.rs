//! Fuzzing of every reader of outside data in omnislam (issue 23).
//!
//! The engine is this crate's own in-process driver ([`driver`]): stable
//! Rust has no libFuzzer (`cargo fuzz` needs nightly), and AFL++ needs its
//! own compiler runtime built and a fork server per target. The driver
//! mutates a seed corpus ([`mutate`]) with byte-level and text-aware
//! mutations and target dictionaries; it is coverage-guided when the build
//! carries SanitizerCoverage's inline 8-bit counters ([`coverage`],
//! `scripts/fuzz.sh --coverage`), and mutates its seeds blindly otherwise.
//! Every run is checked for a panic, a run longer than the hang limit, and
//! live heap above the target's bound ([`alloc_count`]).
//!
//! Targets are listed in [`targets::all`]; corpora live in `fuzz/corpus/`,
//! inputs that once failed in `fuzz/regressions/` (replayed by
//! `tests/regressions.rs`).

pub mod alloc_count;
pub mod coverage;
pub mod driver;
pub mod mutate;
pub mod targets;

use std::path::PathBuf;

/// The crate's folder (`fuzz/`), where the corpora and regressions live.
pub fn crate_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The committed seed corpus of `target`.
pub fn corpus_dir(target: &str) -> PathBuf {
    crate_dir().join("corpus").join(target)
}

/// The committed inputs that once failed `target`.
pub fn regressions_dir(target: &str) -> PathBuf {
    crate_dir().join("regressions").join(target)
}
