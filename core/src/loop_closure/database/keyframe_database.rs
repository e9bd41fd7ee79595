//! The inverted index over keyframes' bag-of-words vectors and its query.

use crate::loop_closure::vocabulary::BowVector;
use heapless::Vec;

/// End of an index list.
const NONE: u32 = u32::MAX;

/// Entries of one [`IndexBlock`]: 16 made a query against 1 000 keyframes
/// about a third faster than 8 (`docs/loop-closure-vocabulary.md`); each
/// word wastes at most one partly filled block.
pub const BLOCK: usize = 16;

/// A block of the inverted index: up to [`BLOCK`] keyframes that have one
/// word, with the word's weight in each, and the word's next (older)
/// block. A word's list is a chain of blocks rather than of single entries
/// so that a query walks memory a block at a time: with 1 000 keyframes
/// of ~1 900 words the lists hold ~1.9 million entries, far more than the
/// caches.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct IndexBlock {
    slots: [u32; BLOCK],
    weights: [f32; BLOCK],
    len: u32,
    next: u32,
}

impl IndexBlock {
    /// An unused block (to fill the caller's storage with).
    pub const EMPTY: Self = Self {
        slots: [NONE; BLOCK],
        weights: [0.0; BLOCK],
        len: 0,
        next: NONE,
    };

    /// Blocks enough for `entries` index entries (words of all keyframes
    /// together) over a vocabulary of `words` words: each word's chain
    /// wastes at most one partly filled block.
    pub const fn needed(entries: usize, words: usize) -> usize {
        entries.div_ceil(BLOCK) + words
    }
}

impl Default for IndexBlock {
    fn default() -> Self {
        Self::EMPTY
    }
}

/// Why the database refused.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum DatabaseError {
    /// All `K` keyframe slots are used.
    KeyframesFull {
        /// The capacity.
        capacity: usize,
    },
    /// The index's block storage cannot hold the keyframe's words.
    BlocksFull {
        /// Blocks the keyframe needs.
        needed: usize,
        /// Blocks still free.
        free: usize,
    },
    /// A word is not below the number of list heads (a vector of another
    /// vocabulary, or heads shorter than the vocabulary's node count).
    WordOutOfRange {
        /// The word.
        word: u32,
        /// The number of heads.
        heads: usize,
    },
    /// Keyframe ids must increase with each addition.
    IdNotIncreasing {
        /// The id given.
        id: u32,
        /// The last id added.
        last: u32,
    },
    /// A keyframe or list index past `u32::MAX`.
    TooLarge,
}

/// How [`KeyframeDatabase::query`] picks candidates (ORB-SLAM's loop
/// detection rules).
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct QueryParams {
    /// Only keyframes of id below this are candidates: the query's recent
    /// neighbours (and itself) are excluded by passing the query's id
    /// minus the neighbourhood.
    pub before_id: u32,
    /// Smallest L1 score of a candidate: the caller's reference, the lowest
    /// score between the query keyframe and its recent (covisible)
    /// neighbours, so a candidate must look at least as alike as the
    /// keyframes just next to it.
    pub min_score: f32,
    /// A candidate shares at least this fraction of the most words any
    /// keyframe shares with the query (ORB-SLAM: 0.8).
    pub min_common_ratio: f32,
}

impl QueryParams {
    /// Keyframes before `before_id` scoring at least `min_score`, with
    /// ORB-SLAM's 0.8 of the most common words.
    pub fn new(before_id: u32, min_score: f32) -> Self {
        Self {
            before_id,
            min_score,
            min_common_ratio: 0.8,
        }
    }
}

/// A keyframe that looks like the query.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Candidate {
    /// Its id (as given to [`KeyframeDatabase::add`]).
    pub keyframe: u32,
    /// Its L1 score against the query (0 … 1).
    pub score: f32,
    /// Words it shares with the query.
    pub common_words: u32,
}

/// A keyframe's record.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct Keyframe {
    id: u32,
    words: u32,
}

