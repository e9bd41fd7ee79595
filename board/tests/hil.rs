//! Hardware-in-the-loop tests of the board layer against the kernel's
//! `vivid` driver, run inside the qemu guest that `tests/hil/run-hil.sh`
//! boots (`vivid n_devs=4`: cameras `/dev/video0..3`, their HDMI outputs
//! `/dev/video4..7`, each output looped back to its camera).
//!
//! A feeder thread writes a frame id into the pixels it sends through the
//! output nodes (a new id every 50 ms, the rig's 20 Hz trigger period); the
//! capture side reads it back from the pixels and frame sets are matched by
//! it. Outside the guest (no `OMNISLAM_HIL=1`) every test is skipped, so
//! `cargo test --workspace` passes on a host without V4L2.
//!
//! Custom harness: prints `test NAME ... ok|FAILED` and a final
//! `N passed, M failed` line; exits non-zero when a test failed.

use omnislam_board::rig::SetupHook;
use omnislam_board::v4l2::abi::DvTimings;
use omnislam_board::v4l2::{Device, PixelFormat, V4l2Error};
use omnislam_board::{
    CameraConfig, CaptureConfig, CaptureRig, ControlTrigger, FrameKey, FrameSet, SyncConfig,
    Trigger, TriggerRate,
};
use omnislam_core::image::ImageView;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

const CAMERAS: usize = 4;
const WIDTH: u32 = 640;
const HEIGHT: u32 = 480;
/// The feeder's id period: one id per 50 ms "trigger" (20 Hz).
const ID_PERIOD: Duration = Duration::from_millis(50);
/// Frame-id code: 16 id bits then their 16 complements, one 16×16 cell
/// each, along the top of the image.
const CELL: usize = 16;
const BITS: usize = 16;

fn cam_path(i: usize) -> PathBuf {
    PathBuf::from(format!("/dev/video{i}"))
}
fn out_path(i: usize) -> PathBuf {
    PathBuf::from(format!("/dev/video{}", i + CAMERAS))
}

type TestResult = Result<(), String>;

macro_rules! ensure {
    ($cond:expr, $($fmt:tt)*) => {
        if !$cond {
            return Err(format!($($fmt)*));
        }
    };
}

fn e2s<E: std::fmt::Display>(e: E) -> String {
    e.to_string()
}

// ---------------------------------------------------------------- id code

fn encode_id(img: &mut [u8], stride: usize, id: u16) {
    for cell in 0..2 * BITS {
        let bit = if cell < BITS {
            (id >> cell) & 1
        } else {
            !(id >> (cell - BITS)) & 1
        };
        let v = if bit == 1 { 255 } else { 0 };
        for r in 0..CELL {
            let row = &mut img[r * stride..];
            row[cell * CELL..(cell + 1) * CELL].fill(v);
        }
    }
}

/// The id in a captured frame, or `None` when the cells do not hold a
/// valid code (e.g. the test pattern before the output starts).
fn decode_id(v: &ImageView<'_>) -> Option<u16> {
    let mut bits = 0u32;
    for cell in 0..2 * BITS {
        let p = v.get(cell * CELL + CELL / 2, CELL / 2)?;
        if p.abs_diff(128) < 100 {
            return None;
        }
        if p > 128 {
            bits |= 1 << cell;
        }
    }
    let (id, not_id) = ((bits & 0xffff) as u16, (bits >> 16) as u16);
    (id == !not_id).then_some(id)
}

// ------------------------------------------------------------ vivid set-up

fn vga(dev: &Device) -> Result<DvTimings, V4l2Error> {
    dev.dv_timings()?
        .into_iter()
        .find(|t| t.width() == WIDTH && t.height() == HEIGHT && t.interlaced() == 0)
        .ok_or(V4l2Error::UnsupportedFormat(0))
}

/// HDMI input at 640×480p60, output looped to capture, no OSD text.
fn capture_setup() -> SetupHook {
    Arc::new(|dev: &mut Device| {
        dev.select_port_by_name("HDMI")?;
        let t = vga(dev)?;
        dev.set_dv_timings(&t)?;
        dev.set_control_by_name("Loop Video", 1)?;
        dev.set_control_by_name("OSD Text Mode", 2)?;
        Ok(())
    })
}

