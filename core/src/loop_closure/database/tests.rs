//! Tests of the keyframe database and the consistency filter on
//! hand-made bag-of-words vectors.

use super::*;
use crate::loop_closure::vocabulary::{l1_score, BowVector};
use heapless::Vec;

/// A vector with weight `1 + (w % 3)` on each word of `words`.
fn bow(words: &[u32]) -> BowVector<64> {
    let mut v = BowVector::new();
    for &w in words {
        v.add(w, 1.0 + (w % 3) as f32).unwrap();
    }
    v.normalize();
    v
}

/// Words of "place" `p`: 20 words of its own and 5 of a shared pool.
fn place(p: u32, shift: u32) -> BowVector<64> {
    let mut words: Vec<u32, 32> = (0..20).map(|i| 100 + p * 40 + i + shift).collect();
    for i in 0..5 {
        words.push(i).unwrap();
    }
    bow(&words)
}

#[test]
fn query_scores_equal_the_l1_score_and_rank_the_revisit_first() {
    let mut heads = [0u32; 1000];
    let mut entries = [IndexBlock::EMPTY; 512];
    let mut db: KeyframeDatabase<'_, 16> = KeyframeDatabase::new(&mut heads, &mut entries);
    let stored: [BowVector<64>; 6] = core::array::from_fn(|p| place(p as u32, 0));
    for (id, v) in stored.iter().enumerate() {
        db.add(id as u32 * 10, v).unwrap();
    }
    assert_eq!(db.len(), 6);
    assert_eq!(db.entries_used(), 6 * 25);
    // 5 shared words in one block each, 20 own words of each place.
    assert_eq!(db.blocks_used(), 5 + 6 * 20);
    assert_eq!(db.words_of(20), Some(25));
    // Place 2 seen again with 4 of its 20 words changed.
    let query = place(2, 4);
    let mut out: Vec<Candidate, 8> = Vec::new();
    let params = QueryParams {
        before_id: 1000,
        min_score: 0.0,
        min_common_ratio: 0.0,
    };
    assert_eq!(db.query(&query, &params, &mut out), 6);
    assert_eq!(out[0].keyframe, 20);
    assert_eq!(out[0].common_words, 21);
    for c in &out {
        let expected = l1_score(&query, &stored[(c.keyframe / 10) as usize]);
        assert!((c.score - expected).abs() < 1e-5, "{c:?} vs {expected}");
    }
    assert!(out.windows(2).all(|w| w[0].score >= w[1].score));
    // The best 2 only; the count says 6 passed.
    let mut two: Vec<Candidate, 2> = Vec::new();
    assert_eq!(db.query(&query, &params, &mut two), 6);
    assert_eq!(two.as_slice(), &out[..2]);
    // Minimum score relative to the neighbours: only the revisit passes.
    let strict = QueryParams {
        min_score: 0.5 * out[0].score,
        ..params
    };
    assert_eq!(db.query(&query, &strict, &mut out), 1);
    assert_eq!(out[0].keyframe, 20);
    // Common-word ratio: others share only the 5 pool words of 21.
    let common = QueryParams {
        min_common_ratio: 0.8,
        ..params
    };
    assert_eq!(db.query(&query, &common, &mut out), 1);
    // Recent keyframes excluded: the revisit (id 20) is not a candidate.
    let recent = QueryParams {
        before_id: 20,
        ..params
    };
    db.query(&query, &recent, &mut out);
    assert!(out.iter().all(|c| c.keyframe < 20));
    // An empty query finds nothing.
    assert_eq!(db.query(&BowVector::<4>::new(), &params, &mut out), 0);
    assert!(out.is_empty());
}

#[test]
fn additions_fail_with_typed_errors_and_change_nothing() {
    let mut heads = [0u32; 200];
    let mut entries = [IndexBlock::EMPTY; 30];
    let mut db: KeyframeDatabase<'_, 2> = KeyframeDatabase::new(&mut heads, &mut entries);
    db.add(5, &place(0, 0)).unwrap();
    assert_eq!(
        db.add(5, &place(1, 0)),
        Err(DatabaseError::IdNotIncreasing { id: 5, last: 5 })
    );
    assert_eq!(
        db.add(6, &bow(&[3, 250])),
        Err(DatabaseError::WordOutOfRange {
            word: 250,
            heads: 200
        })
    );
    db.add(7, &bow(&[1, 2, 3])).unwrap();
    assert_eq!(
        db.add(8, &bow(&[1])),
        Err(DatabaseError::KeyframesFull { capacity: 2 })
    );
    assert_eq!(db.len(), 2);
    let mut heads = [0u32; 200];
    let mut entries = [IndexBlock::EMPTY; 30];
    let mut small: KeyframeDatabase<'_, 4> = KeyframeDatabase::new(&mut heads, &mut entries);
    small.add(1, &place(0, 0)).unwrap();
    assert_eq!(small.blocks_used(), 25);
    // Place 1's 20 own words need new blocks; its 5 pool words fit in
    // place 0's.
    assert_eq!(
        small.add(2, &place(1, 0)),
        Err(DatabaseError::BlocksFull {
            needed: 20,
            free: 5
        })
    );
    assert_eq!(small.len(), 1);
    assert_eq!(small.entries_used(), 25);
    // BLOCK + 1 keyframes of one word fill a block and start a second.
    let mut heads = [0u32; 8];
    let mut blocks = [IndexBlock::EMPTY; 2];
    let mut one: KeyframeDatabase<'_, 32> = KeyframeDatabase::new(&mut heads, &mut blocks);
    let n = BLOCK as u32 + 1;
    for id in 0..n {
        one.add(id, &bow(&[5])).unwrap();
    }
    assert_eq!((one.blocks_used(), one.entries_used()), (2, n as usize));
    assert_eq!(core::mem::size_of::<IndexBlock>(), 8 * BLOCK + 8);
    let mut out: Vec<Candidate, 32> = Vec::new();
    let all = QueryParams::new(100, 0.0);
    assert_eq!(one.query(&bow(&[5]), &all, &mut out), n as usize);
    assert!(out.iter().all(|c| (c.score - 1.0).abs() < 1e-6));
}

