//! [`FrameSync`] assembles frame sets (one frame per camera) from the
//! cameras' frame streams, either by trigger sequence number or by
//! timestamp window. It never puts frames of different triggers into one
//! set, detects and counts missed triggers, duplicates, late frames,
//! non-monotonic timestamps and skew beyond a tolerance, keeps its queues
//! bounded and, when the consumer is slow, drops whole old sets and counts
//! them.
//!
//! Frames of one camera must arrive in capture order. A set is emitted as
//! soon as every camera has delivered its frame; at that moment every older
//! open set is known to be incomplete for good (each camera has moved past
//! it) and is dropped and counted.

use crate::frame_set::{FrameSet, Timestamped};
use std::collections::{BTreeMap, VecDeque};

/// How frames are grouped into sets.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum SyncMode {
    /// By `FrameMeta::trigger`: frames with the same trigger number form a
    /// set (the set's key). Frames without a trigger number are rejected.
    Trigger,
    /// By timestamp: a frame joins the open set whose first frame lies
    /// within ±`window_ns / 2` of it (nanoseconds). If frames also carry
    /// trigger numbers, those must agree too.
    Timestamp {
        /// Width of the window, nanoseconds.
        window_ns: u64,
    },
}

/// Configuration of a [`FrameSync`].
#[derive(Clone, Copy, Debug)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct SyncConfig {
    /// Number of cameras (set size).
    pub cameras: usize,
    /// Grouping rule.
    pub mode: SyncMode,
    /// A set whose timestamps spread over more than this (nanoseconds) is
    /// flagged and counted.
    pub skew_tolerance_ns: u64,
    /// Most incomplete sets kept open; beyond it the oldest is dropped.
    pub max_open_sets: usize,
    /// Most complete sets waiting for the consumer; beyond it the oldest
    /// is dropped (counted in [`SyncStats::overflow_dropped`]).
    pub max_ready_sets: usize,
}

impl SyncConfig {
    /// Trigger-mode defaults for `cameras` cameras at `rate_hz`: skew
    /// tolerance half a period, 4 open and 4 ready sets.
    pub fn by_trigger(cameras: usize, rate_hz: f32) -> Self {
        Self {
            cameras,
            mode: SyncMode::Trigger,
            skew_tolerance_ns: half_period_ns(rate_hz),
            max_open_sets: 4,
            max_ready_sets: 4,
        }
    }

    /// Timestamp-mode defaults: window and skew tolerance half a period.
    pub fn by_timestamp(cameras: usize, rate_hz: f32) -> Self {
        Self {
            cameras,
            mode: SyncMode::Timestamp {
                window_ns: half_period_ns(rate_hz),
            },
            skew_tolerance_ns: half_period_ns(rate_hz),
            max_open_sets: 4,
            max_ready_sets: 4,
        }
    }
}

fn half_period_ns(rate_hz: f32) -> u64 {
    if rate_hz > 0.0 {
        (0.5e9 / rate_hz as f64) as u64
    } else {
        u64::MAX / 4
    }
}

/// Counters of a [`FrameSync`] since it was made.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct SyncStats {
    /// Frames pushed.
    pub frames_in: u64,
    /// Complete sets assembled.
    pub sets_complete: u64,
    /// Complete sets taken by the consumer.
    pub sets_taken: u64,
    /// Open sets dropped because some camera never delivered its frame.
    pub sets_incomplete: u64,
    /// Complete sets dropped because the consumer was slow.
    pub overflow_dropped: u64,
    /// Frames for a trigger (or window) the camera had already delivered.
    pub duplicates: u64,
    /// Frames for a set that was already emitted or dropped, or older than
    /// the camera's previous frame.
    pub late: u64,
    /// Frames whose timestamp went backwards on their camera.
    pub non_monotonic: u64,
    /// Frames refused (camera index out of range, missing trigger number).
    pub rejected: u64,
    /// Per camera: trigger numbers skipped between consecutive frames
    /// (trigger mode only).
    pub missed: Vec<u64>,
    /// Complete sets whose skew exceeded the tolerance.
    pub skew_exceeded: u64,
    /// Largest skew seen in a complete set, nanoseconds.
    pub max_skew_ns: u64,
    /// Skew of the last complete set, nanoseconds.
    pub last_skew_ns: u64,
}

/// What happened to a pushed frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum PushOutcome {
    /// Placed in an open set, which is still incomplete.
    Placed,
    /// Placed, and it completed the set with this key.
    Completed(u64),
    /// Dropped: the camera had already delivered this set's frame.
    Duplicate,
    /// Dropped: its set was already emitted or dropped.
    Late,
    /// Dropped: its timestamp is older than the camera's previous frame.
    NonMonotonic,
}