/// Keyframes' bag-of-words vectors in an inverted index, up to `K`
/// keyframes; the list heads and blocks are the caller's (`heads` at
/// least the vocabulary's node count long, since words are node indices;
/// `blocks` [`IndexBlock::needed`] for the words of every keyframe, e.g.
/// 1 000 keyframes × 1 900 words over 32 297 words: 151 047 blocks of 136
/// bytes, 20.5 MB).
#[derive(Debug)]
pub struct KeyframeDatabase<'a, const K: usize> {
    heads: &'a mut [u32],
    blocks: &'a mut [IndexBlock],
    used_blocks: usize,
    entries: usize,
    keyframes: Vec<Keyframe, K>,
    /// Per keyframe slot during a query: the summed `min(x, y)` of the
    /// common words and their number (one array: one cache line a hit).
    accumulated: [(f32, u32); K],
}

impl<'a, const K: usize> KeyframeDatabase<'a, K> {
    /// An empty database over the caller's storage (cleared here).
    pub fn new(heads: &'a mut [u32], blocks: &'a mut [IndexBlock]) -> Self {
        heads.fill(NONE);
        blocks.fill(IndexBlock::EMPTY);
        Self {
            heads,
            blocks,
            used_blocks: 0,
            entries: 0,
            keyframes: Vec::new(),
            accumulated: [(0.0, 0); K],
        }
    }

    /// Number of keyframes.
    pub fn len(&self) -> usize {
        self.keyframes.len()
    }

    /// Whether no keyframe was added.
    pub fn is_empty(&self) -> bool {
        self.keyframes.is_empty()
    }

    /// Index entries in use (the words of all keyframes).
    pub fn entries_used(&self) -> usize {
        self.entries
    }

    /// Index blocks in use.
    pub fn blocks_used(&self) -> usize {
        self.used_blocks
    }

    /// Whether `word`'s newest block is absent or full (an entry for it
    /// takes a new block).
    fn needs_block(&self, word: u32) -> bool {
        let head = self.heads.get(word as usize).copied().unwrap_or(NONE);
        self.blocks
            .get(head as usize)
            .is_none_or(|b| b.len as usize >= BLOCK)
    }

    /// Adds keyframe `id` (larger than every id before) with its vector
    /// `bow` (normalised here on the fly, so any positive scale works;
    /// TF-IDF weights are never negative, and a negative weight counts as
    /// 0 here and in [`Self::query`]).
    /// Nothing changes when it fails.
    pub fn add<const N: usize>(
        &mut self,
        id: u32,
        bow: &BowVector<N>,
    ) -> Result<(), DatabaseError> {
        if let Some(last) = self.keyframes.last() {
            if id <= last.id {
                return Err(DatabaseError::IdNotIncreasing { id, last: last.id });
            }
        }
        if self.keyframes.is_full() {
            return Err(DatabaseError::KeyframesFull { capacity: K });
        }
        if let Some(e) = bow
            .entries()
            .iter()
            .find(|e| e.word as usize >= self.heads.len())
        {
            return Err(DatabaseError::WordOutOfRange {
                word: e.word,
                heads: self.heads.len(),
            });
        }
        let needed = bow
            .entries()
            .iter()
            .filter(|e| self.needs_block(e.word))
            .count();
        let free = self.blocks.len() - self.used_blocks;
        if needed > free {
            return Err(DatabaseError::BlocksFull { needed, free });
        }
        let slot = u32::try_from(self.keyframes.len()).map_err(|_| DatabaseError::TooLarge)?;
        u32::try_from(self.used_blocks + needed).map_err(|_| DatabaseError::TooLarge)?;
        let norm = bow.l1_norm();
        let scale = if norm > 0.0 { 1.0 / norm } else { 0.0 };
        for e in bow.entries() {
            let w = e.word as usize;
            if self.needs_block(e.word) {
                let at = self.used_blocks;
                self.blocks[at] = IndexBlock {
                    next: self.heads[w],
                    ..IndexBlock::EMPTY
                };
                self.heads[w] = at as u32;
                self.used_blocks += 1;
            }
            let block = &mut self.blocks[self.heads[w] as usize];
            let i = block.len as usize;
            block.slots[i] = slot;
            block.weights[i] = (e.weight * scale).max(0.0);
            block.len += 1;
            self.entries += 1;
        }
        self.keyframes
            .push(Keyframe {
                id,
                words: bow.len() as u32,
            })
            .map_err(|_| DatabaseError::KeyframesFull { capacity: K })
    }

