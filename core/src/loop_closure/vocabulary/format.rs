//! The vocabulary file: a compact little-endian layout that is read in
//! place (no parsing into memory) and written by the host's trainer.
//!
//! | offset | bytes | field |
//! |---|---|---|
//! | 0 | 8 | magic [`MAGIC`] |
//! | 8 | 4 | format version ([`VERSION`]) |
//! | 12 | 4 | branching factor `k` (2 … [`MAX_BRANCHING`]) |
//! | 16 | 4 | depth `L`: levels below the root (1 … [`MAX_DEPTH`]) |
//! | 20 | 4 | node count `n` (root included) |
//! | 24 | `n ·` [`NODE_LEN`] | the nodes, root first, breadth first |
//! | 24 + 44 n | 4 | CRC-32 ([`crc32`]) of every byte before it |
//!
//! A node is its centroid (32 bytes, the [`Descriptor`] bits), its weight
//! (`f32`: a leaf's inverse document frequency; 0 for inner nodes), the
//! index of its first child (`u32`, 0 for a leaf) and its child count
//! (`u16`, 0 for a leaf), then two reserved zero bytes. The children of a
//! node are consecutive, and children are laid out in the order of their
//! parents (the order a breadth-first walk visits them): node 0 is the
//! root, its children are `1 … c₀`, the children of node 1 follow, and so
//! on. That order makes the tree checkable in one pass without memory.

use super::checksum::crc32;
use crate::vo::orb::Descriptor;

/// The first 8 bytes of a vocabulary file.
pub const MAGIC: [u8; 8] = *b"OMNIVOC\0";
/// The format version this code reads and writes.
pub const VERSION: u32 = 1;
/// Bytes before the first node.
pub const HEADER_LEN: usize = 24;
/// Bytes of one node.
pub const NODE_LEN: usize = 44;
/// Bytes of the trailing checksum.
pub const CHECKSUM_LEN: usize = 4;
/// Largest branching factor a file may declare.
pub const MAX_BRANCHING: u32 = 64;
/// Largest depth a file may declare (levels below the root).
pub const MAX_DEPTH: u32 = 12;

/// One node of the vocabulary tree, as stored.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Node {
    /// Centroid of the descriptors under this node (per-bit majority).
    pub descriptor: Descriptor,
    /// A leaf's (word's) weight: its inverse document frequency
    /// `ln(N / nᵢ)` over the training documents; 0 for inner nodes.
    pub weight: f32,
    /// Index of the first child; 0 for a leaf.
    pub first_child: u32,
    /// Number of children (consecutive from `first_child`); 0 for a leaf.
    pub child_count: u16,
}

impl Node {
    /// Whether the node has no children (it is a word).
    pub fn is_leaf(&self) -> bool {
        self.child_count == 0
    }

    /// The node's record: [`NODE_LEN`] bytes.
    pub fn to_bytes(&self) -> [u8; NODE_LEN] {
        let mut out = [0u8; NODE_LEN];
        out[..32].copy_from_slice(&self.descriptor.0);
        out[32..36].copy_from_slice(&self.weight.to_le_bytes());
        out[36..40].copy_from_slice(&self.first_child.to_le_bytes());
        out[40..42].copy_from_slice(&self.child_count.to_le_bytes());
        out
    }

    /// The node of a [`NODE_LEN`]-byte record (`None` when `bytes` is
    /// shorter). The reserved bytes are not looked at here.
    pub fn from_bytes(bytes: &[u8]) -> Option<Self> {
        let mut descriptor = [0u8; 32];
        descriptor.copy_from_slice(bytes.get(..32)?);
        Some(Self {
            descriptor: Descriptor(descriptor),
            weight: f32::from_le_bytes(array(bytes.get(32..36)?)?),
            first_child: u32::from_le_bytes(array(bytes.get(36..40)?)?),
            child_count: u16::from_le_bytes(array(bytes.get(40..42)?)?),
        })
    }
}

/// `bytes` as an array of exactly `N` bytes.
pub(super) fn array<const N: usize>(bytes: &[u8]) -> Option<[u8; N]> {
    bytes.try_into().ok()
}

/// Bytes of a file of `nodes` nodes (`None` on overflow).
pub fn file_len(nodes: usize) -> Option<usize> {
    nodes
        .checked_mul(NODE_LEN)?
        .checked_add(HEADER_LEN + CHECKSUM_LEN)
}

/// Why [`write_vocabulary`] could not write.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum WriteError {
    /// The output is shorter than [`file_len`] of the node count.
    OutputTooSmall {
        /// Bytes needed.
        needed: usize,
        /// Bytes given.
        got: usize,
    },
    /// More nodes than a `u32` counts.
    TooManyNodes,
}

/// Writes the file of a tree of branching `branching` and depth `depth`
/// with `nodes` (in the layout of the module docs) into the start of `out`
/// and returns its length. The tree is not checked here: read the result
/// back with [`Vocabulary::from_bytes`](super::Vocabulary::from_bytes) to
/// check it.
pub fn write_vocabulary(
    branching: u32,
    depth: u32,
    nodes: &[Node],
    out: &mut [u8],
) -> Result<usize, WriteError> {
    let count = u32::try_from(nodes.len()).map_err(|_| WriteError::TooManyNodes)?;
    let needed = file_len(nodes.len()).ok_or(WriteError::TooManyNodes)?;
    let got = out.len();
    let Some(out) = out.get_mut(..needed) else {
        return Err(WriteError::OutputTooSmall { needed, got });
    };
    out[..8].copy_from_slice(&MAGIC);
    out[8..12].copy_from_slice(&VERSION.to_le_bytes());
    out[12..16].copy_from_slice(&branching.to_le_bytes());
    out[16..20].copy_from_slice(&depth.to_le_bytes());
    out[20..24].copy_from_slice(&count.to_le_bytes());
    for (record, node) in out[HEADER_LEN..needed - CHECKSUM_LEN]
        .chunks_exact_mut(NODE_LEN)
        .zip(nodes)
    {
        record.copy_from_slice(&node.to_bytes());
    }
    let crc = crc32(&out[..needed - CHECKSUM_LEN]);
    out[needed - CHECKSUM_LEN..].copy_from_slice(&crc.to_le_bytes());
    Ok(needed)
}
