//! A DBoW2-style vocabulary tree over the 256-bit ORB descriptors
//! ([`Descriptor`](crate::vo::orb::Descriptor)), for place recognition.
//!
//! The tree (branching `k`, depth `L`) is trained on the host by
//! hierarchical k-medians of binary descriptors (`omnislam vocab train`);
//! its leaves are the **words**, each weighted by its inverse document
//! frequency `ln(N / nᵢ)` over the `N` training frame sets. Here it is only
//! read: [`Vocabulary::from_bytes`] checks a file (layout in [`format`]'s
//! docs: magic, version, `k`, `L`, node count, nodes, CRC-32) and views it
//! in place, so a vocabulary built into the binary costs no RAM.
//!
//! A descriptor goes down the tree to the child whose centroid is nearest
//! in Hamming distance; a set of descriptors (a rig's four images: the
//! rig-level query) becomes a TF-IDF [`BowVector`], L1-normalised, and two
//! vectors compare with [`l1_score`]. The **direct index**
//! ([`Vocabulary::transform_with_direct_index`]) records for each feature
//! its node a few levels above the leaves, so descriptor matching between
//! two keyframes can be restricted to features under the same node
//! ([`match_by_node`]).
//!
//! Figures and the choice of `k` and `L`: `docs/loop-closure-vocabulary.md`.

mod bow;
mod checksum;
mod direct_match;
pub mod format;
mod view;

#[cfg(test)]
mod tests;

pub use bow::{l1_score, BowEntry, BowError, BowVector};
pub use checksum::crc32;
pub use direct_match::{match_by_node, DirectMatchError};
pub use format::{
    file_len, write_vocabulary, Node, WriteError, CHECKSUM_LEN, HEADER_LEN, MAGIC, MAX_BRANCHING,
    MAX_DEPTH, NODE_LEN, VERSION,
};
pub use view::{Descent, Vocabulary, VocabularyError};
