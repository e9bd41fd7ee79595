//! The capture soak (issue 23): many frame sets from the four vivid
//! cameras with a seeded share of the dequeued frames discarded before the
//! rig sees them ([`CaptureRig::inject_drops`], as if the driver had lost
//! them) and cameras closed under the loop a few times. It checks that
//!
//! - no frame set mixes frames of different feeder ids (trigger instants);
//! - every injected drop is reported: an injected drop is the loss of a
//!   frame, that is of a sequence number (every buffer the driver gives
//!   the drawn number is discarded, see [`CameraLedger::on_dequeued`]);
//!   each camera's `drops` counter is exactly the gaps in the sequence
//!   numbers of the frames the rig was given, and those are the driver's
//!   own gaps plus every injected frame, with no exception (closes are
//!   made only after a delivered frame, and the loop runs on without
//!   injecting after the last set, so that no injected frame is the last
//!   of its stream); its `repeats` counter is exactly the numbers the rig
//!   was given twice in a row;
//! - the counters add up: frames given = `frames`, keyed frames = the
//!   sync's `frames_in`, the ids each camera lost = the sync's `missed`,
//!   sets taken = `sets_taken`, complete = taken + overflow + ready, every
//!   close a failure and a reopen;
//! - memory stays flat: the live heap (a counting allocator) and the RSS
//!   after the warm-up and at the end.
//!
//! `OMNISLAM_HIL_SOAK_SETS` sets the number of sets (60 by default: the
//! short run CI keeps; `tests/hil/run-hil.sh --soak` asks for 10 000),
//! `OMNISLAM_HIL_SOAK_SEED` the injection's seed.

use super::{decode_id, e2s, open_rig_keyed, Seen, TestResult, CAMERAS, ID_PERIOD};
use omnislam_board::{DropFilter, FrameKey, SyncConfig};
use omnislam_core::math::SplitMix64;
use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// Share of dequeued frames discarded, percent.
const DROP_PERCENT: u64 = 5;
/// Sets taken before the memory baseline is read (queues, maps and the
/// allocator's arenas have reached their working size).
const WARM_UP_SETS: u64 = 10;
/// Sequence gaps this large are a restart, as in `omnislam_board::health`.
const MAX_GAP: u64 = 1 << 20;
/// Live-heap growth allowed from the warm-up to the end: a leak of even a
/// few bytes per set over 10 000 sets exceeds it.
const HEAP_GROWTH_MAX: usize = 64 << 10;
/// Growth of the anonymous resident memory (heap, stacks) allowed from the
/// warm-up to the end.
const ANON_GROWTH_MAX_KIB: u64 = 1024;

// ------------------------------------------------------- counting allocator

/// The system allocator counting the bytes live, so that the soak can tell
/// a leak from the allocator keeping freed pages.
struct CountingAlloc;

static LIVE: AtomicUsize = AtomicUsize::new(0);

// SAFETY: every call is forwarded to `System` unchanged; only a counter is
// updated around it.
unsafe impl GlobalAlloc for CountingAlloc {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        // SAFETY: the caller's contract is `System`'s.
        let p = unsafe { System.alloc(layout) };
        if !p.is_null() {
            LIVE.fetch_add(layout.size(), Ordering::Relaxed);
        }
        p
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        // SAFETY: as above.
        let p = unsafe { System.alloc_zeroed(layout) };
        if !p.is_null() {
            LIVE.fetch_add(layout.size(), Ordering::Relaxed);
        }
        p
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: as above.
        unsafe { System.dealloc(ptr, layout) };
        LIVE.fetch_sub(layout.size(), Ordering::Relaxed);
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        // SAFETY: as above.
        let p = unsafe { System.realloc(ptr, layout, new_size) };
        if !p.is_null() {
            LIVE.fetch_sub(layout.size(), Ordering::Relaxed);
            LIVE.fetch_add(new_size, Ordering::Relaxed);
        }
        p
    }
}

#[global_allocator]
static GLOBAL: CountingAlloc = CountingAlloc;

/// Resident memory of the process, KiB: `(all, anonymous)`, from
/// `/proc/self/smaps_rollup` (a page-table walk; `VmRSS` of
/// `/proc/self/status` lags behind the per-thread counters). The driver's
/// mmap'ed buffers are resident but not anonymous: heap and stacks are.
fn rss_kib() -> (u64, u64) {
    let rollup = std::fs::read_to_string("/proc/self/smaps_rollup").unwrap_or_default();
    let field = |name: &str| {
        rollup
            .lines()
            .find_map(|l| l.strip_prefix(name))
            .and_then(|v| v.split_whitespace().next())
            .and_then(|v| v.parse().ok())
            .unwrap_or(0)
    };
    (field("Rss:"), field("Anonymous:"))
}

