//! Bag-of-words vectors: sparse `(word, weight)` lists sorted by word, of
//! fixed capacity, and the L1 similarity score of two of them.

use heapless::Vec;

/// One word of a [`BowVector`] and its weight.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct BowEntry {
    /// The word: the node index of a vocabulary leaf.
    pub word: u32,
    /// Its weight (TF-IDF; after [`BowVector::normalize`] the weights sum
    /// to 1).
    pub weight: f32,
}

/// Why a [`BowVector`] could not be built.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum BowError {
    /// The descriptors fall into more distinct words than the vector holds.
    Full {
        /// The vector's capacity.
        capacity: usize,
    },
    /// The direct-index output holds fewer entries than there are
    /// descriptors.
    DirectIndexTooShort {
        /// Entries needed (one per descriptor).
        needed: usize,
        /// Entries given.
        got: usize,
    },
}

/// A sparse bag-of-words vector of at most `N` words, sorted by word with
/// each word once. Words of weight 0 are not stored.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct BowVector<const N: usize> {
    entries: Vec<BowEntry, N>,
}

impl<const N: usize> BowVector<N> {
    /// An empty vector.
    pub const fn new() -> Self {
        Self {
            entries: Vec::new(),
        }
    }

    /// The entries, sorted by word.
    pub fn entries(&self) -> &[BowEntry] {
        &self.entries
    }

    /// Number of distinct words.
    pub fn len(&self) -> usize {
        self.entries.len()
    }

    /// Whether no word has a weight.
    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }

    /// Removes every word.
    pub fn clear(&mut self) {
        self.entries.clear();
    }

    /// The weight of `word` (0 when absent).
    pub fn weight(&self, word: u32) -> f32 {
        self.entries
            .binary_search_by_key(&word, |e| e.word)
            .map_or(0.0, |i| self.entries[i].weight)
    }

    /// Adds `weight` to `word`'s weight, inserting the word in order when
    /// it is new. A weight of 0 for a new word changes nothing.
    pub fn add(&mut self, word: u32, weight: f32) -> Result<(), BowError> {
        match self.entries.binary_search_by_key(&word, |e| e.word) {
            Ok(i) => {
                self.entries[i].weight += weight;
                Ok(())
            }
            Err(_) if weight == 0.0 => Ok(()),
            Err(i) => self
                .entries
                .insert(i, BowEntry { word, weight })
                .map_err(|_| BowError::Full { capacity: N }),
        }
    }

    /// Sum of the absolute weights.
    pub fn l1_norm(&self) -> f32 {
        self.entries.iter().map(|e| e.weight.abs()).sum()
    }

    /// Divides every weight by [`Self::l1_norm`] (a vector of norm 0 is left
    /// as it is).
    pub fn normalize(&mut self) {
        let norm = self.l1_norm();
        if norm > 0.0 {
            for e in self.entries.iter_mut() {
                e.weight /= norm;
            }
        }
    }
}

/// The L1 similarity of two bag-of-words vectors (Nistér and Stewénius;
/// DBoW2's `L1Scoring`): `s = 1 − ½ ‖a/|a| − b/|b|‖₁`, 1 for vectors of the
/// same direction, 0 for vectors with no word in common (or when either is
/// empty). Computed on the words the two have in common, as
/// `½ Σ (|x| + |y| − |x − y|)` over the normalised weights `x`, `y`, which
/// equals the formula above for normalised vectors; one merge pass.
pub fn l1_score<const A: usize, const B: usize>(a: &BowVector<A>, b: &BowVector<B>) -> f32 {
    let (na, nb) = (a.l1_norm(), b.l1_norm());
    if !(na > 0.0 && nb > 0.0) {
        return 0.0;
    }
    let (mut ia, mut ib) = (a.entries().iter().peekable(), b.entries().iter().peekable());
    let mut sum = 0.0f32;
    while let (Some(x), Some(y)) = (ia.peek(), ib.peek()) {
        match x.word.cmp(&y.word) {
            core::cmp::Ordering::Less => {
                ia.next();
            }
            core::cmp::Ordering::Greater => {
                ib.next();
            }
            core::cmp::Ordering::Equal => {
                let (x, y) = (x.weight / na, y.weight / nb);
                sum += x.abs() + y.abs() - (x - y).abs();
                ia.next();
                ib.next();
            }
        }
    }
    (0.5 * sum).clamp(0.0, 1.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn vector<const N: usize>(pairs: &[(u32, f32)]) -> BowVector<N> {
        let mut v = BowVector::new();
        for &(w, x) in pairs {
            v.add(w, x).unwrap();
        }
        v
    }

    #[test]
    fn add_keeps_words_sorted_and_unique() {
        let v: BowVector<8> = vector(&[(7, 1.0), (2, 0.5), (7, 2.0), (4, 0.0), (5, 1.5)]);
        let words: heapless::Vec<u32, 8> = v.entries().iter().map(|e| e.word).collect();
        assert_eq!(words.as_slice(), &[2, 5, 7]);
        assert_eq!(v.weight(7), 3.0);
        assert_eq!(v.weight(4), 0.0);
        let mut full: BowVector<2> = vector(&[(1, 1.0), (2, 1.0)]);
        assert_eq!(full.add(3, 1.0), Err(BowError::Full { capacity: 2 }));
        assert_eq!(full.add(1, 1.0), Ok(()));
    }

    #[test]
    fn score_is_one_with_itself_zero_when_disjoint_and_symmetric() {
        let a: BowVector<8> = vector(&[(1, 0.2), (3, 0.5), (9, 0.3)]);
        let b: BowVector<8> = vector(&[(2, 0.4), (4, 0.6)]);
        let c: BowVector<8> = vector(&[(1, 0.1), (2, 0.3), (9, 0.6)]);
        assert!((l1_score(&a, &a) - 1.0).abs() < 1e-6);
        // Scale does not matter: the score normalises.
        let a2: BowVector<8> = vector(&[(1, 2.0), (3, 5.0), (9, 3.0)]);
        assert!((l1_score(&a, &a2) - 1.0).abs() < 1e-6);
        assert_eq!(l1_score(&a, &b), 0.0);
        assert_eq!(l1_score(&a, &BowVector::<4>::new()), 0.0);
        assert_eq!(l1_score(&a, &c), l1_score(&c, &a));
        // Against the dense formula 1 − ½‖a − c‖₁ (both already sum to 1).
        let dense = |v: &BowVector<8>| {
            let mut d = [0.0f32; 10];
            for e in v.entries() {
                d[e.word as usize] = e.weight;
            }
            d
        };
        let (da, dc) = (dense(&a), dense(&c));
        let l1: f32 = da.iter().zip(&dc).map(|(x, y)| (x - y).abs()).sum();
        assert!((l1_score(&a, &c) - (1.0 - 0.5 * l1)).abs() < 1e-6);
        assert!((l1_score(&a, &c) - 0.4).abs() < 1e-6);
    }

    #[test]
    fn normalize_makes_weights_sum_to_one() {
        let mut v: BowVector<8> = vector(&[(1, 2.0), (3, 6.0)]);
        v.normalize();
        assert!((v.l1_norm() - 1.0).abs() < 1e-6);
        assert!((v.weight(3) - 0.75).abs() < 1e-6);
        let mut empty: BowVector<8> = BowVector::new();
        empty.normalize();
        assert!(empty.is_empty());
    }
}
