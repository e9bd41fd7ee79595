//! The 256-bit binary descriptor of an ORB feature, its Hamming distance,
//! and a brute-force matcher with Lowe's ratio test.

use heapless::Vec;

/// A 256-bit rotated-BRIEF descriptor: bit `i` (byte `i / 8`, bit `i % 8`,
/// least significant first) is 1 when the first point of test pair `i` is
/// darker than the second.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Descriptor(pub [u8; 32]);

impl Descriptor {
    /// Number of differing bits (0 … 256).
    #[inline]
    pub fn hamming(&self, other: &Self) -> u32 {
        let mut d = 0;
        for (a, b) in self.0.chunks_exact(8).zip(other.0.chunks_exact(8)) {
            let mut wa = [0u8; 8];
            let mut wb = [0u8; 8];
            wa.copy_from_slice(a);
            wb.copy_from_slice(b);
            d += (u64::from_le_bytes(wa) ^ u64::from_le_bytes(wb)).count_ones();
        }
        d
    }

    /// Sets bit `i` (`i < 256`; larger indices are ignored).
    #[inline]
    pub fn set_bit(&mut self, i: usize) {
        if let Some(byte) = self.0.get_mut(i / 8) {
            *byte |= 1 << (i % 8);
        }
    }

    /// Bit `i` (`false` for `i ≥ 256`).
    #[inline]
    pub fn bit(&self, i: usize) -> bool {
        self.0.get(i / 8).is_some_and(|b| b & (1 << (i % 8)) != 0)
    }
}

impl AsRef<Descriptor> for Descriptor {
    fn as_ref(&self) -> &Descriptor {
        self
    }
}

/// A descriptor match: `query[query]` is nearest to `train[train]`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Match {
    /// Index into the query set.
    pub query: usize,
    /// Index into the train set.
    pub train: usize,
    /// Hamming distance of the pair (bits).
    pub distance: u32,
}

/// Why [`match_brute_force`] failed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum MatchError {
    /// The ratio is not in `(0, 1]` (or is NaN).
    BadRatio,
    /// More matches were accepted than the output holds; the output holds
    /// the first `capacity` of them (in query order).
    OutputFull {
        /// The output's capacity.
        capacity: usize,
    },
}

/// Brute-force nearest-neighbour matching of every `query` descriptor
/// against all `train` descriptors, kept when the nearest is at most
/// `max_distance` bits away and strictly closer than `ratio` times the
/// second nearest (Lowe's ratio test; a train set of one has no second and
/// passes it). Matches are appended to `out` (cleared first) in query order.
///
/// Cost: `query.len() · train.len()` Hamming distances (4 popcounts each).
pub fn match_brute_force<Q: AsRef<Descriptor>, T: AsRef<Descriptor>, const N: usize>(
    query: &[Q],
    train: &[T],
    ratio: f32,
    max_distance: u32,
    out: &mut Vec<Match, N>,
) -> Result<(), MatchError> {
    if !(ratio > 0.0 && ratio <= 1.0) {
        return Err(MatchError::BadRatio);
    }
    out.clear();
    for (qi, q) in query.iter().enumerate() {
        let q = q.as_ref();
        let mut best = u32::MAX;
        let mut second = u32::MAX;
        let mut best_i = 0;
        for (ti, t) in train.iter().enumerate() {
            let d = q.hamming(t.as_ref());
            if d < best {
                second = best;
                best = d;
                best_i = ti;
            } else if d < second {
                second = d;
            }
        }
        if best > max_distance {
            continue;
        }
        if second != u32::MAX && !((best as f32) < ratio * second as f32) {
            continue;
        }
        let m = Match {
            query: qi,
            train: best_i,
            distance: best,
        };
        if out.push(m).is_err() {
            return Err(MatchError::OutputFull { capacity: N });
        }
    }
    Ok(())
}