// ------------------------------------------------------------------ ledger

/// The frames lost between two frames numbered `prev` and `sequence` (or
/// before the first, numbered from 0 at STREAMON), by the rule the rig's
/// health counter states: a number that does not rise, or jumps by
/// [`MAX_GAP`] or more, is no gap.
fn gap(prev: Option<u32>, sequence: u32) -> u64 {
    let g = match prev {
        Some(p) => u64::from(sequence.wrapping_sub(p).wrapping_sub(1)),
        None => u64::from(sequence),
    };
    if g >= MAX_GAP {
        0
    } else {
        g
    }
}

/// Frames one number apart whose timestamps are this many frame periods
/// off one period are counted as "off" in the timestamp figures.
const OFF_PERIODS: f64 = 0.5;
/// Frames into a stream before its mean period is trusted for the
/// timestamp figures.
const PERIOD_WARM_UP: u32 = 60;

/// What the timestamps of one camera's dequeued buffers showed (figures
/// for docs/reliability.md: whether a count of frame periods between
/// timestamps could stand in for, or add to, the count by number).
#[derive(Clone, Default)]
struct StampFigures {
    /// Consecutive buffers numbered one apart (after the warm-up).
    one_apart: u64,
    /// Of those, the ones whose timestamps are over [`OFF_PERIODS`] from one
    /// frame period apart.
    off: u64,
    /// Smallest and largest timestamp step between them, in periods.
    min_periods: f64,
    max_periods: f64,
    /// Buffers numbered like the one before: with an equal timestamp, and
    /// the range of their timestamp steps (ns).
    repeats_same_stamp: u64,
    repeat_step_ns: Option<(u64, u64)>,
}

impl StampFigures {
    fn merge(&mut self, o: &Self) {
        if o.one_apart > 0 {
            if self.one_apart == 0 {
                (self.min_periods, self.max_periods) = (o.min_periods, o.max_periods);
            }
            self.min_periods = self.min_periods.min(o.min_periods);
            self.max_periods = self.max_periods.max(o.max_periods);
        }
        self.one_apart += o.one_apart;
        self.off += o.off;
        self.repeats_same_stamp += o.repeats_same_stamp;
        self.repeat_step_ns = match (self.repeat_step_ns, o.repeat_step_ns) {
            (Some((a, b)), Some((c, d))) => Some((a.min(c), b.max(d))),
            (a, b) => a.or(b),
        };
    }
}

/// What one camera's drop filter and key function saw.
#[derive(Clone, Default)]
struct CameraLedger {
    /// The test closed the camera: the next buffer starts a new stream.
    closed: bool,
    /// Same, for the key function (the rig forgets the camera's last id).
    closed_for_keys: bool,
    streams: u64,
    /// The first sequence number of the first stream.
    first_sequence: Option<u32>,
    last_dequeued: Option<u32>,
    last_delivered: Option<u32>,
    dequeued: u64,
    delivered: u64,
    /// Frames injected (each a sequence number no delivered frame carries).
    injected: u64,
    /// Buffers discarded with an injected frame because vivid gave them
    /// its number too (not drops of their own).
    injected_copies: u64,
    /// Injected frames with such copies: the ones a per-buffer injection
    /// would have hidden (the rig would have been given their number).
    injected_repeated: u64,
    /// Copies discarded since the last injected frame.
    copies_of_last: u64,
    /// Dequeued buffers numbered like the buffer before them (vivid under
    /// TCG now and then numbers two buffers alike).
    repeats: u64,
    /// Delivered frames numbered like the delivered frame before them:
    /// what the rig's `repeats` counter must show.
    repeats_delivered: u64,
    /// Dequeued buffers whose number went below the one before (none
    /// expected within a stream).
    backwards: u64,
    /// Injected frames that ended a stream (no later frame shows them).
    injected_trailing: u64,
    /// The last dequeued buffer was discarded.
    last_discarded: bool,
    /// Injected frames since the last delivered one.
    pending: u64,
    /// The first sequence number and timestamp of the stream, the last
    /// dequeued buffer's timestamp (for the timestamp figures).
    stream_start: Option<(u32, u64)>,
    last_stamp: Option<u64>,
    stamps: StampFigures,
    /// Gaps among all dequeued frames: what the driver lost.
    driver_drops: u64,
    /// Gaps among the delivered frames: what the rig must report.
    expected_drops: u64,
    keyed: u64,
    unkeyed: u64,
    last_id: Option<u64>,
    missed_ids: u64,
}

