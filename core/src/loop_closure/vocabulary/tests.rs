//! Tests of the vocabulary file and view on small hand-built trees.

use super::*;
use crate::vo::orb::Descriptor;

/// A deterministic 64-bit generator (xorshift*) for test descriptors.
struct Gen(u64);

impl Gen {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }

    fn descriptor(&mut self) -> Descriptor {
        let mut d = [0u8; 32];
        for chunk in d.chunks_exact_mut(8) {
            chunk.copy_from_slice(&self.next().to_le_bytes());
        }
        Descriptor(d)
    }

    /// `d` with `bits` distinct random bits flipped.
    fn flip(&mut self, d: &Descriptor, bits: usize) -> Descriptor {
        let mut out = *d;
        let mut flipped = 0;
        while flipped < bits {
            let i = (self.next() % 256) as usize;
            if out.bit(i) == d.bit(i) {
                out.0[i / 8] ^= 1 << (i % 8);
                flipped += 1;
            }
        }
        out
    }
}

const K: usize = 3;
/// Nodes of a full tree of branching 3 and depth 2.
const NODES: usize = 1 + K + K * K;
const LEN: usize = HEADER_LEN + NODES * NODE_LEN + CHECKSUM_LEN;

/// A full tree of branching 3, depth 2, breadth first: random, far-apart
/// centroids on level 1 and, under each, children 12 bits from their
/// parent; leaf `j` weighs `0.5 + j / 10`.
fn tree(seed: u64) -> [Node; NODES] {
    let mut g = Gen(seed);
    let mut nodes = [Node {
        descriptor: Descriptor::default(),
        weight: 0.0,
        first_child: 0,
        child_count: 0,
    }; NODES];
    nodes[0].first_child = 1;
    nodes[0].child_count = K as u16;
    for p in 0..K {
        let parent = 1 + p;
        nodes[parent].descriptor = g.descriptor();
        nodes[parent].first_child = (1 + K + p * K) as u32;
        nodes[parent].child_count = K as u16;
        for c in 0..K {
            let leaf = 1 + K + p * K + c;
            nodes[leaf].descriptor = g.flip(&nodes[parent].descriptor, 12);
            nodes[leaf].weight = 0.5 + (p * K + c) as f32 / 10.0;
        }
    }
    nodes
}

fn file(nodes: &[Node]) -> [u8; LEN] {
    let mut out = [0u8; LEN];
    assert_eq!(write_vocabulary(K as u32, 2, nodes, &mut out), Ok(LEN));
    out
}

/// Rewrites the checksum of a file edited in place.
fn reseal(bytes: &mut [u8]) {
    let n = bytes.len() - CHECKSUM_LEN;
    let crc = crc32(&bytes[..n]);
    bytes[n..].copy_from_slice(&crc.to_le_bytes());
}

#[test]
fn file_round_trips_bit_exactly() {
    let nodes = tree(7);
    let bytes = file(&nodes);
    let v = Vocabulary::from_bytes(&bytes).unwrap();
    assert_eq!((v.branching(), v.depth(), v.node_count()), (3, 2, 13));
    assert_eq!(v.word_count(), 9);
    let read: heapless::Vec<Node, NODES> =
        (0..v.node_count()).map(|i| v.node(i).unwrap()).collect();
    assert_eq!(read.as_slice(), &nodes);
    assert_eq!(v.node(13), None);
    let again = file(&read);
    assert_eq!(again, bytes);
    assert_eq!(&bytes[..8], b"OMNIVOC\0");
    let mut small = [0u8; LEN - 1];
    assert_eq!(
        write_vocabulary(3, 2, &nodes, &mut small),
        Err(WriteError::OutputTooSmall {
            needed: LEN,
            got: LEN - 1
        })
    );
}

