//! Coverage feedback from LLVM's SanitizerCoverage inline 8-bit counters,
//! when the build has them (`scripts/fuzz.sh` builds with
//! `-C passes=sancov-module -C llvm-args=-sanitizer-coverage-inline-8bit-counters`
//! for the project's and the format crates, which stable rustc accepts).
//! Without them [`Coverage::available`] is false and the driver mutates its
//! seeds blindly.
//!
//! Every instrumented module calls [`__sanitizer_cov_8bit_counters_init`]
//! from a constructor with the bounds of the linked counter section; each
//! edge's counter is then bumped inline. After a run the counters are folded
//! into AFL-style hit-count buckets (1, 2, 3, 4–7, 8–15, 16–31, 32–127,
//! 128+), and a run that sets a bucket bit never seen is new coverage.

use std::sync::atomic::{AtomicUsize, Ordering};

static START: AtomicUsize = AtomicUsize::new(0);
static STOP: AtomicUsize = AtomicUsize::new(0);

/// Called by SanitizerCoverage's module constructors with the bounds of the
/// 8-bit counter section (every module passes the same linked section).
///
/// # Safety
/// `start..stop` must be a live, writable counter section; only the
/// instrumentation calls this.
#[no_mangle]
pub unsafe extern "C" fn __sanitizer_cov_8bit_counters_init(start: *mut u8, stop: *mut u8) {
    let (s, e) = (start as usize, stop as usize);
    if e <= s {
        return;
    }
    let old = START.load(Ordering::Relaxed);
    if old == 0 || s < old {
        START.store(s, Ordering::Relaxed);
    }
    STOP.fetch_max(e, Ordering::Relaxed);
}

/// Called when the PC table is instrumented too; unused.
#[no_mangle]
pub extern "C" fn __sanitizer_cov_pcs_init(_start: *const usize, _stop: *const usize) {}

/// The hit-count bucket bit of a counter value (0 for 0).
fn bucket(n: u8) -> u8 {
    match n {
        0 => 0,
        1 => 1,
        2 => 2,
        3 => 4,
        4..=7 => 8,
        8..=15 => 16,
        16..=31 => 32,
        32..=127 => 64,
        _ => 128,
    }
}

/// The buckets seen so far of every counter.
pub struct Coverage {
    seen: Vec<u8>,
}

impl Coverage {
    /// A coverage map over the counters linked in (empty without
    /// instrumentation).
    pub fn new() -> Self {
        let n = STOP
            .load(Ordering::Relaxed)
            .saturating_sub(START.load(Ordering::Relaxed));
        Self { seen: vec![0; n] }
    }

    /// True when the build is instrumented.
    pub fn available(&self) -> bool {
        !self.seen.is_empty()
    }

    /// Number of counters (edges) instrumented.
    pub fn edges(&self) -> usize {
        self.seen.len()
    }

    /// Number of edges hit at least once so far.
    pub fn covered(&self) -> usize {
        self.seen.iter().filter(|&&b| b != 0).count()
    }

    fn counters(&self) -> Option<&'static mut [u8]> {
        let s = START.load(Ordering::Relaxed);
        if self.seen.is_empty() || s == 0 {
            return None;
        }
        // SAFETY: the section `START..STOP` was handed over by the
        // instrumentation and lives as long as the program; the driver is
        // the only reader and resets it between runs on one thread.
        Some(unsafe { std::slice::from_raw_parts_mut(s as *mut u8, self.seen.len()) })
    }

    /// Zeroes the counters before a run.
    pub fn clear(&self) {
        if let Some(c) = self.counters() {
            c.fill(0);
        }
    }

    /// Folds the counters of the run just ended into the map; true when
    /// the run reached a bucket never seen before.
    pub fn merge(&mut self) -> bool {
        let Some(c) = self.counters() else {
            return false;
        };
        let mut new = false;
        // Most counters stay 0: skip them eight at a time.
        for (seen, hit) in self.seen.chunks_mut(8).zip(c.chunks(8)) {
            if hit.iter().fold(0u8, |a, &n| a | n) == 0 {
                continue;
            }
            for (seen, &n) in seen.iter_mut().zip(hit) {
                let b = bucket(n);
                if *seen & b != b {
                    *seen |= b;
                    new = true;
                }
            }
        }
        new
    }
}

impl Default for Coverage {
    fn default() -> Self {
        Self::new()
    }
}
