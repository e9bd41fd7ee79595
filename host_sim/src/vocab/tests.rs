//! Place recognition with the built-in vocabulary on simulated urban
//! routes that come back to where they started, in the same and in the
//! opposite direction.

use super::*;
use crate::progress::Silent;
use crate::sim::{simulate, SceneKind, SimParams};
use omnislam_core::loop_closure::database::{
    Candidate, ConsistencyParams, IndexBlock, KeyframeDatabase, QueryParams, TemporalConsistency,
};
use omnislam_core::loop_closure::vocabulary::{l1_score, Node};
use std::path::PathBuf;

fn scratch_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("omnislam-vocab-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

/// 11 frame sets 37.63 m apart on the urban loop (seed 7, not one the
/// default vocabulary was trained on; the driving line of the 320 m block
/// is 335.7 m long): frames 0 … 8 are distinct places (≥ 23 m apart),
/// frame 9 is 3 m past the start. Without `revisit` frame 10 is 3 m from
/// frame 1; with it the rig has U-turned at the start (7.9 m) and frame 10
/// drives back past frame 8's place (7.8 m from it) facing the other way.
fn route(revisit: bool) -> Vec<Box<RigBow>> {
    let dir = scratch_dir(if revisit { "revisit" } else { "loop" });
    let params = SimParams {
        seed: 7,
        step: Some(37.63),
        revisit,
        supersample: 1,
        write_ply: false,
        ..SimParams::new(SceneKind::Urban, 11)
    };
    simulate(&params, &dir, &Silent).unwrap();
    let mut source = RigDescriptors::open(&dir, 600).unwrap();
    let indices: Vec<usize> = (0..source.len()).collect();
    let documents = source.extract(&indices, &Silent, 0).unwrap();
    let _ = std::fs::remove_dir_all(&dir);
    rig_vectors(&default_vocabulary().unwrap(), &documents).unwrap()
}

/// The best 8 candidates of `query` among the keyframes before `before`.
fn best_of<'a>(db: &mut KeyframeDatabase<'a, 16>, query: &RigBow, before: u32) -> Vec<Candidate> {
    let mut out = Default::default();
    db.query::<{ places::RIG_WORDS }, 8>(query, &QueryParams::new(before, 0.0), &mut out);
    let out: &[Candidate] = &out;
    out.to_vec()
}

#[test]
fn the_default_vocabulary_checks_and_round_trips() {
    let v = default_vocabulary().unwrap();
    assert_eq!((v.branching(), v.depth()), (8, 5));
    assert!(v.word_count() > 1000, "{} words", v.word_count());
    let nodes: Vec<Node> = (0..v.node_count()).map(|i| v.node(i).unwrap()).collect();
    let bytes = train::encode(8, 5, &nodes).unwrap();
    assert_eq!(bytes, DEFAULT_VOCABULARY);
}

#[test]
fn a_revisit_in_the_same_direction_is_recognised_and_confirmed() {
    let v = route(false);
    let vocabulary = default_vocabulary().unwrap();
    let mut heads = vec![0u32; vocabulary.node_count() as usize];
    let total: usize = v.iter().map(|b| b.len()).sum();
    let mut entries =
        vec![IndexBlock::EMPTY; IndexBlock::needed(total, vocabulary.word_count() as usize)];
    let mut db: Box<KeyframeDatabase<'_, 16>> =
        Box::new(KeyframeDatabase::new(&mut heads, &mut entries));
    for (i, b) in v.iter().enumerate().take(9) {
        db.add(i as u32, b.as_ref()).unwrap();
    }
    // Each query's true place is the best of the 9 places.
    for (query, truth) in [(9, 0u32), (10, 1)] {
        let best = best_of(&mut db, &v[query], 9);
        assert_eq!(best[0].keyframe, truth, "query {query}: {best:?}");
        let direct = l1_score(v[query].as_ref(), v[truth as usize].as_ref());
        assert!((best[0].score - direct).abs() < 1e-4);
    }
    // Two consecutive queries pointing at one place: accepted.
    let mut tc: TemporalConsistency<8> = TemporalConsistency::new(ConsistencyParams {
        required: 2,
        ..ConsistencyParams::default()
    });
    let mut accepted = Default::default();
    for query in [9u32, 10] {
        let best = best_of(&mut db, &v[query as usize], 9);
        tc.update::<4>(query, &best[..1], &mut accepted).unwrap();
    }
    let accepted: &[Candidate] = &accepted;
    assert_eq!(accepted.len(), 1);
    assert_eq!(accepted[0].keyframe, 1);
}

#[test]
fn a_revisit_in_the_opposite_direction_is_recognised_but_one_query_is_not_confirmed() {
    let v = route(true);
    let vocabulary = default_vocabulary().unwrap();
    let mut heads = vec![0u32; vocabulary.node_count() as usize];
    let total: usize = v.iter().map(|b| b.len()).sum();
    let mut entries =
        vec![IndexBlock::EMPTY; IndexBlock::needed(total, vocabulary.word_count() as usize)];
    let mut db: Box<KeyframeDatabase<'_, 16>> =
        Box::new(KeyframeDatabase::new(&mut heads, &mut entries));
    for (i, b) in v.iter().enumerate().take(9) {
        db.add(i as u32, b.as_ref()).unwrap();
    }
    // Frame 9 (the U-turn at the start) finds frame 0; frame 10, driving
    // back past frame 8's place, finds frame 8: the rig-level query sees
    // the same street with the cameras' roles swapped.
    let b9 = best_of(&mut db, &v[9], 9);
    assert_eq!(b9[0].keyframe, 0, "{b9:?}");
    let b10 = best_of(&mut db, &v[10], 9);
    assert_eq!(b10[0].keyframe, 8, "{b10:?}");
    // The two consecutive queries point at different places: rejected.
    let mut tc: TemporalConsistency<8> = TemporalConsistency::new(ConsistencyParams {
        required: 2,
        ..ConsistencyParams::default()
    });
    let mut accepted = Default::default();
    tc.update::<4>(9, &b9[..1], &mut accepted).unwrap();
    tc.update::<4>(10, &b10[..1], &mut accepted).unwrap();
    let accepted: &[Candidate] = &accepted;
    assert!(accepted.is_empty(), "{accepted:?}");
}
