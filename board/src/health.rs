//! Per-camera health: a small state machine (streaming → failed →
//! reopened) and counters (frames, fps, driver drops, corrupt buffers,
//! timeouts, errors, reopens), logged through `defmt` on the board and
//! `log` on a host.

use crate::log::{board_info, board_warn};
use crate::sync::SyncStats;
use std::time::{Duration, Instant};

/// Why a camera left the streaming state.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Failure {
    /// No frame arrived within the frame timeout.
    Timeout,
    /// The device vanished (`ENODEV`), or its descriptor went bad.
    Disconnected,
    /// Another error (its message).
    Error(String),
}

impl Failure {
    /// A short label for logs.
    pub fn label(&self) -> &str {
        match self {
            Self::Timeout => "timeout",
            Self::Disconnected => "disconnected",
            Self::Error(e) => e.as_str(),
        }
    }
}

/// Where a camera is.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum DeviceState {
    /// Opened and streaming.
    Streaming,
    /// Failed; closed, to be reopened at `retry_at`.
    Failed {
        /// What went wrong.
        failure: Failure,
        /// When the next reopen is tried.
        retry_at: Instant,
    },
}

/// Counters of one camera since the rig started.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct HealthCounters {
    /// Frames dequeued (good ones).
    pub frames: u64,
    /// Frames the driver dropped: gaps in its sequence numbers, counted
    /// from 0 at each (re)open's STREAMON. Frames lost after a stream's
    /// last dequeued frame (when the device fails) have no later number to
    /// show them and are not counted.
    ///
    /// Only the numbers are evidence: the timestamps are not. A driver
    /// stamps a buffer when it fills it, and that moment moves with the
    /// driver's scheduling (vivid under qemu's TCG stamps 14 % of the
    /// frames one number apart more than half a period off one period
    /// apart, 0.01 to 4.35 periods, see docs/reliability.md), so a count of
    /// frame periods between timestamps would report drops that did not
    /// happen.
    pub drops: u64,
    /// Frames that carried the same sequence number as the frame before
    /// them (the driver gave one number to two buffers; not a drop, and not
    /// counted in `drops`). V4L2's contract is one number per frame; a
    /// driver that breaks it (vivid under qemu's TCG, when its thread wakes
    /// early) can also lose one of two buffers it numbered alike, and that
    /// loss shows neither a gap nor a repeat: the number still arrives
    /// once. So this counts the driver's double numbering the rig was
    /// given, not such losses; while it stays 0 over a run, the driver
    /// showed no sign of it.
    pub repeats: u64,
    /// Buffers the driver flagged as corrupt (discarded).
    pub corrupt: u64,
    /// Timestamps that went backwards.
    pub non_monotonic: u64,
    /// Frame timeouts.
    pub timeouts: u64,
    /// Errors that closed the device (timeouts included).
    pub failures: u64,
    /// Successful reopens.
    pub reopens: u64,
    /// Failed reopen attempts.
    pub reopen_failures: u64,
    /// Frame rate from the last second of timestamps, Hz.
    pub fps: f32,
}

/// The health of one camera.
#[derive(Clone, Debug)]
pub struct Health {
    camera: usize,
    state: DeviceState,
    counters: HealthCounters,
    last_sequence: Option<u32>,
    last_timestamp_ns: Option<u64>,
    last_frame_at: Instant,
    window_start_ns: Option<u64>,
    window_frames: u32,
    backoff: Duration,
}

/// Sequence gaps this large (or larger) are a restart or a wrap of the
/// driver's numbering, not drops.
const MAX_GAP: u64 = 1 << 20;

/// Smallest and largest wait between reopen attempts.
const BACKOFF_MIN: Duration = Duration::from_millis(50);
const BACKOFF_MAX: Duration = Duration::from_secs(2);

