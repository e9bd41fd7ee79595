//! The vocabulary tree read in place from its file bytes: checked once when
//! the view is made, then walked to turn descriptors into words.

use super::bow::{BowError, BowVector};
use super::checksum::crc32;
use super::format::{
    array, file_len, Node, CHECKSUM_LEN, HEADER_LEN, MAGIC, MAX_BRANCHING, MAX_DEPTH, NODE_LEN,
    VERSION,
};
use crate::vo::orb::Descriptor;

/// Why bytes are not a vocabulary. Every check of [`Vocabulary::from_bytes`]
/// has its own variant; none of them panics or allocates, whatever the
/// bytes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum VocabularyError {
    /// Shorter than a header and a checksum.
    TooShort {
        /// Bytes given.
        len: usize,
    },
    /// The first 8 bytes are not the magic.
    BadMagic,
    /// A format version this code does not read.
    UnsupportedVersion {
        /// The file's version.
        version: u32,
    },
    /// The length is not the one the node count implies.
    SizeMismatch {
        /// Bytes the header's node count implies (`usize::MAX` on overflow).
        expected: usize,
        /// Bytes given.
        got: usize,
    },
    /// The stored checksum is not the CRC-32 of the bytes before it.
    ChecksumMismatch {
        /// The stored value.
        stored: u32,
        /// The value of the bytes.
        computed: u32,
    },
    /// The branching factor is below 2 or above
    /// [`MAX_BRANCHING`](super::MAX_BRANCHING).
    BadBranching {
        /// The file's value.
        branching: u32,
    },
    /// The depth is 0 or above [`MAX_DEPTH`](super::MAX_DEPTH).
    BadDepth {
        /// The file's value.
        depth: u32,
    },
    /// The root has no children: there are no words.
    NoWords,
    /// A node's reserved bytes are not zero.
    ReservedBytes {
        /// The node.
        node: u32,
    },
    /// A node has more children than the branching factor.
    TooManyChildren {
        /// The node.
        node: u32,
        /// Its child count.
        count: u16,
    },
    /// A node's children run past the last node.
    ChildOutOfRange {
        /// The node.
        node: u32,
    },
    /// A node's children are not the next unused nodes in breadth-first
    /// order (a child pointing back to an ancestor — a cycle —, a child
    /// shared by two parents, a gap), or a leaf names a first child.
    NotATree {
        /// The node.
        node: u32,
    },
    /// A node below the declared depth has children.
    TooDeep {
        /// The node.
        node: u32,
    },
    /// A node is nobody's child.
    Unreachable {
        /// The first such node.
        node: u32,
    },
    /// A weight is not finite, or a leaf's weight is negative.
    BadWeight {
        /// The node.
        node: u32,
    },
}

/// A vocabulary tree viewed over its file bytes (the caller's, e.g. an
/// `include_bytes!` in flash): branching `k`, depth `L`, words at the
/// leaves. Made by [`Vocabulary::from_bytes`], which checks everything, so
/// the walks below never meet a bad index.
#[derive(Clone, Copy, Debug)]
pub struct Vocabulary<'a> {
    nodes: &'a [u8],
    node_count: u32,
    branching: u32,
    depth: u32,
    words: u32,
}