    /// The keyframes most like `bow` (normalised on the fly) into `out`
    /// (cleared first), best score first, at most `M` of them (the best
    /// `M`; the return value counts all that passed, so a caller sees when
    /// some were left out).
    ///
    /// Scores come from the inverted index alone: for each word of the
    /// query, the keyframes on its list gain `min(x, y)` (`½(|x| + |y| −
    /// |x − y|)` for the non-negative TF-IDF weights), which sums to the
    /// [`l1_score`](crate::loop_closure::vocabulary::l1_score) of the two
    /// vectors. A candidate has an id below
    /// `params.before_id`, shares at least `params.min_common_ratio` of
    /// the most words any such keyframe shares, and scores at least
    /// `params.min_score`. Cost: the total length of the query words'
    /// lists, plus one pass over the keyframes.
    pub fn query<const N: usize, const M: usize>(
        &mut self,
        bow: &BowVector<N>,
        params: &QueryParams,
        out: &mut Vec<Candidate, M>,
    ) -> usize {
        out.clear();
        let n = self.keyframes.len();
        self.accumulated[..n].fill((0.0, 0));
        let norm = bow.l1_norm();
        if !(norm > 0.0) {
            return 0;
        }
        for e in bow.entries() {
            let x = (e.weight / norm).max(0.0);
            let mut at = self.heads.get(e.word as usize).copied().unwrap_or(NONE);
            while let Some(block) = self.blocks.get(at as usize) {
                let n = (block.len as usize).min(BLOCK);
                for (&s, &y) in block.slots[..n].iter().zip(&block.weights[..n]) {
                    let s = s as usize;
                    if let Some((a, c)) = self.accumulated.get_mut(s) {
                        // ½(|x| + |y| − |x − y|) for the non-negative
                        // weights of TF-IDF.
                        *a += x.min(y);
                        *c += 1;
                    }
                }
                at = block.next;
            }
        }
        let eligible = |s: usize| self.keyframes[s].id < params.before_id;
        let most_common = (0..n)
            .filter(|&s| eligible(s))
            .map(|s| self.accumulated[s].1)
            .max()
            .unwrap_or(0);
        if most_common == 0 {
            return 0;
        }
        let min_common = params.min_common_ratio * most_common as f32;
        let mut passed = 0;
        for s in (0..n).filter(|&s| eligible(s)) {
            let (sum, common) = self.accumulated[s];
            let score = sum.clamp(0.0, 1.0);
            if common == 0 || (common as f32) < min_common || !(score >= params.min_score) {
                continue;
            }
            passed += 1;
            let c = Candidate {
                keyframe: self.keyframes[s].id,
                score,
                common_words: common,
            };
            insert_ranked(out, c);
        }
        passed
    }

    /// The number of words keyframe `id` was added with (`None` if absent).
    pub fn words_of(&self, id: u32) -> Option<u32> {
        self.keyframes
            .binary_search_by_key(&id, |k| k.id)
            .ok()
            .map(|s| self.keyframes[s].words)
    }
}

/// Inserts `c` into `out` (sorted by descending score; on equal scores the
/// earlier keyframe first), dropping the worst when `out` is full.
fn insert_ranked<const M: usize>(out: &mut Vec<Candidate, M>, c: Candidate) {
    let at = out
        .iter()
        .position(|o| c.score > o.score)
        .unwrap_or(out.len());
    if at >= M {
        return;
    }
    if out.is_full() {
        out.pop();
    }
    // Room was made above, so the insertion cannot fail.
    let _ = out.insert(at, c);
}