/// As [`match_brute_force`], but the ratio test's second nearest is taken
/// only among the train descriptors `j` with `distinct(best, j)`: several
/// features of one scene point (the same corner found on two pyramid
/// levels) then do not make it ambiguous, as ORB-SLAM's matcher only applies
/// the ratio when best and second best are on the same level. Two passes
/// over `train` per query.
pub fn match_brute_force_distinct<Q: AsRef<Descriptor>, T: AsRef<Descriptor>, const N: usize>(
    query: &[Q],
    train: &[T],
    ratio: f32,
    max_distance: u32,
    distinct: impl Fn(usize, usize) -> bool,
    out: &mut Vec<Match, N>,
) -> Result<(), MatchError> {
    if !(ratio > 0.0 && ratio <= 1.0) {
        return Err(MatchError::BadRatio);
    }
    out.clear();
    for (qi, q) in query.iter().enumerate() {
        let q = q.as_ref();
        let mut best = u32::MAX;
        let mut best_i = 0;
        for (ti, t) in train.iter().enumerate() {
            let d = q.hamming(t.as_ref());
            if d < best {
                best = d;
                best_i = ti;
            }
        }
        if best > max_distance {
            continue;
        }
        let second = train
            .iter()
            .enumerate()
            .filter(|&(ti, _)| ti != best_i && distinct(best_i, ti))
            .map(|(_, t)| q.hamming(t.as_ref()))
            .min();
        if let Some(second) = second {
            if !((best as f32) < ratio * second as f32) {
                continue;
            }
        }
        let m = Match {
            query: qi,
            train: best_i,
            distance: best,
        };
        if out.push(m).is_err() {
            return Err(MatchError::OutputFull { capacity: N });
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hamming_counts_differing_bits() {
        let a = Descriptor([0u8; 32]);
        let mut b = a;
        assert_eq!(a.hamming(&b), 0);
        for i in [0, 7, 8, 63, 64, 200, 255] {
            b.set_bit(i);
            assert!(b.bit(i));
        }
        assert_eq!(a.hamming(&b), 7);
        assert_eq!(b.hamming(&a), 7);
        let ones = Descriptor([0xff; 32]);
        assert_eq!(a.hamming(&ones), 256);
        assert_eq!(b.hamming(&ones), 249);
        assert!(!a.bit(256));
    }

    fn with_bits(bits: &[usize]) -> Descriptor {
        let mut d = Descriptor::default();
        for &i in bits {
            d.set_bit(i);
        }
        d
    }

    #[test]
    fn matcher_applies_ratio_and_distance() {
        let train = [
            with_bits(&[]),
            with_bits(&(0..100).collect::<heapless::Vec<usize, 128>>()),
            with_bits(&(0..104).collect::<heapless::Vec<usize, 128>>()),
        ];
        // Query 0: distance 2 to train 0, far from others: unambiguous.
        // Query 1: distance 1 to train 1 and 3 to train 2: ratio 1/3 passes 0.8.
        // Query 2: distance 2 to both train 1 and 2: ambiguous, rejected.
        let query = [
            with_bits(&[3, 9]),
            with_bits(&(0..101).collect::<heapless::Vec<usize, 128>>()),
            with_bits(&(0..102).collect::<heapless::Vec<usize, 128>>()),
        ];
        let mut out: Vec<Match, 4> = Vec::new();
        match_brute_force(&query, &train, 0.8, 64, &mut out).unwrap();
        assert_eq!(
            out.as_slice(),
            &[
                Match {
                    query: 0,
                    train: 0,
                    distance: 2
                },
                Match {
                    query: 1,
                    train: 1,
                    distance: 1
                }
            ]
        );
        match_brute_force(&query, &train, 0.8, 1, &mut out).unwrap();
        assert_eq!(out.len(), 1);
        assert_eq!(out[0].query, 1);
        let mut small: Vec<Match, 1> = Vec::new();
        assert_eq!(
            match_brute_force(&query, &train, 0.8, 64, &mut small),
            Err(MatchError::OutputFull { capacity: 1 })
        );
        assert_eq!(
            match_brute_force(&query, &train, 0.0, 64, &mut out),
            Err(MatchError::BadRatio)
        );
        assert_eq!(
            match_brute_force(&query, &train, f32::NAN, 64, &mut out),
            Err(MatchError::BadRatio)
        );
    }

    #[test]
    fn distinct_matcher_ignores_a_second_copy_of_the_same_point() {
        // Train 0 and 1 are the same corner on two levels (nearly equal
        // descriptors); train 2 is elsewhere.
        let train = [
            with_bits(&[1, 2, 3]),
            with_bits(&[1, 2, 4]),
            with_bits(&(0..120).collect::<heapless::Vec<usize, 128>>()),
        ];
        let level = [0u8, 1, 0];
        let query = [with_bits(&[1, 2])];
        let mut out: Vec<Match, 4> = Vec::new();
        // Plain ratio test: 1 bit to both copies, ambiguous.
        match_brute_force(&query, &train, 0.8, 64, &mut out).unwrap();
        assert!(out.is_empty());
        // Second nearest on the best one's level only: train 2, far.
        match_brute_force_distinct(
            &query,
            &train,
            0.8,
            64,
            |i, j| level[i] == level[j],
            &mut out,
        )
        .unwrap();
        assert_eq!(
            out.as_slice(),
            &[Match {
                query: 0,
                train: 0,
                distance: 1
            }]
        );
        assert_eq!(
            match_brute_force_distinct(&query, &train, 1.5, 64, |_, _| true, &mut out),
            Err(MatchError::BadRatio)
        );
    }
}