fn candidate(keyframe: u32) -> Candidate {
    Candidate {
        keyframe,
        score: 0.5,
        common_words: 10,
    }
}

#[test]
fn consistency_accepts_a_place_found_by_consecutive_queries_only() {
    let mut tc: TemporalConsistency<8> = TemporalConsistency::new(ConsistencyParams::default());
    let mut accepted: Vec<Candidate, 4> = Vec::new();
    // Queries 100, 101, 102 find keyframes 10, 11, 13 (one place, moving
    // along) and one-off spurious places 50, 70, 90.
    tc.update(100, &[candidate(10), candidate(50)], &mut accepted)
        .unwrap();
    assert!(accepted.is_empty());
    tc.update(101, &[candidate(70), candidate(11)], &mut accepted)
        .unwrap();
    assert!(accepted.is_empty());
    tc.update(102, &[candidate(13), candidate(90)], &mut accepted)
        .unwrap();
    assert_eq!(accepted.as_slice(), &[candidate(13)]);
    let g = tc
        .groups()
        .iter()
        .find(|g| g.first <= 13 && 13 <= g.last)
        .unwrap();
    assert_eq!(g.count, 3);
    // A gap in the queries breaks the chain.
    tc.update(110, &[candidate(14)], &mut accepted).unwrap();
    assert!(accepted.is_empty());
    assert_eq!(tc.groups()[0].count, 1);
    // Too many groups: an error, the state unchanged.
    let many: [Candidate; 9] = core::array::from_fn(|i| candidate(100 * i as u32 + 200));
    assert_eq!(
        tc.update(111, &many, &mut accepted),
        Err(ConsistencyError::GroupsFull { capacity: 8 })
    );
    assert_eq!(tc.groups().len(), 1);
    tc.reset();
    assert!(tc.groups().is_empty());
}

#[test]
fn database_and_consistency_close_a_revisit_and_reject_a_one_off_match() {
    let mut heads = [0u32; 1000];
    let mut entries = [IndexBlock::EMPTY; 1024];
    let mut db: KeyframeDatabase<'_, 32> = KeyframeDatabase::new(&mut heads, &mut entries);
    let mut tc: TemporalConsistency<8> = TemporalConsistency::new(ConsistencyParams::default());
    let mut found: Vec<Candidate, 8> = Vec::new();
    let mut accepted: Vec<Candidate, 8> = Vec::new();
    // A route through places 0 … 9, one keyframe each; keyframe 11 meets
    // place 1 once, between new places; keyframes 13 … 15 revisit places
    // 5, 6, 7 (slightly changed).
    let route: [(u32, u32); 16] = [
        (0, 0),
        (1, 0),
        (2, 0),
        (3, 0),
        (4, 0),
        (5, 0),
        (6, 0),
        (7, 0),
        (8, 0),
        (9, 0),
        (15, 0),
        (1, 3),
        (16, 0),
        (5, 2),
        (6, 2),
        (7, 2),
    ];
    let mut closed = None;
    for (id, &(p, shift)) in route.iter().enumerate() {
        let id = id as u32;
        let v = place(p, shift);
        // Neighbours: the 2 keyframes before, excluded; the places do not
        // overlap, so the reference score is a floor above the shared
        // pool's share (≈ 0.18).
        let params = QueryParams::new(id.saturating_sub(2), 0.3);
        db.query(&v, &params, &mut found);
        tc.update(id, &found, &mut accepted).unwrap();
        if closed.is_none() {
            closed = accepted.first().map(|c| (id, c.keyframe));
        }
        if id == 11 {
            // Place 1 is found (keyframe 1) but only once: rejected.
            assert_eq!(found.first().map(|c| c.keyframe), Some(1));
            assert!(accepted.is_empty());
        }
        if id == 10 || id == 12 {
            assert!(found.is_empty(), "a new place matches nothing");
        }
        db.add(id, &v).unwrap();
    }
    assert_eq!(closed, Some((15, 7)));
}
