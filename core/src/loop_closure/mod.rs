//! Loop closing of the rig: recognising a place seen before and correcting
//! the trajectory with it.
//!
//! * [`vocabulary`] — a DBoW2-style vocabulary tree over ORB descriptors,
//!   viewed in place over a caller-owned byte slice (a file built into the
//!   binary), turning a frame set's descriptors into a TF-IDF bag-of-words
//!   vector and a direct index.
//! * [`database`] — the keyframe database: an inverted index word →
//!   keyframes answering "which keyframes look like this one", and the
//!   temporal-consistency filter of the candidates.

pub mod database;
pub mod vocabulary;

pub use database::{
    Candidate, ConsistencyError, ConsistencyParams, DatabaseError, IndexBlock, KeyframeDatabase,
    QueryParams, TemporalConsistency,
};
pub use vocabulary::{
    l1_score, match_by_node, BowEntry, BowError, BowVector, DirectMatchError, Node, Vocabulary,
    VocabularyError,
};
