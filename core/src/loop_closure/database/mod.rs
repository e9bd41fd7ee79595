//! The keyframe database of place recognition: each keyframe's rig-level
//! bag-of-words vector in an inverted index (word → keyframes that contain
//! it), queried with a new keyframe's vector for the keyframes that look
//! most alike ([`KeyframeDatabase::query`]), and the temporal-consistency
//! filter that accepts a candidate only when consecutive queries keep
//! pointing at the same place ([`TemporalConsistency`]).
//!
//! Memory: the index's list heads (one per vocabulary node) and its
//! blocks of entries (one entry per word of every keyframe, [`BLOCK`] to
//! a block) are caller-lent slices; the
//! keyframes' records and the query's accumulators are fixed arrays of the
//! keyframe capacity `K`.

mod consistency;
mod keyframe_database;

#[cfg(test)]
mod tests;

pub use consistency::{ConsistencyError, ConsistencyParams, ConsistentGroup, TemporalConsistency};
pub use keyframe_database::{
    Candidate, DatabaseError, IndexBlock, KeyframeDatabase, QueryParams, BLOCK,
};