#[test]
fn corrupt_files_give_typed_errors() {
    let good = file(&tree(3));
    let check = |edit: &dyn Fn(&mut [u8; LEN]), reseal_it: bool| {
        let mut b = good;
        edit(&mut b);
        if reseal_it {
            reseal(&mut b);
        }
        Vocabulary::from_bytes(&b).map(|_| ())
    };
    let node_at = |i: usize| HEADER_LEN + i * NODE_LEN;
    use VocabularyError as E;
    assert_eq!(check(&|b| b[0] = b'X', false), Err(E::BadMagic));
    assert_eq!(
        check(&|b| b[8] = 2, false),
        Err(E::UnsupportedVersion { version: 2 })
    );
    // A flipped bit anywhere in the body: the checksum catches it.
    assert!(matches!(
        check(&|b| b[node_at(5) + 3] ^= 0x10, false),
        Err(E::ChecksumMismatch { .. })
    ));
    assert_eq!(
        check(&|b| b[12..16].copy_from_slice(&1u32.to_le_bytes()), true),
        Err(E::BadBranching { branching: 1 })
    );
    assert_eq!(
        check(&|b| b[16..20].copy_from_slice(&0u32.to_le_bytes()), true),
        Err(E::BadDepth { depth: 0 })
    );
    // Depth 1 declared for a tree of depth 2.
    assert_eq!(
        check(&|b| b[16..20].copy_from_slice(&1u32.to_le_bytes()), true),
        Err(E::TooDeep { node: 1 })
    );
    // Branching 2 declared for nodes of 3 children.
    assert_eq!(
        check(&|b| b[12..16].copy_from_slice(&2u32.to_le_bytes()), true),
        Err(E::TooManyChildren { node: 0, count: 3 })
    );
    // A node count that does not match the length, and a huge one.
    assert_eq!(
        check(&|b| b[20..24].copy_from_slice(&12u32.to_le_bytes()), true),
        Err(E::SizeMismatch {
            expected: LEN - NODE_LEN,
            got: LEN
        })
    );
    assert!(matches!(
        check(
            &|b| b[20..24].copy_from_slice(&u32::MAX.to_le_bytes()),
            true
        ),
        Err(E::SizeMismatch { got: LEN, .. })
    ));
    // Node 3's children run past the end.
    assert_eq!(
        check(
            &|b| b[node_at(3) + 36..node_at(3) + 40].copy_from_slice(&11u32.to_le_bytes()),
            true
        ),
        Err(E::ChildOutOfRange { node: 3 })
    );
    // Node 2's children point back at the root's: a cycle / shared child.
    assert_eq!(
        check(
            &|b| b[node_at(2) + 36..node_at(2) + 40].copy_from_slice(&1u32.to_le_bytes()),
            true
        ),
        Err(E::NotATree { node: 2 })
    );
    // Node 1 points at itself.
    assert_eq!(
        check(
            &|b| b[node_at(1) + 36..node_at(1) + 40].copy_from_slice(&1u32.to_le_bytes()),
            true
        ),
        Err(E::NotATree { node: 1 })
    );
    // Node 3 loses a child: node 12 is nobody's.
    assert_eq!(
        check(&|b| b[node_at(3) + 40] = 2, true),
        Err(E::Unreachable { node: 12 })
    );
    // A leaf with a first child, reserved bytes, bad weights.
    assert_eq!(
        check(&|b| b[node_at(6) + 36] = 1, true),
        Err(E::NotATree { node: 6 })
    );
    assert_eq!(
        check(&|b| b[node_at(6) + 43] = 1, true),
        Err(E::ReservedBytes { node: 6 })
    );
    assert_eq!(
        check(
            &|b| b[node_at(6) + 32..node_at(6) + 36].copy_from_slice(&f32::NAN.to_le_bytes()),
            true
        ),
        Err(E::BadWeight { node: 6 })
    );
    assert_eq!(
        check(
            &|b| b[node_at(6) + 32..node_at(6) + 36].copy_from_slice(&(-1.0f32).to_le_bytes()),
            true
        ),
        Err(E::BadWeight { node: 6 })
    );
    // A root without children.
    let mut root_only = [0u8; HEADER_LEN + NODE_LEN + CHECKSUM_LEN];
    let root = Node {
        descriptor: Descriptor::default(),
        weight: 0.0,
        first_child: 0,
        child_count: 0,
    };
    write_vocabulary(3, 2, &[root], &mut root_only).unwrap();
    assert_eq!(
        Vocabulary::from_bytes(&root_only).map(|_| ()),
        Err(E::NoWords)
    );
    let mut empty = [0u8; HEADER_LEN + CHECKSUM_LEN];
    write_vocabulary(3, 2, &[], &mut empty).unwrap();
    assert_eq!(Vocabulary::from_bytes(&empty).map(|_| ()), Err(E::NoWords));
}