impl Health {
    /// A streaming camera `camera`, opened at `now`.
    pub fn new(camera: usize, now: Instant) -> Self {
        Self {
            camera,
            state: DeviceState::Streaming,
            counters: HealthCounters::default(),
            last_sequence: None,
            last_timestamp_ns: None,
            last_frame_at: now,
            window_start_ns: None,
            window_frames: 0,
            backoff: BACKOFF_MIN,
        }
    }

    /// The current state.
    pub fn state(&self) -> &DeviceState {
        &self.state
    }

    /// True while streaming.
    pub fn is_streaming(&self) -> bool {
        self.state == DeviceState::Streaming
    }

    /// The counters.
    pub fn counters(&self) -> &HealthCounters {
        &self.counters
    }

    /// Records a good frame with the driver's `sequence` and timestamp (ns)
    /// dequeued at `now`; returns how many frames the driver dropped
    /// before it (sequence gap; for the first frame after an open, its
    /// sequence number), and whether the timestamp went backwards. A frame
    /// with the previous frame's number counts in
    /// [`HealthCounters::repeats`], with no gap.
    pub fn on_frame(&mut self, sequence: u32, timestamp_ns: u64, now: Instant) -> (u64, bool) {
        self.counters.frames += 1;
        self.last_frame_at = now;
        if self.last_sequence == Some(sequence) {
            self.counters.repeats += 1;
        }
        // V4L2 numbers a stream's frames from 0 at STREAMON, so the first
        // frame after an open counts the frames lost before it.
        let gap = match self.last_sequence {
            Some(prev) => u64::from(sequence.wrapping_sub(prev).wrapping_sub(1)),
            None => u64::from(sequence),
        };
        // A sequence that went backwards (wrapped or restarted) or repeated,
        // or a driver that does not start at 0, is no gap.
        let gap = if gap >= MAX_GAP { 0 } else { gap };
        self.counters.drops += gap;
        self.last_sequence = Some(sequence);
        let backwards = self.last_timestamp_ns.is_some_and(|t| timestamp_ns < t);
        if backwards {
            self.counters.non_monotonic += 1;
        } else {
            self.last_timestamp_ns = Some(timestamp_ns);
        }
        match self.window_start_ns {
            Some(start) if timestamp_ns > start => {
                self.window_frames += 1;
                if timestamp_ns >= start + 1_000_000_000 {
                    let dt = (timestamp_ns - start) as f32 * 1e-9;
                    self.counters.fps = self.window_frames as f32 / dt;
                    self.window_start_ns = Some(timestamp_ns);
                    self.window_frames = 0;
                }
            }
            Some(_) => {}
            None => {
                self.window_start_ns = Some(timestamp_ns);
                self.window_frames = 0;
            }
        }
        (gap, backwards)
    }

    /// Records a buffer the driver flagged as corrupt.
    pub fn on_corrupt(&mut self) {
        self.counters.corrupt += 1;
    }

    /// True when streaming and no frame came for `timeout` until `now`.
    pub fn timed_out(&self, timeout: Duration, now: Instant) -> bool {
        self.is_streaming() && now.duration_since(self.last_frame_at) > timeout
    }

    /// Moves to the failed state at `now`; the first reopen is tried after
    /// the current backoff.
    pub fn on_failure(&mut self, failure: Failure, now: Instant) {
        if failure == Failure::Timeout {
            self.counters.timeouts += 1;
        }
        self.counters.failures += 1;
        board_warn!(
            "camera {}: {}; closing, reopen in {} ms",
            self.camera,
            failure.label(),
            self.backoff.as_millis() as u64
        );
        self.state = DeviceState::Failed {
            failure,
            retry_at: now + self.backoff,
        };
    }

    /// True when failed and the reopen time has come.
    pub fn should_retry(&self, now: Instant) -> bool {
        matches!(&self.state, DeviceState::Failed { retry_at, .. } if now >= *retry_at)
    }

