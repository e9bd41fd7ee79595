//! Replays every committed seed (`fuzz/corpus/TARGET/`) and every input that
//! once failed (`fuzz/regressions/TARGET/`, named after the bug) through its
//! target: each must read without a panic and within the target's
//! allocation bound (see `omnislam_fuzz::targets`).

use omnislam_fuzz::driver::{self, Verdict};
use omnislam_fuzz::{corpus_dir, regressions_dir, targets};

fn replay(dir_of: fn(&str) -> std::path::PathBuf) -> usize {
    driver::quiet_panics();
    let mut n = 0;
    let mut failures = Vec::new();
    for mut t in targets::all() {
        for (file, input) in driver::load_dir(&dir_of(t.name())) {
            match driver::run_one(&mut *t, &input) {
                Verdict::Ok | Verdict::Slow(_) => {}
                v => failures.push(format!("{}/{file}: {v:?}", t.name())),
            }
            n += 1;
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
    n
}

#[test]
fn every_committed_regression_input_reads_within_bounds() {
    let n = replay(regressions_dir);
    assert!(n >= 6, "only {n} regression inputs found");
}

#[test]
fn every_seed_reads_within_bounds() {
    let n = replay(corpus_dir);
    assert!(n >= 11, "only {n} seeds found");
}

#[test]
fn every_target_has_seeds() {
    for t in targets::all() {
        assert!(
            !driver::load_dir(&corpus_dir(t.name())).is_empty(),
            "no seeds for {}",
            t.name()
        );
    }
}