/// Resets every control of every vivid node to its default.
fn reset_vivid() -> Result<usize, String> {
    let mut n = 0;
    for i in 0..2 * CAMERAS {
        let d = Device::open(&PathBuf::from(format!("/dev/video{i}"))).map_err(e2s)?;
        n += d.reset_controls().map_err(e2s)?;
    }
    Ok(n)
}

fn set_capture_control(camera: usize, name: &str, value: i64) -> TestResult {
    let d = Device::open(&cam_path(camera)).map_err(e2s)?;
    d.set_control_by_name(name, value).map_err(e2s)
}

/// Feeds the four output nodes: every buffer it queues carries the id
/// `elapsed / ID_PERIOD` in its top cells, over a fixed gradient.
struct Feeder {
    stop: Arc<AtomicBool>,
    handle: Option<JoinHandle<Result<u64, String>>>,
}

impl Feeder {
    fn start() -> Result<Self, String> {
        let mut outs = Vec::new();
        for i in 0..CAMERAS {
            let mut d = Device::open(&out_path(i)).map_err(e2s)?;
            d.select_port_by_name("HDMI").map_err(e2s)?;
            let t = vga(&d).map_err(e2s)?;
            d.set_dv_timings(&t).map_err(e2s)?;
            let pix = d
                .set_format(WIDTH, HEIGHT, PixelFormat::Grey.fourcc())
                .map_err(e2s)?;
            d.request_buffers(3).map_err(e2s)?;
            for b in 0..d.buffer_count() as u32 {
                let buf = d.buffer_mut(b).map_err(e2s)?;
                for (k, px) in buf.iter_mut().enumerate() {
                    let (x, y) = (k % pix.bytesperline as usize, k / pix.bytesperline as usize);
                    *px = ((x / 4 + y / 4 + 40 * i) % 200) as u8 + 20;
                }
            }
            d.stream_on().map_err(e2s)?;
            outs.push((d, pix));
        }
        let stop = Arc::new(AtomicBool::new(false));
        let flag = Arc::clone(&stop);
        let handle = std::thread::spawn(move || -> Result<u64, String> {
            let t0 = Instant::now();
            let mut queued = [0usize; CAMERAS];
            let mut sent = 0u64;
            while !flag.load(Ordering::Relaxed) {
                for (i, (d, pix)) in outs.iter_mut().enumerate() {
                    while let Some(_b) = d.dequeue().map_err(e2s)? {
                        queued[i] = queued[i].saturating_sub(1);
                    }
                    // Two buffers queued keep the output fed with little latency.
                    if queued[i] < 2 {
                        if let Some(b) = d.free_buffer() {
                            let id = (t0.elapsed().as_nanos() / ID_PERIOD.as_nanos()) as u16;
                            let stride = pix.bytesperline as usize;
                            encode_id(d.buffer_mut(b).map_err(e2s)?, stride, id);
                            d.queue(b, pix.sizeimage as usize).map_err(e2s)?;
                            queued[i] += 1;
                            sent += 1;
                        }
                    }
                }
                std::thread::sleep(Duration::from_millis(2));
            }
            Ok(sent)
        });
        Ok(Self {
            stop,
            handle: Some(handle),
        })
    }

    fn stop(&mut self) -> Result<u64, String> {
        self.stop.store(true, Ordering::Relaxed);
        match self.handle.take() {
            Some(h) => h.join().map_err(|_| "feeder panicked".to_string())?,
            None => Ok(0),
        }
    }
}

// ------------------------------------------------------------------- rigs

fn rate() -> TriggerRate {
    TriggerRate::new(20.0).unwrap_or_else(|_| unreachable!())
}

fn open_rig(
    sync: SyncConfig,
    frame_timeout: Duration,
) -> Result<CaptureRig<ControlTrigger>, String> {
    let key = FrameKey::Custom(Box::new(|f| decode_id(&f.view()).map(u64::from)));
    open_rig_keyed(sync, frame_timeout, key)
}

