//! Descriptor matching restricted by the direct index: a query feature is
//! compared only with the train features under the same vocabulary node
//! ([`Vocabulary::transform_with_direct_index`](super::Vocabulary::transform_with_direct_index)),
//! DBoW2's and ORB-SLAM's speed-up of matching two keyframes.

use crate::vo::orb::{Descriptor, Match};
use heapless::Vec;

/// Why [`match_by_node`] failed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum DirectMatchError {
    /// The ratio is not in `(0, 1]` (or is NaN).
    BadRatio,
    /// A node list is not as long as its descriptor list.
    NodeCount {
        /// Descriptors.
        descriptors: usize,
        /// Nodes.
        nodes: usize,
    },
    /// More matches were accepted than the output holds; it holds the
    /// first `capacity` (in query order).
    OutputFull {
        /// The output's capacity.
        capacity: usize,
    },
}

/// For each `query[i]`, the nearest `train[j]` with
/// `train_nodes[j] == query_nodes[i]`, kept when at most `max_distance`
/// bits away and strictly closer than `ratio` times the second nearest
/// under the same node (a node with one train feature passes the ratio
/// test). Matches go to `out` (cleared first) in query order. Node
/// comparisons cost `query.len() · train.len()`, Hamming distances only
/// the pairs under one node.
pub fn match_by_node<Q: AsRef<Descriptor>, T: AsRef<Descriptor>, const N: usize>(
    query: &[Q],
    query_nodes: &[u32],
    train: &[T],
    train_nodes: &[u32],
    ratio: f32,
    max_distance: u32,
    out: &mut Vec<Match, N>,
) -> Result<(), DirectMatchError> {
    if !(ratio > 0.0 && ratio <= 1.0) {
        return Err(DirectMatchError::BadRatio);
    }
    for (d, n) in [
        (query.len(), query_nodes.len()),
        (train.len(), train_nodes.len()),
    ] {
        if d != n {
            return Err(DirectMatchError::NodeCount {
                descriptors: d,
                nodes: n,
            });
        }
    }
    out.clear();
    for (qi, (q, &qn)) in query.iter().zip(query_nodes).enumerate() {
        let q = q.as_ref();
        let (mut best, mut second, mut best_i) = (u32::MAX, u32::MAX, 0);
        for (ti, (t, _)) in train
            .iter()
            .zip(train_nodes)
            .enumerate()
            .filter(|(_, (_, &tn))| tn == qn)
        {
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
        out.push(Match {
            query: qi,
            train: best_i,
            distance: best,
        })
        .map_err(|_| DirectMatchError::OutputFull { capacity: N })?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn with_bits(bits: core::ops::Range<usize>) -> Descriptor {
        let mut d = Descriptor::default();
        for i in bits {
            d.set_bit(i);
        }
        d
    }

    #[test]
    fn matches_only_under_the_same_node() {
        // Train 0 and 1 are both 1 bit from query 0, but train 1 is under
        // another node: no ambiguity. Query 1's only node-mate is far.
        let train = [with_bits(0..10), with_bits(0..8), with_bits(100..200)];
        let train_nodes = [7, 8, 9];
        let query = [with_bits(0..9), with_bits(0..10)];
        let query_nodes = [7, 9];
        let mut out: Vec<Match, 4> = Vec::new();
        match_by_node(
            &query,
            &query_nodes,
            &train,
            &train_nodes,
            0.8,
            50,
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
        // The same train features under one node: the ratio test rejects.
        match_by_node(&query, &[7, 9], &train, &[7, 7, 9], 0.8, 50, &mut out).unwrap();
        assert!(out.is_empty());
        assert_eq!(
            match_by_node(&query, &[7], &train, &train_nodes, 0.8, 50, &mut out),
            Err(DirectMatchError::NodeCount {
                descriptors: 2,
                nodes: 1
            })
        );
        assert_eq!(
            match_by_node(
                &query,
                &query_nodes,
                &train,
                &train_nodes,
                0.0,
                50,
                &mut out
            ),
            Err(DirectMatchError::BadRatio)
        );
        let mut none: Vec<Match, 0> = Vec::new();
        assert_eq!(
            match_by_node(
                &query,
                &query_nodes,
                &train,
                &train_nodes,
                0.8,
                50,
                &mut none
            ),
            Err(DirectMatchError::OutputFull { capacity: 0 })
        );
    }
}
