//! Hierarchical k-medians of binary descriptors (DBoW2's training): the
//! descriptors are split into `k` clusters by k-means++ seeding and
//! Lloyd iterations under the Hamming distance, each centroid the per-bit
//! majority of its members; each cluster is split again, down to depth `L`
//! or until a cluster has at most `k` descriptors (each then becomes a
//! leaf of its own). Nodes come out breadth first, the layout of the
//! vocabulary file.

use omnislam_core::loop_closure::vocabulary::Node;
use omnislam_core::vo::orb::Descriptor;
use rayon::prelude::*;
use std::collections::VecDeque;

/// Most Lloyd iterations per split (they stop earlier when no descriptor
/// changes cluster).
pub const MAX_ITERATIONS: usize = 12;

/// Splits smaller than this run their assignment on one thread.
const PARALLEL_MIN: usize = 8192;

/// The core's deterministic generator: the same tree for the same seed on
/// every machine and every `rand` version.
pub use omnislam_core::math::SplitMix64;

/// A uniform index below `n` (`n > 0`) drawn from `rng`.
pub fn below(rng: &mut SplitMix64, n: usize) -> usize {
    (rng.next_f64() * n as f64) as usize % n.max(1)
}

/// The per-bit majority of `members` (a bit is set when at least half the
/// members, rounded up, have it: DBoW2's binary mean).
pub fn majority(descriptors: &[Descriptor], members: &[u32]) -> Descriptor {
    let mut counts = [0u32; 256];
    for &m in members {
        let d = &descriptors[m as usize];
        for (byte, c) in d.0.iter().zip(counts.chunks_exact_mut(8)) {
            for (bit, slot) in c.iter_mut().enumerate() {
                *slot += u32::from((byte >> bit) & 1);
            }
        }
    }
    let half = (members.len() as u32).div_ceil(2);
    let mut out = Descriptor::default();
    for (i, &c) in counts.iter().enumerate() {
        if c >= half && c > 0 {
            out.set_bit(i);
        }
    }
    out
}

/// The index of the centre nearest to `d` (the first on ties).
fn nearest(d: &Descriptor, centres: &[Descriptor]) -> usize {
    let mut best = (u32::MAX, 0);
    for (i, c) in centres.iter().enumerate() {
        let h = d.hamming(c);
        if h < best.0 {
            best = (h, i);
        }
    }
    best.1
}

/// k-means++ seeding: the first centre a uniformly drawn member, each next
/// one drawn with probability proportional to the squared distance to the
/// nearest centre so far. Fewer than `k` when the members hold fewer
/// distinct descriptors.
fn seed_centres(
    descriptors: &[Descriptor],
    members: &[u32],
    k: usize,
    rng: &mut SplitMix64,
) -> Vec<Descriptor> {
    let mut centres = vec![descriptors[members[below(rng, members.len())] as usize]];
    let mut dist: Vec<f64> = members
        .iter()
        .map(|&m| f64::from(descriptors[m as usize].hamming(&centres[0])).powi(2))
        .collect();
    while centres.len() < k {
        let total: f64 = dist.iter().sum();
        if !(total > 0.0) {
            break;
        }
        let mut target = rng.next_f64() * total;
        let mut pick = members.len() - 1;
        for (i, &d) in dist.iter().enumerate() {
            if target < d {
                pick = i;
                break;
            }
            target -= d;
        }
        let c = descriptors[members[pick] as usize];
        for (dv, &m) in dist.iter_mut().zip(members) {
            let h = f64::from(descriptors[m as usize].hamming(&c)).powi(2);
            if h < *dv {
                *dv = h;
            }
        }
        centres.push(c);
    }
    centres
}

/// Splits `members` into at most `k` non-empty clusters: their centroids
/// and members.
pub fn k_medians(
    descriptors: &[Descriptor],
    members: &[u32],
    k: usize,
    rng: &mut SplitMix64,
) -> Vec<(Descriptor, Vec<u32>)> {
    let mut centres = seed_centres(descriptors, members, k, rng);
    let mut assignment = vec![usize::MAX; members.len()];
    for _ in 0..MAX_ITERATIONS {
        let assign = |(&m, a): (&u32, &mut usize)| -> bool {
            let n = nearest(&descriptors[m as usize], &centres);
            let changed = n != *a;
            *a = n;
            changed
        };
        let changed = if members.len() >= PARALLEL_MIN {
            members
                .par_iter()
                .zip(assignment.par_iter_mut())
                .map(assign)
                .filter(|&c| c)
                .count()
        } else {
            members
                .iter()
                .zip(assignment.iter_mut())
                .map(assign)
                .filter(|&c| c)
                .count()
        };
        if changed == 0 {
            break;
        }
        let groups = group(members, &assignment, centres.len());
        centres = groups
            .iter()
            .zip(&centres)
            .map(|(g, &c)| {
                if g.is_empty() {
                    c
                } else {
                    majority(descriptors, g)
                }
            })
            .collect();
    }
    group(members, &assignment, centres.len())
        .into_iter()
        .zip(centres)
        .filter(|(g, _)| !g.is_empty())
        .map(|(g, c)| (c, g))
        .collect()
}