/// A frame [`FrameSync`] refused outright.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum SyncError {
    /// The frame's camera index is not below `cameras`.
    #[error("camera {0} out of range")]
    CameraOutOfRange(usize),
    /// Trigger mode got a frame without a trigger number.
    #[error("frame of camera {0} carries no trigger number")]
    NoTrigger(usize),
}

struct OpenSet<F> {
    /// Trigger number, if the set is tied to one.
    trigger: Option<u64>,
    /// Timestamp of the set's first frame, nanoseconds.
    reference_ns: u64,
    frames: Vec<Option<F>>,
    filled: usize,
}

/// Assembles frame sets; see the module documentation.
pub struct FrameSync<F> {
    config: SyncConfig,
    /// Open sets by order key: the trigger number (trigger mode) or the
    /// first frame's timestamp (timestamp mode).
    open: BTreeMap<u64, OpenSet<F>>,
    ready: VecDeque<FrameSet<F>>,
    /// Order keys below this belong to emitted or dropped sets.
    floor: u64,
    last_key: Vec<Option<u64>>,
    last_ts: Vec<Option<u64>>,
    next_index: u64,
    stats: SyncStats,
}

impl<F: Timestamped> FrameSync<F> {
    /// An empty synchroniser. `cameras`, `max_open_sets` and
    /// `max_ready_sets` are raised to at least 1.
    pub fn new(mut config: SyncConfig) -> Self {
        config.cameras = config.cameras.max(1);
        config.max_open_sets = config.max_open_sets.max(1);
        config.max_ready_sets = config.max_ready_sets.max(1);
        Self {
            open: BTreeMap::new(),
            ready: VecDeque::new(),
            floor: 0,
            last_key: vec![None; config.cameras],
            last_ts: vec![None; config.cameras],
            next_index: 0,
            stats: SyncStats {
                missed: vec![0; config.cameras],
                ..Default::default()
            },
            config,
        }
    }

    /// The configuration in use.
    pub fn config(&self) -> &SyncConfig {
        &self.config
    }

    /// Counters so far.
    pub fn stats(&self) -> &SyncStats {
        &self.stats
    }

    /// Number of incomplete sets held.
    pub fn open_sets(&self) -> usize {
        self.open.len()
    }

    /// Number of complete sets waiting for [`FrameSync::pop`].
    pub fn ready_sets(&self) -> usize {
        self.ready.len()
    }

    /// Forgets camera `camera`'s last trigger number (after the camera was
    /// reopened and its numbering restarted); timestamps must still rise.
    pub fn forget_camera(&mut self, camera: usize) {
        if let Some(k) = self.last_key.get_mut(camera) {
            *k = None;
        }
    }

    /// Takes the oldest complete set.
    pub fn pop(&mut self) -> Option<FrameSet<F>> {
        let s = self.ready.pop_front();
        if s.is_some() {
            self.stats.sets_taken += 1;
        }
        s
    }

    /// Drops every open set (end of stream), counting them as incomplete.
    pub fn flush(&mut self) {
        self.stats.sets_incomplete += self.open.len() as u64;
        if let Some((&k, _)) = self.open.iter().next_back() {
            self.floor = self.floor.max(k.saturating_add(1));
        }
        self.open.clear();
    }

    /// Adds one frame.
    pub fn push(&mut self, frame: F) -> Result<PushOutcome, SyncError> {
        let meta = *frame.meta();
        let cam = meta.camera;
        if cam >= self.config.cameras {
            self.stats.rejected += 1;
            return Err(SyncError::CameraOutOfRange(cam));
        }
        self.stats.frames_in += 1;
        if let Some(prev) = self.last_ts[cam] {
            if meta.timestamp_ns < prev {
                self.stats.non_monotonic += 1;
                return Ok(PushOutcome::NonMonotonic);
            }
        }
        let outcome = match self.config.mode {
            SyncMode::Trigger => {
                let Some(trigger) = meta.trigger else {
                    self.stats.frames_in -= 1;
                    self.stats.rejected += 1;
                    return Err(SyncError::NoTrigger(cam));
                };
                self.push_trigger(frame, cam, trigger, meta.timestamp_ns)
            }
            SyncMode::Timestamp { window_ns } => {
                self.push_timestamp(frame, cam, meta.trigger, meta.timestamp_ns, window_ns)
            }
        };
        if outcome != PushOutcome::NonMonotonic {
            self.last_ts[cam] = Some(meta.timestamp_ns);
        }
        Ok(outcome)
    }