/// [`open_rig`] with the frames' trigger numbers read by `key`.
fn open_rig_keyed(
    sync: SyncConfig,
    frame_timeout: Duration,
    key: FrameKey,
) -> Result<CaptureRig<ControlTrigger>, String> {
    let cameras = (0..CAMERAS)
        .map(|i| CameraConfig {
            format: Some(PixelFormat::Grey),
            buffers: 8,
            setup: Some(capture_setup()),
            ..CameraConfig::new(cam_path(i))
        })
        .collect();
    let config = CaptureConfig {
        cameras,
        sync,
        frame_timeout,
        key,
        log_interval: Some(Duration::from_secs(1)),
    };
    // vivid's "Button" control stands in for a camera's software trigger.
    CaptureRig::open(config, ControlTrigger::new("Button", rate())).map_err(e2s)
}

/// What a test saw of the sets it took.
#[derive(Default)]
struct Seen {
    sets: u64,
    last_key: Option<u64>,
    last_ts: Vec<Option<u64>>,
    max_skew: u64,
    skews_over: u64,
}

impl Seen {
    fn new() -> Self {
        Self {
            last_ts: vec![None; CAMERAS],
            ..Default::default()
        }
    }

    /// Checks one set: every frame's pixel id is the set's key, frames are
    /// in camera order, keys rise, timestamps rise per camera, and the
    /// reported skew is the timestamps' spread.
    fn check(&mut self, set: &FrameSet, tolerance_ns: u64) -> TestResult {
        ensure!(
            set.frames().len() == CAMERAS,
            "set of {} frames",
            set.frames().len()
        );
        let (mut lo, mut hi) = (u64::MAX, 0);
        for (cam, f) in set.frames().iter().enumerate() {
            let m = f.meta();
            ensure!(
                m.camera == cam,
                "frame of camera {} in slot {cam}",
                m.camera
            );
            let id = decode_id(&f.view());
            ensure!(
                id.map(u64::from) == Some(set.key()),
                "set {} holds camera {cam}'s frame with pixel id {id:?}",
                set.key()
            );
            ensure!(f.is_zero_copy(), "GREY frame was copied");
            if let Some(prev) = self.last_ts[cam] {
                ensure!(
                    m.timestamp_ns > prev,
                    "camera {cam}: timestamp {} after {prev}",
                    m.timestamp_ns
                );
            }
            self.last_ts[cam] = Some(m.timestamp_ns);
            lo = lo.min(m.timestamp_ns);
            hi = hi.max(m.timestamp_ns);
        }
        ensure!(
            set.skew_ns() == hi - lo,
            "skew {} reported, {} measured",
            set.skew_ns(),
            hi - lo
        );
        ensure!(
            set.skew_ok() == (hi - lo <= tolerance_ns),
            "skew flag wrong"
        );
        if let Some(k) = self.last_key {
            ensure!(set.key() > k, "set key {} after {k}", set.key());
        }
        self.last_key = Some(set.key());
        self.max_skew = self.max_skew.max(hi - lo);
        self.skews_over += u64::from(hi - lo > tolerance_ns);
        self.sets += 1;
        Ok(())
    }
}

fn run_for(
    rig: &mut CaptureRig<ControlTrigger>,
    seen: &mut Seen,
    tol: u64,
    d: Duration,
) -> TestResult {
    let end = Instant::now() + d;
    while Instant::now() < end {
        if let Some(set) = rig
            .next_set(end.saturating_duration_since(Instant::now()))
            .map_err(e2s)?
        {
            seen.check(&set, tol)?;
        }
    }
    Ok(())
}

// ------------------------------------------------------------------ tests

#[path = "hil/soak.rs"]
mod soak;

