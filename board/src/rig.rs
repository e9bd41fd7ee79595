//! The capture loop: opens the rig's cameras, fires the trigger at its
//! rate, polls every camera, turns dequeued buffers into [`Frame`]s (zero
//! copy for GREY), feeds [`FrameSync`], and keeps every camera healthy:
//! a camera that errors, disappears or stops delivering frames is closed,
//! reported and reopened with backoff while the others keep streaming.

use crate::frame_set::{Frame, FrameMeta, FrameSet};
use crate::health::{self, Failure, Health};
use crate::log::{board_debug, board_warn};
use crate::sync::{FrameSync, SyncConfig, SyncStats};
use crate::trigger::{ControlTarget, Trigger, TriggerError};
use crate::v4l2::abi::PixFormat;
use crate::v4l2::format::{self, PixelFormat};
use crate::v4l2::{ControlInfo, Device, V4l2Error};
use nix::poll::{PollFd, PollFlags, PollTimeout};
use std::path::PathBuf;
use std::sync::Arc;
use std::time::{Duration, Instant};

/// Device-specific set-up run after every (re)open, before the format is
/// set (e.g. selecting an input, DV timings, driver controls).
pub type SetupHook = Arc<dyn Fn(&mut Device) -> Result<(), V4l2Error> + Send + Sync>;

/// Reads a frame's trigger number from the frame itself (e.g. an id in its
/// pixels); `None` discards the frame.
pub type KeyFn = Box<dyn FnMut(&Frame) -> Option<u64> + Send>;

/// Fault injection: called with the camera index on every buffer the rig
/// dequeues, before the rig looks at it; `true` sends the buffer straight
/// back to the driver unseen, as if the driver had dropped the frame (the
/// rig then sees a gap in the sequence numbers). Set with
/// [`CaptureRig::inject_drops`]; for soak and fault tests.
pub type DropFilter = Box<dyn FnMut(usize, &crate::v4l2::Dequeued) -> bool + Send>;

/// How one camera is opened.
#[derive(Clone)]
pub struct CameraConfig {
    /// Device node, e.g. `/dev/video0`.
    pub path: PathBuf,
    /// Requested width in pixels (0: keep the device's).
    pub width: u32,
    /// Requested height in pixels (0: keep the device's).
    pub height: u32,
    /// Pixel format; `None` picks the first of GREY, Y16, YUYV offered.
    pub format: Option<PixelFormat>,
    /// Frame rate as `(numerator, denominator)` frames per second, set with
    /// `S_PARM` where the device allows it.
    pub fps: Option<(u32, u32)>,
    /// Number of mmap buffers to request.
    pub buffers: u32,
    /// Controls written (by name) after each open.
    pub controls: Vec<(String, i64)>,
    /// Device-specific set-up after each open.
    pub setup: Option<SetupHook>,
}

impl CameraConfig {
    /// Defaults for `path`: device's size, automatic format, 6 buffers.
    pub fn new(path: impl Into<PathBuf>) -> Self {
        Self {
            path: path.into(),
            width: 0,
            height: 0,
            format: None,
            fps: None,
            buffers: 6,
            controls: Vec::new(),
            setup: None,
        }
    }
}

impl core::fmt::Debug for CameraConfig {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("CameraConfig")
            .field("path", &self.path)
            .field("size", &(self.width, self.height))
            .field("format", &self.format)
            .field("fps", &self.fps)
            .field("buffers", &self.buffers)
            .field("controls", &self.controls)
            .field("setup", &self.setup.is_some())
            .finish()
    }
}

/// Where a frame's trigger number comes from.
pub enum FrameKey {
    /// From the driver's sequence number: trigger `n` is the camera's `n`-th
    /// frame since its first (driver drops leave gaps, so they stay
    /// aligned). After a reopen, numbering resumes at the trigger count.
    Sequence,
    /// No trigger number (use a timestamp-window [`crate::SyncMode`]).
    Timestamp,
    /// Read from the frame.
    Custom(KeyFn),
}