impl<'a> Vocabulary<'a> {
    /// Checks `bytes` (magic, version, length, checksum, branching and
    /// depth in range, the tree's structure, the weights) and views them.
    /// Cost: one CRC pass and one pass over the nodes; no copy.
    pub fn from_bytes(bytes: &'a [u8]) -> Result<Self, VocabularyError> {
        let len = bytes.len();
        let header = bytes
            .get(..HEADER_LEN)
            .filter(|_| len >= HEADER_LEN + CHECKSUM_LEN)
            .ok_or(VocabularyError::TooShort { len })?;
        let word = |at: usize| {
            header
                .get(at..at + 4)
                .and_then(array::<4>)
                .map_or(0, u32::from_le_bytes)
        };
        if header[..8] != MAGIC {
            return Err(VocabularyError::BadMagic);
        }
        let version = word(8);
        if version != VERSION {
            return Err(VocabularyError::UnsupportedVersion { version });
        }
        let (branching, depth, node_count) = (word(12), word(16), word(20));
        let expected = usize::try_from(node_count)
            .ok()
            .and_then(file_len)
            .unwrap_or(usize::MAX);
        if expected != len {
            return Err(VocabularyError::SizeMismatch { expected, got: len });
        }
        let (body, stored) = bytes.split_at(len - CHECKSUM_LEN);
        let stored = array::<4>(stored).map_or(0, u32::from_le_bytes);
        let computed = crc32(body);
        if stored != computed {
            return Err(VocabularyError::ChecksumMismatch { stored, computed });
        }
        if !(2..=MAX_BRANCHING).contains(&branching) {
            return Err(VocabularyError::BadBranching { branching });
        }
        if !(1..=MAX_DEPTH).contains(&depth) {
            return Err(VocabularyError::BadDepth { depth });
        }
        let nodes = &body[HEADER_LEN..];
        let words = check_tree(nodes, node_count, branching, depth)?;
        Ok(Self {
            nodes,
            node_count,
            branching,
            depth,
            words,
        })
    }

    /// The branching factor `k` (most children of a node).
    pub fn branching(&self) -> u32 {
        self.branching
    }

    /// The depth `L`: levels below the root (the deepest a leaf can be).
    pub fn depth(&self) -> u32 {
        self.depth
    }

    /// Number of nodes, root included; word ids are below it.
    pub fn node_count(&self) -> u32 {
        self.node_count
    }

    /// Number of words (leaves).
    pub fn word_count(&self) -> u32 {
        self.words
    }

    /// Node `index` (`None` past the last).
    pub fn node(&self, index: u32) -> Option<Node> {
        let at = usize::try_from(index).ok()?.checked_mul(NODE_LEN)?;
        Node::from_bytes(self.nodes.get(at..at.checked_add(NODE_LEN)?)?)
    }

    /// The word of `descriptor` and its weight, and the node it passed at
    /// depth `direct_depth` (the leaf itself when the leaf is shallower):
    /// from the root, the child whose centroid is nearest in Hamming
    /// distance (the first on ties), down to a leaf. `k · L` distances.
    pub fn descend(&self, descriptor: &Descriptor, direct_depth: u32) -> Descent {
        let mut index = 0u32;
        let mut direct = 0u32;
        // The checked tree has no path longer than the depth; the bound
        // only makes the loop's end evident.
        for level in 0..=self.depth {
            let Some(node) = self.node(index) else {
                break;
            };
            if level <= direct_depth {
                direct = index;
            }
            if node.is_leaf() {
                return Descent {
                    word: index,
                    weight: node.weight,
                    direct,
                };
            }
            let mut best = (u32::MAX, node.first_child);
            for child in node.first_child..node.first_child + u32::from(node.child_count) {
                if let Some(c) = self.node(child) {
                    let d = descriptor.hamming(&c.descriptor);
                    if d < best.0 {
                        best = (d, child);
                    }
                }
            }
            index = best.1;
        }
        Descent {
            word: index,
            weight: 0.0,
            direct,
        }
    }

    /// The word of `descriptor` (the node index of its leaf).
    pub fn word(&self, descriptor: &Descriptor) -> u32 {
        self.descend(descriptor, 0).word
    }

    /// The bag-of-words vector of `descriptors` into `out` (cleared
    /// first): each descriptor adds its word's IDF weight (so a word seen
    /// `n` times weighs `n · idf`, DBoW2's TF-IDF), then the vector is
    /// L1-normalised. Words of IDF 0 (in every training document) are left
    /// out. For a rig-level query pass the descriptors of all cameras.
    pub fn transform<D: AsRef<Descriptor>, const N: usize>(
        &self,
        descriptors: &[D],
        out: &mut BowVector<N>,
    ) -> Result<(), BowError> {
        out.clear();
        for d in descriptors {
            let w = self.descend(d.as_ref(), 0);
            out.add(w.word, w.weight)?;
        }
        out.normalize();
        Ok(())
    }