    /// When the next reopen attempt is due, if failed.
    pub fn retry_at(&self) -> Option<Instant> {
        match &self.state {
            DeviceState::Failed { retry_at, .. } => Some(*retry_at),
            DeviceState::Streaming => None,
        }
    }

    /// Records a failed reopen at `now`: the wait doubles (up to 2 s).
    pub fn on_reopen_failed(&mut self, now: Instant) {
        self.counters.reopen_failures += 1;
        self.backoff = (self.backoff * 2).min(BACKOFF_MAX);
        if let DeviceState::Failed { retry_at, .. } = &mut self.state {
            *retry_at = now + self.backoff;
        }
    }

    /// Records a successful reopen at `now`: streaming again, sequence
    /// numbering restarts.
    pub fn on_reopened(&mut self, now: Instant) {
        self.counters.reopens += 1;
        self.backoff = BACKOFF_MIN;
        self.state = DeviceState::Streaming;
        self.last_sequence = None;
        self.last_frame_at = now;
        self.window_start_ns = None;
        board_info!(
            "camera {}: reopened (reopen #{})",
            self.camera,
            self.counters.reopens
        );
    }

    /// Logs this camera's counters (info level).
    pub fn log(&self) {
        let c = &self.counters;
        board_info!(
            "camera {}: {} fps {}, frames {}, drops {}, repeats {}, corrupt {}, timeouts {}, reopens {}",
            self.camera,
            if self.is_streaming() {
                "streaming"
            } else {
                "failed"
            },
            c.fps,
            c.frames,
            c.drops,
            c.repeats,
            c.corrupt,
            c.timeouts,
            c.reopens
        );
    }
}