/// How the rig runs.
pub struct CaptureConfig {
    /// The cameras, in rig order.
    pub cameras: Vec<CameraConfig>,
    /// Frame-set assembly.
    pub sync: SyncConfig,
    /// A streaming camera without a frame for this long is reopened.
    pub frame_timeout: Duration,
    /// Where trigger numbers come from.
    pub key: FrameKey,
    /// Counters are logged this often (`None`: never by the loop).
    pub log_interval: Option<Duration>,
}

/// Why the rig failed as a whole.
#[derive(Debug, thiserror::Error)]
pub enum CaptureRigError {
    /// A camera could not be opened at start-up.
    #[error("camera {camera} ({path}): {source}")]
    Open {
        /// Camera index.
        camera: usize,
        /// Its node.
        path: PathBuf,
        /// The error.
        source: V4l2Error,
    },
    /// The trigger failed.
    #[error("trigger: {0}")]
    Trigger(#[from] TriggerError),
    /// `poll` failed.
    #[error("poll: {0}")]
    Poll(nix::errno::Errno),
    /// No camera configured.
    #[error("no cameras")]
    NoCameras,
}

struct Camera {
    config: CameraConfig,
    device: Option<Device>,
    pix: PixFormat,
    pixel: PixelFormat,
    health: Health,
    /// (driver sequence of the first frame, trigger number it answers).
    seq_base: Option<(u32, u64)>,
}

/// Opens and configures one camera and starts it streaming.
pub fn open_camera(config: &CameraConfig) -> Result<(Device, PixFormat, PixelFormat), V4l2Error> {
    let mut dev = Device::open(&config.path)?;
    if let Some(setup) = &config.setup {
        setup(&mut dev)?;
    }
    for (name, value) in &config.controls {
        dev.set_control_by_name(name, *value)?;
    }
    let pixel = match config.format {
        Some(p) => p,
        None => {
            let offered = dev.formats()?;
            [PixelFormat::Grey, PixelFormat::Y16, PixelFormat::Yuyv]
                .into_iter()
                .find(|p| offered.iter().any(|f| f.fourcc == p.fourcc()))
                .ok_or(V4l2Error::UnsupportedFormat(
                    offered.first().map(|f| f.fourcc).unwrap_or(0),
                ))?
        }
    };
    let (w, h) = if config.width == 0 || config.height == 0 {
        let cur = dev.format()?;
        (cur.width, cur.height)
    } else {
        (config.width, config.height)
    };
    let pix = dev.set_format(w, h, pixel.fourcc())?;
    if let Some((num, den)) = config.fps {
        dev.set_frame_rate(num, den)?;
    }
    dev.request_buffers(config.buffers.max(2))?;
    dev.stream_on()?;
    Ok((dev, pix, pixel))
}

fn failure_of(e: &V4l2Error) -> Failure {
    match e {
        V4l2Error::Disconnected | V4l2Error::PollError(_) => Failure::Disconnected,
        V4l2Error::Timeout(_) => Failure::Timeout,
        other => Failure::Error(other.to_string()),
    }
}

struct Targets<'a>(&'a mut [Camera]);

impl ControlTarget for Targets<'_> {
    fn cameras(&self) -> usize {
        self.0.len()
    }
    fn find_control(&mut self, camera: usize, name: &str) -> Result<ControlInfo, V4l2Error> {
        match self.0.get(camera).and_then(|c| c.device.as_ref()) {
            Some(d) => d.find_control(name),
            None => Err(V4l2Error::Disconnected),
        }
    }
    fn write_control(
        &mut self,
        camera: usize,
        control: &ControlInfo,
        value: i64,
    ) -> Result<(), V4l2Error> {
        match self.0.get(camera).and_then(|c| c.device.as_ref()) {
            Some(d) => d.set_control(control, value),
            None => Err(V4l2Error::Disconnected),
        }
    }
}

