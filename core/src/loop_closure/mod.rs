//! Loop closing of the rig: recognising a place seen before and correcting
//! the odometry's drift with it.
//!
//! * [`vocabulary`] — a DBoW2-style vocabulary tree over ORB descriptors,
//!   viewed in place over a caller-owned byte slice (a file built into the
//!   binary), turning a frame set's descriptors into a TF-IDF bag-of-words
//!   vector and a direct index.
//! * [`database`] — the keyframe database: an inverted index word →
//!   keyframes answering "which keyframes look like this one", and the
//!   temporal-consistency filter of the candidates.
//! * [`geometric_check`] — the check of a candidate: descriptor matching
//!   per circular shift of the camera order, multi-view P3P RANSAC and
//!   refinement, giving the query rig's pose in the candidate's frame.
//! * [`pose_graph`] — the SE(3) pose graph over keyframes (odometry and loop
//!   edges, robust kernel, Levenberg–Marquardt) and the correction of every
//!   frame through its keyframe.

pub mod database;
pub mod geometric_check;
pub mod pose_graph;
pub mod vocabulary;

pub use database::{
    Candidate, ConsistencyError, ConsistencyParams, DatabaseError, IndexBlock, KeyframeDatabase,
    QueryParams, TemporalConsistency,
};
pub use geometric_check::{
    check_loop, CandidateFeature, GeometricCheckError, GeometricCheckParams, LoopMatch,
    QueryFeature, ShiftOutcome,
};
pub use vocabulary::{
    l1_score, match_by_node, BowEntry, BowError, BowVector, DirectMatchError, Node, Vocabulary,
    VocabularyError,
};