    fn push_trigger(&mut self, frame: F, cam: usize, trigger: u64, ts: u64) -> PushOutcome {
        if let Some(last) = self.last_key[cam] {
            if trigger == last {
                self.stats.duplicates += 1;
                return PushOutcome::Duplicate;
            }
            if trigger < last {
                self.stats.late += 1;
                return PushOutcome::Late;
            }
            self.stats.missed[cam] += trigger - last - 1;
        }
        self.last_key[cam] = Some(trigger);
        if trigger < self.floor {
            self.stats.late += 1;
            return PushOutcome::Late;
        }
        self.place(trigger, Some(trigger), ts, cam, frame)
    }

    fn push_timestamp(
        &mut self,
        frame: F,
        cam: usize,
        trigger: Option<u64>,
        ts: u64,
        window_ns: u64,
    ) -> PushOutcome {
        let half = window_ns / 2;
        // The open set nearest in time within the window (and of the same
        // trigger, when triggers are known).
        let lo = ts.saturating_sub(half);
        let hi = ts.saturating_add(half);
        let best = self
            .open
            .range(lo..=hi)
            .filter(|(_, s)| trigger.is_none() || s.trigger.is_none() || s.trigger == trigger)
            .min_by_key(|(k, _)| k.abs_diff(ts))
            .map(|(k, s)| (*k, s.frames[cam].is_some()));
        match best {
            Some((_, true)) => {
                self.stats.duplicates += 1;
                PushOutcome::Duplicate
            }
            Some((key, false)) => self.place(key, trigger, ts, cam, frame),
            None => {
                if ts < self.floor {
                    self.stats.late += 1;
                    return PushOutcome::Late;
                }
                // Keep order keys unique.
                let mut key = ts;
                while self.open.contains_key(&key) {
                    key += 1;
                }
                self.place(key, trigger, ts, cam, frame)
            }
        }
    }

    fn place(
        &mut self,
        key: u64,
        trigger: Option<u64>,
        ts: u64,
        cam: usize,
        frame: F,
    ) -> PushOutcome {
        let cameras = self.config.cameras;
        let set = self.open.entry(key).or_insert_with(|| OpenSet {
            trigger,
            reference_ns: ts,
            frames: (0..cameras).map(|_| None).collect(),
            filled: 0,
        });
        if set.trigger.is_none() {
            set.trigger = trigger;
        }
        set.frames[cam] = Some(frame);
        set.filled += 1;
        if set.filled == cameras {
            self.emit(key);
            return PushOutcome::Completed(self.last_emitted_key());
        }
        while self.open.len() > self.config.max_open_sets {
            if let Some((k, _)) = self.open.pop_first() {
                self.stats.sets_incomplete += 1;
                self.raise_floor(k);
            }
        }
        PushOutcome::Placed
    }

    fn raise_floor(&mut self, order_key: u64) {
        let next = match self.config.mode {
            SyncMode::Trigger => order_key.saturating_add(1),
            // Frames later than half a window after a closed set's first
            // frame may still open a new set.
            SyncMode::Timestamp { window_ns } => order_key.saturating_add(window_ns / 2 + 1),
        };
        self.floor = self.floor.max(next);
    }

    fn last_emitted_key(&self) -> u64 {
        self.ready
            .back()
            .map(|s| s.key)
            .unwrap_or(self.next_index.saturating_sub(1))
    }