/// The running rig; see the module documentation.
pub struct CaptureRig<T: Trigger> {
    cameras: Vec<Camera>,
    trigger: T,
    sync: FrameSync<Frame>,
    key: FrameKey,
    frame_timeout: Duration,
    next_fire: Instant,
    log_interval: Option<Duration>,
    last_log: Instant,
    unkeyed: u64,
    trigger_overruns: u64,
    drop_filter: Option<DropFilter>,
}

impl<T: Trigger> CaptureRig<T> {
    /// Opens every camera (any failure is an error here), starts them
    /// streaming, and arms the trigger.
    pub fn open(config: CaptureConfig, trigger: T) -> Result<Self, CaptureRigError> {
        if config.cameras.is_empty() {
            return Err(CaptureRigError::NoCameras);
        }
        let now = Instant::now();
        let mut cameras = Vec::with_capacity(config.cameras.len());
        for (i, cfg) in config.cameras.into_iter().enumerate() {
            let (dev, pix, pixel) = open_camera(&cfg).map_err(|source| CaptureRigError::Open {
                camera: i,
                path: cfg.path.clone(),
                source,
            })?;
            board_debug!(
                "camera {}: {} x {} stride {}, {} buffers",
                i,
                pix.width,
                pix.height,
                pix.bytesperline,
                dev.buffer_count()
            );
            cameras.push(Camera {
                config: cfg,
                device: Some(dev),
                pix,
                pixel,
                health: Health::new(i, now),
                seq_base: None,
            });
        }
        let mut sync_cfg = config.sync;
        sync_cfg.cameras = cameras.len();
        Ok(Self {
            cameras,
            trigger,
            sync: FrameSync::new(sync_cfg),
            key: config.key,
            frame_timeout: config.frame_timeout,
            next_fire: now,
            log_interval: config.log_interval,
            last_log: now,
            unkeyed: 0,
            trigger_overruns: 0,
            drop_filter: None,
        })
    }

    /// Waits up to `timeout` for the next complete frame set.
    pub fn next_set(&mut self, timeout: Duration) -> Result<Option<FrameSet>, CaptureRigError> {
        let deadline = Instant::now() + timeout;
        loop {
            if let Some(s) = self.sync.pop() {
                return Ok(Some(s));
            }
            let now = Instant::now();
            if now >= deadline {
                return Ok(None);
            }
            self.step(deadline - now)?;
        }
    }

    /// One turn of the loop: fire the trigger if due, retry failed cameras,
    /// wait up to `max_wait` for frames, take them, check for timeouts.
    pub fn step(&mut self, max_wait: Duration) -> Result<(), CaptureRigError> {
        let now = Instant::now();
        if !self.trigger.is_free_running() && now >= self.next_fire {
            let period = self.trigger.rate().period();
            match self.trigger.fire(&mut Targets(&mut self.cameras)) {
                Ok(_) => {}
                // A trigger written through the cameras fails only when no
                // camera took it: those cameras are being reopened.
                Err(TriggerError::Control { .. })
                    if self.cameras.iter().any(|c| c.device.is_none()) => {}
                Err(e) => return Err(e.into()),
            }
            self.next_fire += period;
            if self.next_fire < now {
                self.trigger_overruns += 1;
                self.next_fire = now + period;
            }
        }
        self.retry_failed(now);

        // Wait for frames (or until the next trigger / reopen is due).
        let mut wait = max_wait;
        if !self.trigger.is_free_running() {
            wait = wait.min(self.next_fire.saturating_duration_since(now));
        }
        for c in &self.cameras {
            if let Some(t) = c.health.retry_at() {
                wait = wait.min(t.saturating_duration_since(now));
            }
        }
        let (ids, revents) = {
            let mut ids = Vec::new();
            let mut fds = Vec::new();
            for (i, c) in self.cameras.iter().enumerate() {
                if let Some(d) = &c.device {
                    ids.push(i);
                    fds.push(PollFd::new(d.fd(), PollFlags::POLLIN));
                }
            }
            if fds.is_empty() {
                std::thread::sleep(wait);
                (ids, Vec::new())
            } else {
                let t = PollTimeout::try_from(wait).unwrap_or(PollTimeout::MAX);
                match nix::poll::poll(&mut fds, t) {
                    Ok(_) | Err(nix::errno::Errno::EINTR) => {}
                    Err(e) => return Err(CaptureRigError::Poll(e)),
                }
                let rev = fds
                    .iter()
                    .map(|f| f.revents().unwrap_or(PollFlags::empty()))
                    .collect();
                (ids, rev)
            }
        };
        let now = Instant::now();
        for (&cam, ev) in ids.iter().zip(revents) {
            if ev.intersects(
                PollFlags::POLLIN | PollFlags::POLLERR | PollFlags::POLLHUP | PollFlags::POLLNVAL,
            ) {
                self.drain(cam, ev, now);
            }
        }
        let timeout = self.frame_timeout;
        for cam in 0..self.cameras.len() {
            if self.cameras[cam].device.is_some()
                && self.cameras[cam].health.timed_out(timeout, now)
            {
                self.fail(cam, &V4l2Error::Timeout(timeout), now);
            }
        }
        if let Some(iv) = self.log_interval {
            if now.duration_since(self.last_log) >= iv {
                self.last_log = now;
                self.log_stats();
            }
        }
        Ok(())
    }