/// Logs the rig's counters: every camera's health and the sync's sets,
/// drops and skew (info level).
pub fn log_rig(cameras: &[Health], sync: &SyncStats) {
    for h in cameras {
        h.log();
    }
    board_info!(
        "sync: sets {} (taken {}), incomplete {}, overflow {}, duplicates {}, late {}, skew max {} us last {} us, over tolerance {}",
        sync.sets_complete,
        sync.sets_taken,
        sync.sets_incomplete,
        sync.overflow_dropped,
        sync.duplicates,
        sync.late,
        sync.max_skew_ns / 1000,
        sync.last_skew_ns / 1000,
        sync.skew_exceeded
    );
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sequence_gaps_count_as_drops() {
        let t = Instant::now();
        let mut h = Health::new(0, t);
        assert_eq!(h.on_frame(0, 0, t), (0, false));
        assert_eq!(h.on_frame(1, 10, t), (0, false));
        assert_eq!(h.on_frame(4, 40, t), (2, false));
        assert_eq!(h.on_frame(5, 30, t), (0, true));
        assert_eq!(h.counters().drops, 2);
        assert_eq!(h.counters().non_monotonic, 1);
    }

    #[test]
    fn a_number_given_twice_is_a_repeat_not_a_drop() {
        let t = Instant::now();
        let mut h = Health::new(0, t);
        assert_eq!(h.on_frame(0, 0, t).0, 0);
        // The driver gave number 1 to two buffers (distinct timestamps).
        assert_eq!(h.on_frame(1, 16, t).0, 0);
        assert_eq!(h.on_frame(1, 20, t).0, 0);
        assert_eq!(h.counters().repeats, 1);
        // A gap right after the repeat is still counted, once.
        assert_eq!(h.on_frame(4, 66, t).0, 2);
        assert_eq!(h.on_frame(4, 70, t).0, 0);
        assert_eq!(h.on_frame(4, 72, t).0, 0);
        let c = h.counters();
        assert_eq!(
            (c.frames, c.drops, c.repeats, c.non_monotonic),
            (6, 2, 3, 0)
        );
    }

    #[test]
    fn timestamps_far_apart_without_a_sequence_gap_are_no_drop() {
        // Fill-time stamps jitter: 1.9 and 0.46 periods between numbers one
        // apart (as vivid under TCG gives them) lose no frame.
        let t = Instant::now();
        let mut h = Health::new(0, t);
        let period = 16_683_000u64;
        h.on_frame(0, 0, t);
        h.on_frame(1, period * 19 / 10, t);
        h.on_frame(2, period * 19 / 10 + period * 46 / 100, t);
        h.on_frame(3, 5 * period, t);
        let c = h.counters();
        assert_eq!((c.drops, c.repeats), (0, 0));
    }

    #[test]
    fn the_first_frame_after_a_reopen_is_no_repeat() {
        let t = Instant::now();
        let mut h = Health::new(0, t);
        h.on_frame(0, 0, t);
        h.on_failure(Failure::Disconnected, t);
        h.on_reopened(t);
        // The new stream starts at 0 again (the old one's last number),
        // then repeats its own 0.
        assert_eq!(h.on_frame(0, 20, t).0, 0);
        assert_eq!(h.counters().repeats, 0);
        assert_eq!(h.on_frame(0, 30, t).0, 0);
        assert_eq!(h.counters().repeats, 1);
        // A wrap of the numbering is no repeat and no gap.
        h.on_failure(Failure::Disconnected, t);
        h.on_reopened(t);
        h.on_frame(u32::MAX, 40, t);
        assert_eq!(h.on_frame(0, 50, t).0, 0);
        let c = h.counters();
        assert_eq!((c.drops, c.repeats), (0, 1));
    }

    #[test]
    fn fps_from_timestamps() {
        let t = Instant::now();
        let mut h = Health::new(0, t);
        for i in 0..=40u32 {
            h.on_frame(i, u64::from(i) * 50_000_000, t);
        }
        assert!(
            (h.counters().fps - 20.0).abs() < 0.01,
            "{}",
            h.counters().fps
        );
    }

    #[test]
    fn failure_reopen_cycle_with_backoff() {
        let t = Instant::now();
        let mut h = Health::new(1, t);
        assert!(h.timed_out(Duration::from_millis(100), t + Duration::from_millis(150)));
        h.on_failure(Failure::Timeout, t);
        assert!(!h.is_streaming());
        assert!(!h.should_retry(t + Duration::from_millis(10)));
        assert!(h.should_retry(t + BACKOFF_MIN));
        h.on_reopen_failed(t + BACKOFF_MIN);
        assert_eq!(h.retry_at(), Some(t + 3 * BACKOFF_MIN));
        h.on_reopened(t + 3 * BACKOFF_MIN);
        assert!(h.is_streaming());
        let c = h.counters();
        assert_eq!(
            (c.timeouts, c.failures, c.reopens, c.reopen_failures),
            (1, 1, 1, 1)
        );
        // Numbering restarts after a reopen: no false drops.
        assert_eq!(h.on_frame(0, 1, t).0, 0);
    }

    #[test]
    fn frames_lost_before_the_first_of_a_stream_count_as_drops() {
        let t = Instant::now();
        let mut h = Health::new(0, t);
        // Frames 0..=2 of the stream never reached the application.
        assert_eq!(h.on_frame(3, 30, t).0, 3);
        assert_eq!(h.on_frame(4, 40, t).0, 0);
        h.on_failure(Failure::Disconnected, t);
        h.on_reopened(t);
        assert_eq!(h.on_frame(1, 50, t).0, 1);
        assert_eq!(h.counters().drops, 4);
        // A driver numbering from far away (a wrap test) is not a drop.
        h.on_failure(Failure::Disconnected, t);
        h.on_reopened(t);
        assert_eq!(h.on_frame(u32::MAX - 127, 60, t).0, 0);
        assert_eq!(h.on_frame(u32::MAX, 70, t).0, 126);
        assert_eq!(h.on_frame(0, 80, t).0, 0);
        assert_eq!(h.counters().drops, 130);
    }
}