#[test]
fn every_truncation_and_every_single_byte_change_is_an_error() {
    let good = file(&tree(11));
    for n in 0..LEN {
        let r = Vocabulary::from_bytes(&good[..n]).map(|_| ());
        assert!(r.is_err(), "truncated to {n} bytes");
        if n < HEADER_LEN + CHECKSUM_LEN {
            assert_eq!(r, Err(VocabularyError::TooShort { len: n }));
        }
    }
    // Any one byte changed, checksum left stale or rewritten: an error
    // or a valid tree, never a panic.
    for i in 0..LEN {
        for x in [0x01u8, 0x80, 0xff] {
            let mut b = good;
            b[i] ^= x;
            assert!(Vocabulary::from_bytes(&b).is_err(), "byte {i} ^ {x:#x}");
            reseal(&mut b);
            if let Ok(v) = Vocabulary::from_bytes(&b) {
                let _ = v.word(&Descriptor([0x5a; 32]));
            }
        }
    }
}

#[test]
fn a_leaf_centroid_lands_on_its_leaf() {
    let nodes = tree(5);
    let bytes = file(&nodes);
    let v = Vocabulary::from_bytes(&bytes).unwrap();
    for (i, n) in nodes.iter().enumerate().filter(|(_, n)| n.is_leaf()) {
        let d = v.descend(&n.descriptor, 1);
        assert_eq!(d.word, i as u32);
        assert_eq!(d.weight, n.weight);
        // Its level-1 node (one level above the leaves) is its parent.
        assert_eq!(d.direct, 1 + (i as u32 - 4) / 3);
    }
    // A descriptor near a leaf, noisy by a few bits, still lands on it.
    let mut g = Gen(99);
    let noisy = g.flip(&nodes[8].descriptor, 3);
    assert_eq!(v.word(&noisy), 8);
}

#[test]
fn transform_weighs_words_by_idf_and_fills_the_direct_index() {
    let nodes = tree(5);
    let bytes = file(&nodes);
    let v = Vocabulary::from_bytes(&bytes).unwrap();
    // Two features on leaf 4 (weight 0.5), one on leaf 12 (weight 1.3).
    let ds = [
        nodes[4].descriptor,
        nodes[12].descriptor,
        nodes[4].descriptor,
    ];
    let mut bow: BowVector<4> = BowVector::new();
    let mut direct = [0u32; 3];
    v.transform_with_direct_index(&ds, 1, &mut bow, &mut direct)
        .unwrap();
    let total = 2.0 * 0.5 + 1.3;
    assert_eq!(bow.len(), 2);
    assert!((bow.weight(4) - 1.0 / total).abs() < 1e-6);
    assert!((bow.weight(12) - 1.3 / total).abs() < 1e-6);
    assert_eq!(direct, [1, 3, 1]);
    let mut plain: BowVector<4> = BowVector::new();
    v.transform(&ds, &mut plain).unwrap();
    assert_eq!(plain, bow);
    assert!((l1_score(&plain, &bow) - 1.0).abs() < 1e-6);
    let mut short = [0u32; 2];
    assert_eq!(
        v.transform_with_direct_index(&ds, 1, &mut bow, &mut short),
        Err(BowError::DirectIndexTooShort { needed: 3, got: 2 })
    );
    let mut tiny: BowVector<1> = BowVector::new();
    assert_eq!(
        v.transform(&ds, &mut tiny),
        Err(BowError::Full { capacity: 1 })
    );
}