    fn emit(&mut self, key: u64) {
        // Every older open set can no longer complete: each camera is past it.
        while let Some((&k, _)) = self.open.iter().next() {
            if k >= key {
                break;
            }
            self.open.remove(&k);
            self.stats.sets_incomplete += 1;
        }
        let Some(set) = self.open.remove(&key) else {
            return;
        };
        self.raise_floor(key);
        let frames: Vec<F> = set.frames.into_iter().flatten().collect();
        let (lo, hi) = frames.iter().fold((u64::MAX, 0u64), |(lo, hi), f| {
            let t = f.meta().timestamp_ns;
            (lo.min(t), hi.max(t))
        });
        let skew_ns = hi.saturating_sub(lo);
        let skew_ok = skew_ns <= self.config.skew_tolerance_ns;
        if !skew_ok {
            self.stats.skew_exceeded += 1;
        }
        self.stats.max_skew_ns = self.stats.max_skew_ns.max(skew_ns);
        self.stats.last_skew_ns = skew_ns;
        self.stats.sets_complete += 1;
        let out_key = match self.config.mode {
            SyncMode::Trigger => set.trigger.unwrap_or(key),
            SyncMode::Timestamp { .. } => self.next_index,
        };
        self.next_index += 1;
        let _ = set.reference_ns;
        self.ready.push_back(FrameSet {
            key: out_key,
            frames,
            skew_ns,
            skew_ok,
        });
        while self.ready.len() > self.config.max_ready_sets {
            self.ready.pop_front();
            self.stats.overflow_dropped += 1;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::frame_set::FrameMeta;

    const MS: u64 = 1_000_000;

    fn f(camera: usize, trigger: u64, ts_ms: u64) -> FrameMeta {
        FrameMeta {
            camera,
            sequence: trigger as u32,
            timestamp_ns: ts_ms * MS,
            trigger: Some(trigger),
        }
    }

    fn trig(cameras: usize) -> FrameSync<FrameMeta> {
        FrameSync::new(SyncConfig {
            cameras,
            mode: SyncMode::Trigger,
            skew_tolerance_ns: 5 * MS,
            max_open_sets: 4,
            max_ready_sets: 8,
        })
    }

    fn assert_consistent(set: &FrameSet<FrameMeta>, cameras: usize) {
        assert_eq!(set.frames().len(), cameras);
        for (i, fr) in set.frames().iter().enumerate() {
            assert_eq!(fr.camera, i, "frames indexed by camera");
            assert_eq!(fr.trigger, Some(set.key()), "a set never mixes triggers");
        }
    }

    #[test]
    fn complete_sets_in_trigger_order() {
        let mut s = trig(3);
        for k in 0..5u64 {
            for cam in [2, 0, 1] {
                s.push(f(cam, k, 50 * k + cam as u64)).unwrap();
            }
        }
        for k in 0..5 {
            let set = s.pop().expect("set");
            assert_eq!(set.key(), k);
            assert_consistent(&set, 3);
            assert_eq!(set.skew_ns(), 2 * MS);
            assert!(set.skew_ok());
        }
        assert!(s.pop().is_none());
        let st = s.stats();
        assert_eq!(
            (st.sets_complete, st.sets_incomplete, st.duplicates),
            (5, 0, 0)
        );
    }

    #[test]
    fn drop_on_one_camera_makes_one_incomplete_set_and_is_counted() {
        let mut s = trig(2);
        // camera 1 misses trigger 2.
        for k in 0..6u64 {
            s.push(f(0, k, 50 * k)).unwrap();
            if k != 2 {
                s.push(f(1, k, 50 * k + 1)).unwrap();
            }
        }
        let keys: Vec<u64> = std::iter::from_fn(|| s.pop())
            .map(|x| {
                assert_consistent(&x, 2);
                x.key()
            })
            .collect();
        assert_eq!(keys, [0, 1, 3, 4, 5]);
        assert_eq!(s.stats().sets_incomplete, 1);
        assert_eq!(s.stats().missed, vec![0, 1]);
        assert_eq!(s.open_sets(), 0);
    }

    #[test]
    fn interleaving_never_mixes_triggers() {
        // Cameras run out of phase and one lags by up to three triggers;
        // camera 2 drops every fifth trigger.
        let mut s = trig(3);
        let mut pending: Vec<Vec<FrameMeta>> = vec![Vec::new(); 3];
        for k in 0..40u64 {
            for (cam, q) in pending.iter_mut().enumerate() {
                if cam == 2 && k % 5 == 3 {
                    continue;
                }
                q.push(f(cam, k, 50 * k + 3 * cam as u64));
            }
            // camera 1 delivers in bursts.
            for (cam, q) in pending.iter_mut().enumerate() {
                if cam != 1 || k % 3 == 2 {
                    for fr in q.drain(..) {
                        s.push(fr).unwrap();
                    }
                }
            }
        }
        let mut n = 0;
        while let Some(set) = s.pop() {
            assert_consistent(&set, 3);
            assert_ne!(set.key() % 5, 3);
            n += 1;
        }
        let st = s.stats();
        assert_eq!(st.missed[2], 8);
        assert_eq!(n as u64 + st.overflow_dropped, st.sets_complete);
        assert_eq!(
            st.sets_complete + st.sets_incomplete + s.open_sets() as u64,
            40
        );
    }

    #[test]
    fn duplicates_and_late_frames_are_counted_not_placed() {
        let mut s = trig(2);
        assert_eq!(s.push(f(0, 1, 0)).unwrap(), PushOutcome::Placed);
        assert_eq!(s.push(f(0, 1, 10)).unwrap(), PushOutcome::Duplicate);
        assert_eq!(s.push(f(1, 1, 2)).unwrap(), PushOutcome::Completed(1));
        assert_eq!(s.push(f(1, 1, 20)).unwrap(), PushOutcome::Duplicate);
        assert_eq!(s.push(f(1, 0, 30)).unwrap(), PushOutcome::Late);
        assert_eq!(s.push(f(0, 2, 5)).unwrap(), PushOutcome::NonMonotonic);
        let st = s.stats();
        assert_eq!((st.duplicates, st.late, st.non_monotonic), (2, 1, 1));
        assert_eq!(
            s.pop().unwrap().frames()[0].timestamp_ns,
            0,
            "first frame kept"
        );
    }

    #[test]
    fn skew_beyond_tolerance_is_flagged() {
        let mut s = trig(2);
        s.push(f(0, 0, 100)).unwrap();
        s.push(f(1, 0, 112)).unwrap();
        let set = s.pop().unwrap();
        assert!(!set.skew_ok());
        assert_eq!(set.skew_ns(), 12 * MS);
        assert_eq!(s.stats().skew_exceeded, 1);
        assert_eq!(s.stats().max_skew_ns, 12 * MS);
    }

    #[test]
    fn slow_consumer_loses_whole_old_sets() {
        let mut s = FrameSync::new(SyncConfig {
            max_ready_sets: 3,
            ..SyncConfig::by_trigger(2, 20.0)
        });
        for k in 0..10u64 {
            s.push(f(0, k, 50 * k)).unwrap();
            s.push(f(1, k, 50 * k)).unwrap();
        }
        assert_eq!(s.ready_sets(), 3);
        assert_eq!(s.stats().overflow_dropped, 7);
        let keys: Vec<u64> = std::iter::from_fn(|| s.pop()).map(|x| x.key()).collect();
        assert_eq!(keys, [7, 8, 9], "the newest sets survive, whole");
    }

    #[test]
    fn open_sets_are_bounded() {
        let mut s = trig(2);
        // camera 1 is dead: sets never complete.
        for k in 0..20u64 {
            s.push(f(0, k, 50 * k)).unwrap();
            assert!(s.open_sets() <= 4);
        }
        assert_eq!(s.stats().sets_incomplete, 16);
        // a frame for an evicted set is late, never completes it.
        assert_eq!(s.push(f(1, 3, 1000)).unwrap(), PushOutcome::Late);
        assert!(s.pop().is_none());
    }

    #[test]
    fn missing_trigger_is_an_error_in_trigger_mode() {
        let mut s = trig(2);
        let mut m = f(0, 0, 0);
        m.trigger = None;
        assert_eq!(s.push(m), Err(SyncError::NoTrigger(0)));
        assert_eq!(s.push(f(5, 0, 0)), Err(SyncError::CameraOutOfRange(5)));
        assert_eq!(s.stats().rejected, 2);
    }

    fn ts(camera: usize, ts_ms: u64) -> FrameMeta {
        FrameMeta {
            camera,
            sequence: 0,
            timestamp_ns: ts_ms * MS,
            trigger: None,
        }
    }

    #[test]
    fn timestamp_window_groups_nearby_frames() {
        let mut s = FrameSync::new(SyncConfig {
            cameras: 3,
            mode: SyncMode::Timestamp { window_ns: 20 * MS },
            skew_tolerance_ns: 8 * MS,
            max_open_sets: 4,
            max_ready_sets: 8,
        });
        // 20 Hz, cameras offset by 0, +4, −3 ms; camera 1 loses t=100.
        for k in 0..6u64 {
            let t = 50 * k + 100;
            s.push(ts(0, t)).unwrap();
            if t != 200 {
                s.push(ts(1, t + 4)).unwrap();
            }
            s.push(ts(2, t - 3)).unwrap();
        }
        let sets: Vec<_> = std::iter::from_fn(|| s.pop()).collect();
        assert_eq!(sets.len(), 5);
        for (i, set) in sets.iter().enumerate() {
            assert_eq!(set.key(), i as u64);
            assert_eq!(set.skew_ns(), 7 * MS);
            let t0 = set.frames()[0].timestamp_ns;
            assert!(set
                .frames()
                .iter()
                .all(|f| f.timestamp_ns.abs_diff(t0) <= 10 * MS));
        }
        assert_eq!(s.stats().sets_incomplete, 1);
    }

    #[test]
    fn timestamp_mode_counts_a_second_frame_in_the_window_as_duplicate() {
        let mut s = FrameSync::new(SyncConfig::by_timestamp(2, 20.0));
        s.push(ts(0, 100)).unwrap();
        assert_eq!(s.push(ts(0, 105)).unwrap(), PushOutcome::Duplicate);
        assert!(matches!(
            s.push(ts(1, 103)).unwrap(),
            PushOutcome::Completed(0)
        ));
        assert_eq!(s.push(ts(1, 104)).unwrap(), PushOutcome::Late);
    }
}