fn four_cameras_stream_and_sets_never_mix_ids() -> TestResult {
    let sync = SyncConfig::by_trigger(CAMERAS, 20.0);
    let tol = sync.skew_tolerance_ns;
    let mut rig = open_rig(sync, Duration::from_secs(1))?;
    let mut seen = Seen::new();
    run_for(&mut rig, &mut seen, tol, Duration::from_secs(4))?;
    rig.log_stats();
    let st = rig.sync_stats().clone();
    println!(
        "  sets {} (incomplete {}, overflow {}), duplicates {}, max skew {:.1} ms, triggers fired {}",
        seen.sets,
        st.sets_incomplete,
        st.overflow_dropped,
        st.duplicates,
        st.max_skew_ns as f64 * 1e-6,
        rig.trigger().fired()
    );
    for (cam, h) in rig.health().iter().enumerate() {
        let c = h.counters();
        println!(
            "  camera {cam}: {} frames, {:.1} fps, {} driver drops",
            c.frames, c.fps, c.drops
        );
        ensure!(
            h.is_streaming() && c.frames > 80,
            "camera {cam} did not stream: {c:?}"
        );
    }
    // 4 s at 20 ids/s: ~80 ids (55-70 complete sets seen on a loaded
    // 2-core host); allow for start-up and TCG hiccups.
    ensure!(seen.sets >= 40, "only {} frame sets in 4 s", seen.sets);
    ensure!(
        st.duplicates > 0,
        "60 Hz cameras on 20 Hz ids must see duplicates"
    );
    ensure!(
        rig.trigger().fired() >= 40 && rig.trigger().failures() == 0,
        "button trigger failed"
    );
    Ok(())
}

fn injected_drops_are_detected_counted_and_never_mismatched() -> TestResult {
    // Camera 1 drops half its buffers, camera 2 a quarter.
    set_capture_control(1, "Percentage of Dropped Buffers", 50)?;
    set_capture_control(2, "Percentage of Dropped Buffers", 25)?;
    let sync = SyncConfig::by_trigger(CAMERAS, 20.0);
    let tol = sync.skew_tolerance_ns;
    let mut rig = open_rig(sync, Duration::from_secs(1))?;
    let mut seen = Seen::new();
    run_for(&mut rig, &mut seen, tol, Duration::from_secs(4))?;
    rig.log_stats();
    let st = rig.sync_stats().clone();
    let h: Vec<_> = rig.health().iter().map(|h| h.counters().clone()).collect();
    let share = |c: &omnislam_board::health::HealthCounters| {
        c.drops as f64 / (c.drops + c.frames).max(1) as f64
    };
    println!(
        "  driver drops: {:?} (share {:.2} {:.2} {:.2} {:.2}); missed ids {:?}; sets {} incomplete {}",
        h.iter().map(|c| c.drops).collect::<Vec<_>>(),
        share(&h[0]),
        share(&h[1]),
        share(&h[2]),
        share(&h[3]),
        st.missed,
        seen.sets,
        st.sets_incomplete
    );
    // Under TCG every camera already loses frames (the capture thread
    // falls behind and vivid skips sequence numbers): the uninjected
    // cameras 0 and 3 give that baseline, and an injected share p on top of
    // it gives 1 - (1 - base)(1 - p).
    let base = (share(&h[0]) + share(&h[3])) / 2.0;
    let expect = |p: f64| 1.0 - (1.0 - base) * (1.0 - p);
    for (cam, p) in [(1, 0.5), (2, 0.25)] {
        ensure!(
            (share(&h[cam]) - expect(p)).abs() < 0.15,
            "camera {cam} drop share {:.2}, {:.2} expected ({p} injected over a baseline of {base:.2})",
            share(&h[cam]),
            expect(p)
        );
    }
    ensure!(
        h[1].drops > h[0].drops && h[1].drops > h[3].drops,
        "drops not attributed to camera 1"
    );
    ensure!(
        st.missed[1] > 0 && st.sets_incomplete > 0,
        "lost ids of camera 1 not reported"
    );
    // Camera 1 alone loses over half its ids: 30-40 complete sets of ~80
    // were seen on a loaded 2-core host.
    ensure!(seen.sets >= 15, "only {} sets", seen.sets);
    Ok(())
}