fn group(members: &[u32], assignment: &[usize], k: usize) -> Vec<Vec<u32>> {
    let mut groups = vec![Vec::new(); k];
    for (&m, &a) in members.iter().zip(assignment) {
        if let Some(g) = groups.get_mut(a) {
            g.push(m);
        }
    }
    groups
}

/// The tree of `descriptors` with branching `k` and depth `depth`, seeded
/// by `seed`: nodes breadth first (root first, its descriptor all zeros),
/// every weight 0 (the IDF is set afterwards). `on_level(level)` is called
/// as each level is begun.
pub fn build_tree(
    descriptors: &[Descriptor],
    k: usize,
    depth: usize,
    seed: u64,
    mut on_level: impl FnMut(usize),
) -> Vec<Node> {
    let mut rng = SplitMix64::new(seed);
    let mut nodes = vec![Node {
        descriptor: Descriptor::default(),
        weight: 0.0,
        first_child: 0,
        child_count: 0,
    }];
    // (node, its members, its level), in the order the nodes were made.
    let mut queue: VecDeque<(usize, Vec<u32>, usize)> = VecDeque::new();
    queue.push_back((0, (0..descriptors.len() as u32).collect(), 0));
    let mut level_seen = usize::MAX;
    while let Some((index, members, level)) = queue.pop_front() {
        if level != level_seen {
            level_seen = level;
            on_level(level);
        }
        if level >= depth || members.len() <= 1 {
            continue;
        }
        let clusters = if members.len() <= k {
            members
                .iter()
                .map(|&m| (descriptors[m as usize], vec![m]))
                .collect()
        } else {
            k_medians(descriptors, &members, k, &mut rng)
        };
        if clusters.len() < 2 && level > 0 {
            // One cluster only (all members equal): the node stays a leaf.
            continue;
        }
        nodes[index].first_child = nodes.len() as u32;
        nodes[index].child_count = clusters.len() as u16;
        for (centre, members) in clusters {
            queue.push_back((nodes.len(), members, level + 1));
            nodes.push(Node {
                descriptor: centre,
                weight: 0.0,
                first_child: 0,
                child_count: 0,
            });
        }
    }
    nodes
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn draws_are_the_ones_the_default_vocabulary_was_trained_with() {
        // The first `below(1000)` draws for seed 1 of the generator this
        // module had before it used the core's SplitMix64 (the shipped
        // vocabulary's seeding depends on them).
        let mut rng = SplitMix64::new(1);
        let draws: Vec<usize> = (0..8).map(|_| below(&mut rng, 1000)).collect();
        assert_eq!(draws, [566, 745, 971, 444, 444, 762, 877, 523]);
    }

    #[test]
    fn majority_takes_each_bit_by_vote() {
        let mut a = Descriptor::default();
        let mut b = Descriptor::default();
        let mut c = Descriptor::default();
        for i in [1, 5, 200] {
            a.set_bit(i);
        }
        for i in [1, 5, 9] {
            b.set_bit(i);
        }
        c.set_bit(1);
        let m = majority(&[a, b, c], &[0, 1, 2]);
        let set: Vec<usize> = (0..256).filter(|&i| m.bit(i)).collect();
        assert_eq!(set, vec![1, 5]);
    }

    #[test]
    fn k_medians_separates_well_separated_clusters() {
        let mut rng = SplitMix64::new(3);
        let random = |rng: &mut SplitMix64| {
            let mut d = Descriptor::default();
            for chunk in d.0.chunks_exact_mut(8) {
                chunk.copy_from_slice(&rng.next_u64().to_le_bytes());
            }
            d
        };
        let centres: Vec<Descriptor> = (0..4).map(|_| random(&mut rng)).collect();
        let mut descriptors = Vec::new();
        for c in &centres {
            for _ in 0..50 {
                let mut d = *c;
                for _ in 0..10 {
                    let bit = below(&mut rng, 256);
                    d.0[bit / 8] ^= 1 << (bit % 8);
                }
                descriptors.push(d);
            }
        }
        let members: Vec<u32> = (0..descriptors.len() as u32).collect();
        let clusters = k_medians(&descriptors, &members, 4, &mut SplitMix64::new(1));
        assert_eq!(clusters.len(), 4);
        for (centre, group) in &clusters {
            assert_eq!(group.len(), 50);
            let source = group[0] as usize / 50;
            assert!(group.iter().all(|&m| m as usize / 50 == source));
            assert!(centre.hamming(&centres[source]) <= 5);
        }
    }
}