    /// As [`Self::transform`], also writing the **direct index**: for
    /// descriptor `i`, `nodes[i]` is the node its descent passed
    /// `levels_up` levels above the deepest level (depth
    /// `L − levels_up`, or its leaf when the leaf is shallower). Matching
    /// two feature sets only within equal nodes is DBoW2's speed-up of
    /// descriptor matching (ORB-SLAM uses 4 levels up of 6).
    pub fn transform_with_direct_index<D: AsRef<Descriptor>, const N: usize>(
        &self,
        descriptors: &[D],
        levels_up: u32,
        out: &mut BowVector<N>,
        nodes: &mut [u32],
    ) -> Result<(), BowError> {
        let Some(nodes) = nodes.get_mut(..descriptors.len()) else {
            return Err(BowError::DirectIndexTooShort {
                needed: descriptors.len(),
                got: nodes.len(),
            });
        };
        out.clear();
        let direct_depth = self.depth.saturating_sub(levels_up);
        for (d, n) in descriptors.iter().zip(nodes.iter_mut()) {
            let w = self.descend(d.as_ref(), direct_depth);
            out.add(w.word, w.weight)?;
            *n = w.direct;
        }
        out.normalize();
        Ok(())
    }
}

/// Where a descriptor lands in the tree ([`Vocabulary::descend`]).
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Descent {
    /// Its word: the node index of the leaf.
    pub word: u32,
    /// The word's weight (IDF).
    pub weight: f32,
    /// The node its path passed at the asked depth (direct index).
    pub direct: u32,
}

/// Checks the breadth-first tree of `count` node records in `nodes` and
/// counts its leaves. One pass: `next` is the first node not yet given to a
/// parent; node `i` must already have been given (`i < next`), and an inner
/// node's children must be exactly the next `child_count` nodes. Depth
/// follows from the order: the nodes of level `d + 1` are the children of
/// level `d`'s, so a level ends where `next` stood when it began.
fn check_tree(
    nodes: &[u8],
    count: u32,
    branching: u32,
    depth: u32,
) -> Result<u32, VocabularyError> {
    let mut next: u64 = 1;
    let mut level = 0u32;
    let mut level_end: u64 = 1;
    let mut words = 0u32;
    for (i, record) in (0..count).zip(nodes.chunks_exact(NODE_LEN)) {
        let at = u64::from(i);
        if at >= next {
            return Err(VocabularyError::Unreachable { node: i });
        }
        if at == level_end {
            level += 1;
            level_end = next;
        }
        if record[42..44] != [0, 0] {
            return Err(VocabularyError::ReservedBytes { node: i });
        }
        let node =
            Node::from_bytes(record).ok_or(VocabularyError::TooShort { len: nodes.len() })?;
        if !node.weight.is_finite() {
            return Err(VocabularyError::BadWeight { node: i });
        }
        if node.is_leaf() {
            if i == 0 {
                return Err(VocabularyError::NoWords);
            }
            if node.first_child != 0 {
                return Err(VocabularyError::NotATree { node: i });
            }
            if node.weight < 0.0 {
                return Err(VocabularyError::BadWeight { node: i });
            }
            words += 1;
            continue;
        }
        if level >= depth {
            return Err(VocabularyError::TooDeep { node: i });
        }
        if u32::from(node.child_count) > branching {
            return Err(VocabularyError::TooManyChildren {
                node: i,
                count: node.child_count,
            });
        }
        let end = u64::from(node.first_child) + u64::from(node.child_count);
        if end > u64::from(count) {
            return Err(VocabularyError::ChildOutOfRange { node: i });
        }
        if u64::from(node.first_child) != next {
            return Err(VocabularyError::NotATree { node: i });
        }
        next = end;
    }
    if count == 0 {
        return Err(VocabularyError::NoWords);
    }
    Ok(words)
}