impl CameraLedger {
    fn end_stream(&mut self) {
        self.injected_trailing += self.pending;
        self.pending = 0;
        self.last_discarded = false;
        self.last_dequeued = None;
        self.last_delivered = None;
        self.stream_start = None;
        self.last_stamp = None;
    }

    /// Whether to discard the buffer numbered `sequence`, stamped
    /// `stamp_ns`, given the draw `draw` (true with the injection's
    /// probability).
    ///
    /// The injection drops frames, and a frame is its sequence number
    /// (V4L2's only identity of a frame): a drawn buffer that brings a new
    /// number is discarded, and so is every following buffer the driver
    /// gives that same number, as a driver that lost the frame would have
    /// delivered none of them. Discarding only the first would hand the rig
    /// a frame with the lost frame's number and timestamps within the usual
    /// jitter (see [`StampFigures`]): nothing the rig is given would show
    /// a loss, and none happened to the numbering.
    fn on_dequeued(&mut self, sequence: u32, stamp_ns: u64, draw: bool) -> bool {
        if std::mem::take(&mut self.closed) {
            self.end_stream();
        }
        if self.last_dequeued.is_none() {
            self.streams += 1;
        }
        self.first_sequence.get_or_insert(sequence);
        self.on_stamp(sequence, stamp_ns);
        let repeat = self.last_dequeued == Some(sequence);
        let rises = self.last_dequeued.is_none_or(|l| sequence > l);
        self.repeats += u64::from(repeat);
        self.backwards += u64::from(!rises && !repeat);
        self.driver_drops += gap(self.last_dequeued, sequence);
        self.last_dequeued = Some(sequence);
        self.dequeued += 1;
        let copy = repeat && self.last_discarded;
        let inject = draw && rises;
        if copy {
            self.injected_copies += 1;
            self.injected_repeated += u64::from(self.copies_of_last == 0);
            self.copies_of_last += 1;
        } else if inject {
            self.injected += 1;
            self.pending += 1;
            self.copies_of_last = 0;
        } else {
            self.pending = 0;
            self.delivered += 1;
            self.repeats_delivered += u64::from(self.last_delivered == Some(sequence));
            self.expected_drops += gap(self.last_delivered, sequence);
            self.last_delivered = Some(sequence);
        }
        self.last_discarded = copy || inject;
        self.last_discarded
    }

    /// Adds the buffer numbered `sequence`, stamped `stamp_ns`, to the
    /// timestamp figures.
    fn on_stamp(&mut self, sequence: u32, stamp_ns: u64) {
        let f = &mut self.stamps;
        if let (Some(prev), Some(last)) = (self.last_dequeued, self.last_stamp) {
            if sequence == prev {
                let step = stamp_ns.saturating_sub(last);
                f.repeats_same_stamp += u64::from(step == 0);
                f.repeat_step_ns = Some(match f.repeat_step_ns {
                    Some((lo, hi)) => (lo.min(step), hi.max(step)),
                    None => (step, step),
                });
            } else if sequence == prev.wrapping_add(1) {
                if let Some((s0, t0)) = self.stream_start {
                    let frames = prev.wrapping_sub(s0);
                    if frames >= PERIOD_WARM_UP && last > t0 {
                        let period = (last - t0) as f64 / f64::from(frames);
                        let periods = (stamp_ns as f64 - last as f64) / period;
                        if f.one_apart == 0 {
                            (f.min_periods, f.max_periods) = (periods, periods);
                        }
                        f.one_apart += 1;
                        f.off += u64::from((periods - 1.0).abs() > OFF_PERIODS);
                        f.min_periods = f.min_periods.min(periods);
                        f.max_periods = f.max_periods.max(periods);
                    }
                }
            }
        }
        self.stream_start.get_or_insert((sequence, stamp_ns));
        self.last_stamp = Some(stamp_ns);
    }

    /// A delivered frame whose pixels hold `id`.
    fn on_keyed(&mut self, id: Option<u64>) {
        let Some(id) = id else {
            self.unkeyed += 1;
            return;
        };
        self.keyed += 1;
        // The rig forgets a camera's last id when it reopens it.
        if std::mem::take(&mut self.closed_for_keys) {
            self.last_id = None;
        }
        match self.last_id {
            Some(last) if id <= last => {}
            Some(last) => {
                self.missed_ids += id - last - 1;
                self.last_id = Some(id);
            }
            None => self.last_id = Some(id),
        }
    }
}