fn skew_beyond_tolerance_is_reported() -> TestResult {
    // A 2 ms tolerance: the loopback's independent output and capture
    // clocks put most sets beyond it.
    let mut sync = SyncConfig::by_trigger(CAMERAS, 20.0);
    sync.skew_tolerance_ns = 2_000_000;
    let mut rig = open_rig(sync, Duration::from_secs(1))?;
    let mut seen = Seen::new();
    run_for(&mut rig, &mut seen, 2_000_000, Duration::from_secs(3))?;
    let st = rig.sync_stats().clone();
    println!(
        "  {} sets, {} beyond 2 ms (sync counted {}), max skew {:.1} ms (sync {:.1} ms)",
        seen.sets,
        seen.skews_over,
        st.skew_exceeded,
        seen.max_skew as f64 * 1e-6,
        st.max_skew_ns as f64 * 1e-6
    );
    ensure!(seen.sets >= 30, "only {} sets", seen.sets);
    ensure!(
        seen.skews_over > 0,
        "no set beyond 2 ms: the test cannot tell"
    );
    // The sync counts every complete set; some may still sit in its queue.
    ensure!(
        st.skew_exceeded >= seen.skews_over && st.skew_exceeded <= seen.skews_over + 4,
        "sync counted {} skewed sets, test saw {}",
        st.skew_exceeded,
        seen.skews_over
    );
    ensure!(st.max_skew_ns >= seen.max_skew, "max skew under-reported");
    Ok(())
}

fn a_device_closed_under_the_loop_is_reported_and_reopened() -> TestResult {
    let sync = SyncConfig::by_trigger(CAMERAS, 20.0);
    let tol = sync.skew_tolerance_ns;
    let mut rig = open_rig(sync, Duration::from_secs(1))?;
    let mut seen = Seen::new();
    run_for(&mut rig, &mut seen, tol, Duration::from_secs(1))?;
    let before = seen.sets;
    // Close camera 2's node under the loop: its descriptor now is /dev/null.
    let null = std::fs::File::open("/dev/null").map_err(e2s)?;
    rig.device_mut(2)
        .ok_or("camera 2 not open")?
        .clobber_fd_with(std::os::fd::AsFd::as_fd(&null))
        .map_err(e2s)?;
    let cut = seen.last_key.unwrap_or(0);
    run_for(&mut rig, &mut seen, tol, Duration::from_secs(3))?;
    rig.log_stats();
    let h = rig.health()[2].counters().clone();
    println!(
        "  camera 2: failures {}, reopens {} (failed tries {}); sets {} before, {} after, last key {:?} (cut at {cut})",
        h.failures,
        h.reopens,
        h.reopen_failures,
        before,
        seen.sets - before,
        seen.last_key
    );
    ensure!(h.failures >= 1, "closing the node was not reported");
    ensure!(
        h.reopens >= 1 && rig.health()[2].is_streaming(),
        "camera 2 not reopened"
    );
    ensure!(
        seen.last_key.unwrap_or(0) > cut + 20,
        "frame sets did not resume after the reopen"
    );
    Ok(())
}

fn a_silent_device_times_out_and_recovers() -> TestResult {
    let sync = SyncConfig::by_trigger(CAMERAS, 20.0);
    let tol = sync.skew_tolerance_ns;
    let mut rig = open_rig(sync, Duration::from_millis(400))?;
    let mut seen = Seen::new();
    run_for(&mut rig, &mut seen, tol, Duration::from_millis(500))?;
    // Camera 3 stops delivering (every buffer dropped) for 1.5 s.
    set_capture_control(3, "Percentage of Dropped Buffers", 100)?;
    run_for(&mut rig, &mut seen, tol, Duration::from_millis(1500))?;
    let silent_key = seen.last_key;
    set_capture_control(3, "Percentage of Dropped Buffers", 0)?;
    run_for(&mut rig, &mut seen, tol, Duration::from_secs(2))?;
    let h = rig.health()[3].counters().clone();
    println!(
        "  camera 3: timeouts {}, reopens {}; last key while silent {:?}, at end {:?}",
        h.timeouts, h.reopens, silent_key, seen.last_key
    );
    ensure!(h.timeouts >= 1, "silence not detected");
    ensure!(
        rig.health()[3].is_streaming() && h.reopens >= 1,
        "camera 3 not back"
    );
    ensure!(
        seen.last_key > silent_key.map(|k| k + 10),
        "sets did not resume"
    );
    Ok(())
}

// ---------------------------------------------------------------- harness