    fn retry_failed(&mut self, now: Instant) {
        for cam in 0..self.cameras.len() {
            let c = &mut self.cameras[cam];
            if c.device.is_some() || !c.health.should_retry(now) {
                continue;
            }
            match open_camera(&c.config) {
                Ok((dev, pix, pixel)) => {
                    c.device = Some(dev);
                    c.pix = pix;
                    c.pixel = pixel;
                    c.seq_base = None;
                    c.health.on_reopened(Instant::now());
                    self.sync.forget_camera(cam);
                }
                Err(e) => {
                    board_debug!("camera {}: reopen failed: {}", cam, e.to_string().as_str());
                    c.health.on_reopen_failed(now);
                }
            }
        }
    }

    fn fail(&mut self, cam: usize, e: &V4l2Error, now: Instant) {
        let c = &mut self.cameras[cam];
        c.health.on_failure(failure_of(e), now);
        // Closing drops the driver's queue; leased frames stay readable.
        c.device = None;
    }

    fn drain(&mut self, cam: usize, ev: PollFlags, now: Instant) {
        let mut got = 0usize;
        loop {
            let Some(dev) = self.cameras[cam].device.as_mut() else {
                return;
            };
            let d = match dev.dequeue() {
                Ok(Some(d)) => d,
                Ok(None) => break,
                Err(e) => return self.fail(cam, &e, now),
            };
            got += 1;
            if let Some(drop) = self.drop_filter.as_mut() {
                if drop(cam, &d) {
                    if let Err(e) = dev.queue(d.index, 0) {
                        return self.fail(cam, &e, now);
                    }
                    continue;
                }
            }
            if let Err(e) = self.take(cam, &d, now) {
                return self.fail(cam, &e, now);
            }
        }
        if got == 0 && ev.intersects(PollFlags::POLLERR | PollFlags::POLLHUP | PollFlags::POLLNVAL)
        {
            return self.fail(cam, &V4l2Error::PollError(ev.bits()), now);
        }
        if let Some(dev) = self.cameras[cam].device.as_mut() {
            if let Err(e) = dev.recycle() {
                self.fail(cam, &e, now);
            }
        }
    }