type Ledger = Arc<Mutex<Vec<CameraLedger>>>;

fn with_ledger<R>(ledger: &Ledger, f: impl FnOnce(&mut Vec<CameraLedger>) -> R) -> R {
    match ledger.lock() {
        Ok(mut l) => f(&mut l),
        Err(poisoned) => f(&mut poisoned.into_inner()),
    }
}

fn env_u64(name: &str, default: u64) -> u64 {
    std::env::var(name)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

// ------------------------------------------------------------------- soak

/// The soak; see the module documentation.
pub fn capture_soak() -> TestResult {
    let target_sets = env_u64("OMNISLAM_HIL_SOAK_SETS", 60).max(WARM_UP_SETS + 10);
    let seed = env_u64("OMNISLAM_HIL_SOAK_SEED", 0x5eed);
    let closes = (target_sets / 1250).clamp(1, 8);
    let sync = SyncConfig::by_trigger(CAMERAS, 20.0);
    let tol = sync.skew_tolerance_ns;

    let ledger: Ledger = Arc::new(Mutex::new(
        (0..CAMERAS).map(|_| CameraLedger::default()).collect(),
    ));
    let key_ledger = Arc::clone(&ledger);
    let key = FrameKey::Custom(Box::new(move |f| {
        let id = decode_id(&f.view()).map(u64::from);
        with_ledger(&key_ledger, |l| l[f.meta().camera].on_keyed(id));
        id
    }));
    let mut rig = open_rig_keyed(sync, Duration::from_secs(1), key)?;
    let drop_ledger = Arc::clone(&ledger);
    let mut rng = SplitMix64::new(seed);
    let injecting = Arc::new(AtomicBool::new(true));
    let still_injecting = Arc::clone(&injecting);
    let filter: DropFilter = Box::new(move |cam, d| {
        let draw = still_injecting.load(Ordering::Relaxed) && rng.next_u64() % 100 < DROP_PERCENT;
        with_ledger(&drop_ledger, |l| {
            l[cam].on_dequeued(d.sequence, d.timestamp_ns, draw)
        })
    });
    rig.inject_drops(Some(filter));

    let t0 = Instant::now();
    // Three ID periods per set (TCG stalls, reopens), plus a minute.
    let deadline = t0 + ID_PERIOD * (3 * target_sets as u32) + Duration::from_secs(60);
    let close_every = target_sets / (closes + 1);
    let mut closes_done = 0u64;
    let mut closes_deferred = 0u64;
    let mut mixed = 0u64;
    let mut first_errors: Vec<String> = Vec::new();
    let mut seen = Seen::new();
    let mut baseline: Option<(usize, (u64, u64))> = None;
    let mut heap_max = 0usize;
    let null = std::fs::File::open("/dev/null").map_err(e2s)?;
    while seen.sets < target_sets {
        let now = Instant::now();
        ensure!(
            now < deadline,
            "only {} of {target_sets} sets in {:.0} s",
            seen.sets,
            t0.elapsed().as_secs_f64()
        );
        let Some(set) = rig.next_set(deadline - now).map_err(e2s)? else {
            continue;
        };
        let before = seen.sets;
        if let Err(e) = seen.check(&set, tol) {
            mixed += 1;
            if first_errors.len() < 5 {
                first_errors.push(e);
            }
        }
        drop(set);
        if seen.sets == before {
            // A failed check did not count the set; count it here.
            seen.sets += 1;
        }
        if seen.sets == WARM_UP_SETS {
            baseline = Some((LIVE.load(Ordering::Relaxed), rss_kib()));
        }
        heap_max = heap_max.max(LIVE.load(Ordering::Relaxed));
        // Close camera k % 4 at the k-th close point, right after one of
        // its frames was delivered (an injected frame is never the last of
        // a stream).
        if closes_done < closes && seen.sets >= close_every * (closes_done + 1) {
            let cam = (closes_done as usize) % CAMERAS;
            let last_was_injected = with_ledger(&ledger, |l| l[cam].pending > 0);
            if last_was_injected {
                closes_deferred += 1;
            } else if let Some(dev) = rig.device_mut(cam) {
                dev.clobber_fd_with(std::os::fd::AsFd::as_fd(&null))
                    .map_err(e2s)?;
                with_ledger(&ledger, |l| {
                    l[cam].closed = true;
                    l[cam].closed_for_keys = true;
                });
                closes_done += 1;
                let (rss, anon) = rss_kib();
                println!(
                    "  soak: {} sets at {:.0} s: camera {cam} closed; heap {} KiB, RSS {rss} KiB (anonymous {anon} KiB)",
                    seen.sets,
                    t0.elapsed().as_secs_f64(),
                    LIVE.load(Ordering::Relaxed) >> 10
                );
            }
        }
    }
    let wall = t0.elapsed().as_secs_f64();
    let heap_end = LIVE.load(Ordering::Relaxed);
    let (rss_end, anon_end) = rss_kib();
    let (heap_start, (rss_start, anon_start)) = baseline.unwrap_or((heap_end, (rss_end, anon_end)));
    // Stop injecting and run the loop until every camera has delivered a
    // frame after its last injected one (its number's copies are still
    // discarded meanwhile), so that no injected frame ends its stream; then
    // remove the filter with no buffer dequeued after it.
    injecting.store(false, Ordering::Relaxed);
    let drain_deadline = Instant::now() + Duration::from_secs(5);
    let mut drain_steps = 0u64;
    while with_ledger(&ledger, |l| l.iter().any(|c| c.pending > 0)) {
        let now = Instant::now();
        ensure!(
            now < drain_deadline,
            "injected frames still pending 5 s after the last set"
        );
        rig.step((drain_deadline - now).min(Duration::from_millis(100)))
            .map_err(e2s)?;
        drain_steps += 1;
    }
    rig.inject_drops(None);
    // Sets still waiting in the sync (a zero timeout takes them without
    // running the loop).
    let mut ready = 0u64;
    while rig.next_set(Duration::ZERO).map_err(e2s)?.is_some() {
        ready += 1;
    }
    let l = with_ledger(&ledger, |l| {
        l.iter_mut().for_each(CameraLedger::end_stream);
        l.clone()
    });

    let st = rig.sync_stats().clone();
    let health: Vec<_> = rig.health().iter().map(|h| h.counters().clone()).collect();
    let total = |f: fn(&CameraLedger) -> u64| l.iter().map(f).sum::<u64>();
    println!(
        "  soak: {} sets in {wall:.0} s ({:.1} sets/s), seed {seed:#x}, {DROP_PERCENT} % injected",
        seen.sets,
        seen.sets as f64 / wall
    );
    println!(
        "  soak: frames dequeued {}, injected drops {} ({} of them numbered on a second buffer too, their {} copies discarded with them; trailing a stream {}; loop turns after the last set {drain_steps}), driver drops {}, drops reported {} (expected {} = driver + injected), mixed sets {mixed}",
        total(|c| c.dequeued),
        total(|c| c.injected),
        total(|c| c.injected_repeated),
        total(|c| c.injected_copies),
        total(|c| c.injected_trailing),
        total(|c| c.driver_drops),
        health.iter().map(|h| h.drops).sum::<u64>(),
        total(|c| c.driver_drops + c.injected),
    );
    println!(
        "  soak: numbers given twice: dequeued {}, delivered {} (repeats reported {}), backwards {}",
        total(|c| c.repeats),
        total(|c| c.repeats_delivered),
        health.iter().map(|h| h.repeats).sum::<u64>(),
        total(|c| c.backwards),
    );
    let mut stamps = StampFigures::default();
    l.iter().for_each(|c| stamps.merge(&c.stamps));
    println!(
        "  soak: timestamps: {} steps between buffers one number apart, {} ({:.1} %) over {OFF_PERIODS} period off one period, {:.2} to {:.2} periods; numbers given twice: {} with an equal timestamp, steps {:?} us",
        stamps.one_apart,
        stamps.off,
        100.0 * stamps.off as f64 / stamps.one_apart.max(1) as f64,
        stamps.min_periods,
        stamps.max_periods,
        stamps.repeats_same_stamp,
        stamps.repeat_step_ns.map(|(a, b)| (a / 1000, b / 1000)),
    );
    println!(
        "  soak: sync: complete {} taken {} overflow {} ready {} incomplete {} duplicates {} late {} missed ids {:?} (ledger {:?}), max skew {:.1} ms",
        st.sets_complete,
        st.sets_taken,
        st.overflow_dropped,
        ready,
        st.sets_incomplete,
        st.duplicates,
        st.late,
        st.missed,
        l.iter().map(|c| c.missed_ids).collect::<Vec<_>>(),
        st.max_skew_ns as f64 * 1e-6
    );
    println!(
        "  soak: closes {closes_done} (deferred {closes_deferred}); failures {:?}, reopens {:?}, timeouts {:?}",
        health.iter().map(|h| h.failures).collect::<Vec<_>>(),
        health.iter().map(|h| h.reopens).collect::<Vec<_>>(),
        health.iter().map(|h| h.timeouts).collect::<Vec<_>>(),
    );
    println!(
        "  soak: live heap {} KiB after {WARM_UP_SETS} sets, {} KiB at the end (max {} KiB); RSS {rss_start} KiB, {rss_end} KiB (anonymous {anon_start} KiB, {anon_end} KiB)",
        heap_start >> 10,
        heap_end >> 10,
        heap_max >> 10
    );
    for (cam, (c, h)) in l.iter().zip(&health).enumerate() {
        println!(
            "  soak: camera {cam}: dequeued {} (streams {}, first sequence {:?}, numbers given twice {}, delivered twice {}, counted {}), injected {} ({} with copies, {} copies), delivered {} (counted {}), gaps: driver {} delivered {} (counted {}); ids keyed {} unkeyed {}",
            c.dequeued,
            c.streams,
            c.first_sequence,
            c.repeats,
            c.repeats_delivered,
            h.repeats,
            c.injected,
            c.injected_repeated,
            c.injected_copies,
            c.delivered,
            h.frames,
            c.driver_drops,
            c.expected_drops,
            h.drops,
            c.keyed,
            c.unkeyed
        );
    }
    for e in &first_errors {
        println!("  soak: mixed: {e}");
    }

    ensure!(mixed == 0, "{mixed} sets mixed ids or broke order");
    ensure!(
        closes_done == closes,
        "{closes_done} of {closes} closes made"
    );
    for (cam, (c, h)) in l.iter().zip(&health).enumerate() {
        ensure!(c.injected > 0, "camera {cam}: nothing injected");
        ensure!(
            c.injected_trailing == 0,
            "camera {cam}: {} injected frames ended a stream unseen",
            c.injected_trailing
        );
        ensure!(
            h.drops == c.expected_drops,
            "camera {cam}: {} drops reported, {} gaps in the delivered frames",
            h.drops,
            c.expected_drops
        );
        ensure!(
            h.drops == c.driver_drops + c.injected,
            "camera {cam}: {} drops reported, {} driver + {} injected",
            h.drops,
            c.driver_drops,
            c.injected
        );
        ensure!(
            h.repeats == c.repeats_delivered && c.backwards == 0,
            "camera {cam}: {} repeats reported, {} numbers delivered twice ({} went backwards)",
            h.repeats,
            c.repeats_delivered,
            c.backwards
        );
        ensure!(
            h.frames == c.delivered && h.corrupt == 0,
            "camera {cam}: {} frames counted, {} delivered ({} corrupt)",
            h.frames,
            c.delivered,
            h.corrupt
        );
        ensure!(
            st.missed[cam] == c.missed_ids,
            "camera {cam}: sync missed {} ids, the ledger {}",
            st.missed[cam],
            c.missed_ids
        );
        ensure!(
            h.failures == h.reopens && h.reopens + 1 == c.streams,
            "camera {cam}: {} failures, {} reopens, {} streams",
            h.failures,
            h.reopens,
            c.streams
        );
    }
    ensure!(
        health.iter().map(|h| h.failures).sum::<u64>() == closes_done,
        "failures other than the {closes_done} closes"
    );
    ensure!(
        st.frames_in == total(|c| c.keyed) && rig.unkeyed_frames() == total(|c| c.unkeyed),
        "sync took {} frames, {} keyed ({} unkeyed, rig {})",
        st.frames_in,
        total(|c| c.keyed),
        total(|c| c.unkeyed),
        rig.unkeyed_frames()
    );
    ensure!(
        st.sets_taken == seen.sets + ready
            && st.sets_complete == st.sets_taken + st.overflow_dropped,
        "sets: complete {}, taken {} (test {}, then {ready} ready), overflow {}",
        st.sets_complete,
        st.sets_taken,
        seen.sets,
        st.overflow_dropped
    );
    ensure!(
        heap_end <= heap_start + HEAP_GROWTH_MAX,
        "live heap grew from {heap_start} B to {heap_end} B"
    );
    ensure!(
        anon_start > 0 && anon_end <= anon_start + ANON_GROWTH_MAX_KIB,
        "anonymous RSS grew from {anon_start} KiB to {anon_end} KiB"
    );
    Ok(())
}