/// A minimal `log` sink for the guest (`RUST_LOG` = a level name, default
/// `warn`): keeps env_logger and its regex/time dependencies out of the
/// static guest build.
struct GuestLogger;

impl log::Log for GuestLogger {
    fn enabled(&self, m: &log::Metadata<'_>) -> bool {
        m.level() <= log::max_level()
    }
    fn log(&self, r: &log::Record<'_>) {
        if self.enabled(r.metadata()) {
            println!("[{} {}] {}", r.level(), r.target(), r.args());
        }
    }
    fn flush(&self) {}
}

fn init_logging() {
    static LOGGER: GuestLogger = GuestLogger;
    let level = std::env::var("RUST_LOG")
        .ok()
        .and_then(|v| v.parse::<log::LevelFilter>().ok())
        .unwrap_or(log::LevelFilter::Warn);
    if log::set_logger(&LOGGER).is_ok() {
        log::set_max_level(level);
    }
}

fn main() {
    init_logging();
    if std::env::var_os("OMNISLAM_HIL").is_none() {
        let msg = "hil: SKIPPED all 6 hardware-in-the-loop tests: they need vivid and run inside the qemu guest (OMNISLAM_HIL=1); run tests/hil/run-hil.sh";
        println!("{msg}");
        eprintln!("{msg}");
        return;
    }
    let filter = std::env::var("OMNISLAM_HIL_FILTER").unwrap_or_default();
    if !Path::new("/dev/video7").exists() {
        println!("hil: /dev/video0..7 missing (vivid not loaded with n_devs=4?)");
        println!("0 passed, 1 failed");
        std::process::exit(1);
    }
    type HilTest = (&'static str, fn() -> TestResult);
    let tests: [HilTest; 6] = [
        (
            "four_cameras_stream_and_sets_never_mix_ids",
            four_cameras_stream_and_sets_never_mix_ids,
        ),
        (
            "injected_drops_are_detected_counted_and_never_mismatched",
            injected_drops_are_detected_counted_and_never_mismatched,
        ),
        (
            "skew_beyond_tolerance_is_reported",
            skew_beyond_tolerance_is_reported,
        ),
        (
            "a_device_closed_under_the_loop_is_reported_and_reopened",
            a_device_closed_under_the_loop_is_reported_and_reopened,
        ),
        (
            "a_silent_device_times_out_and_recovers",
            a_silent_device_times_out_and_recovers,
        ),
        // 60 sets by default; `run-hil.sh --soak` asks for 10 000.
        ("capture_soak", soak::capture_soak),
    ];
    let (mut passed, mut failed) = (0, 0);
    let mut feeder = match reset_vivid().and_then(|_| Feeder::start()) {
        Ok(f) => f,
        Err(e) => {
            println!("hil: cannot start the output feeder: {e}");
            println!("0 passed, {} failed", tests.len());
            std::process::exit(1);
        }
    };
    for (name, test) in tests {
        if !name.contains(filter.as_str()) {
            continue;
        }
        let t0 = Instant::now();
        // vivid's controls persist while the module is loaded: reset them
        // (the capture set-up hook turns the loopback on again).
        let r = reset_vivid().and_then(|_| {
            std::panic::catch_unwind(test).unwrap_or_else(|_| Err("panicked".to_string()))
        });
        let _ = reset_vivid();
        match r {
            Ok(()) => {
                passed += 1;
                println!("test {name} ... ok ({:.1} s)", t0.elapsed().as_secs_f64());
            }
            Err(e) => {
                failed += 1;
                println!(
                    "test {name} ... FAILED ({:.1} s): {e}",
                    t0.elapsed().as_secs_f64()
                );
            }
        }
    }
    match feeder.stop() {
        Ok(n) => println!("hil: feeder queued {n} output frames"),
        Err(e) => {
            failed += 1;
            println!("hil: feeder failed: {e}");
        }
    }
    if passed + failed == 0 {
        println!("hil: no test name contains OMNISLAM_HIL_FILTER={filter:?}");
        failed = 1;
    }
    println!("{passed} passed, {failed} failed");
    std::process::exit(if failed == 0 { 0 } else { 1 });
}