    fn take(
        &mut self,
        cam: usize,
        d: &crate::v4l2::Dequeued,
        now: Instant,
    ) -> Result<(), V4l2Error> {
        let fired = self.trigger.fired();
        let c = &mut self.cameras[cam];
        let Some(dev) = c.device.as_mut() else {
            return Ok(());
        };
        if d.is_error() {
            c.health.on_corrupt();
            return dev.queue(d.index, 0);
        }
        c.health.on_frame(d.sequence, d.timestamp_ns, now);
        let (w, h) = (c.pix.width as usize, c.pix.height as usize);
        let stride = c.pix.bytesperline as usize;
        let mut meta = FrameMeta {
            camera: cam,
            sequence: d.sequence,
            timestamp_ns: d.timestamp_ns,
            trigger: None,
        };
        if let FrameKey::Sequence = self.key {
            let (seq0, base) = *c.seq_base.get_or_insert_with(|| {
                let base = if c.health.counters().reopens == 0 {
                    0
                } else {
                    fired.saturating_sub(1)
                };
                (d.sequence, base)
            });
            meta.trigger = Some(base + u64::from(d.sequence.wrapping_sub(seq0)));
        }
        let frame = if c.pixel.is_zero_copy() {
            let lease = dev.lease(d)?;
            Frame::mapped(meta, lease, w, h, stride).map_err(|_| V4l2Error::BadBuffer(d.index))?
        } else {
            let mut grey = vec![0u8; w * h];
            let src = dev.buffer(d.index)?;
            let r = format::to_grey(
                c.pixel,
                &src[..d.bytes_used.min(src.len())],
                w,
                h,
                stride,
                &mut grey,
            );
            dev.queue(d.index, 0)?;
            if r.is_err() {
                c.health.on_corrupt();
                return Ok(());
            }
            Frame::owned(meta, grey, w, h).map_err(|_| V4l2Error::BadBuffer(d.index))?
        };
        let mut frame = frame;
        if let FrameKey::Custom(f) = &mut self.key {
            match f(&frame) {
                Some(k) => frame.set_trigger(Some(k)),
                None => {
                    self.unkeyed += 1;
                    return Ok(());
                }
            }
        }
        if self.sync.push(frame).is_err() {
            board_warn!("camera {}: frame refused by the sync", cam);
        }
        Ok(())
    }

    /// The cameras' health, in rig order.
    pub fn health(&self) -> Vec<&Health> {
        self.cameras.iter().map(|c| &c.health).collect()
    }

    /// The sync's counters.
    pub fn sync_stats(&self) -> &SyncStats {
        self.sync.stats()
    }

    /// Frames discarded because the key function found no trigger number.
    pub fn unkeyed_frames(&self) -> u64 {
        self.unkeyed
    }

    /// Times the loop fell a whole period behind the trigger schedule.
    pub fn trigger_overruns(&self) -> u64 {
        self.trigger_overruns
    }

    /// The trigger.
    pub fn trigger(&self) -> &T {
        &self.trigger
    }

    /// Camera `camera`'s device while it is open (for fault injection in
    /// tests, or device-specific controls).
    pub fn device_mut(&mut self, camera: usize) -> Option<&mut Device> {
        self.cameras.get_mut(camera).and_then(|c| c.device.as_mut())
    }

    /// Installs (or, with `None`, removes) a fault-injection filter that
    /// discards dequeued buffers before the rig sees them; see
    /// [`DropFilter`]. The frames it discards must show up as drops in
    /// [`CaptureRig::health`] and as missed trigger numbers in
    /// [`CaptureRig::sync_stats`], like frames the driver lost.
    pub fn inject_drops(&mut self, filter: Option<DropFilter>) {
        self.drop_filter = filter;
    }

    /// The negotiated format of camera `camera`.
    pub fn format(&self, camera: usize) -> Option<PixFormat> {
        self.cameras.get(camera).map(|c| c.pix)
    }

    /// Number of cameras.
    pub fn cameras(&self) -> usize {
        self.cameras.len()
    }

    /// Logs every camera's health and the sync counters.
    pub fn log_stats(&self) {
        let h: Vec<Health> = self.cameras.iter().map(|c| c.health.clone()).collect();
        health::log_rig(&h, self.sync.stats());
    }

    /// Closes every camera's device (stopping its stream).
    pub fn close(&mut self) {
        for c in &mut self.cameras {
            c.device = None;
        }
    }
}
