//! A capture session: synchronized frame sets from the rig's V4L2 cameras,
//! written as a dataset in the OmniMVS layout (`config.yaml`,
//! `cam1..cam4/NNNNN.png`, `mask1..mask4.png`) plus `capture.csv` (one line
//! per set: key, skew and every camera's driver timestamp and sequence) and
//! `capture.json` (the board layer's counters at the end).
//!
//! [`CaptureSession::open`] checks the parameters before touching a
//! device, opens the cameras and the trigger and prepares the dataset;
//! [`CaptureSession::run`] captures; [`CaptureSession::health`] tells how
//! every camera is; [`CaptureSession::close`] stops the cameras, waits for
//! the writer and writes `capture.json`. The board layer reopens cameras
//! that fail and counts drops and skew.

use super::trigger::TriggerSpec;
use crate::calib::{load_rig, RigConfig};
use crate::dataset::DatasetWriter;
use crate::progress::Progress;
use anyhow::{bail, Context};
use omnislam_board::v4l2::PixelFormat;
use omnislam_board::{
    CameraConfig, CaptureConfig, CaptureRig, FrameKey, SyncConfig, Trigger, TriggerRate,
};
use omnislam_core::camera::CameraModel;
use omnislam_core::math::Vector2;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::mpsc::{SyncSender, TrySendError};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// What a capture session captures, and how.
#[derive(Clone, Debug, PartialEq)]
pub struct CaptureParams {
    /// Camera nodes in rig order (cam1 first).
    pub devices: Vec<PathBuf>,
    /// Rig file written into the dataset; default `None`: the built-in rig.
    pub rig_file: Option<PathBuf>,
    /// Dataset folder to create.
    pub out: PathBuf,
    /// Number of frame sets to write (at least 1).
    pub frames: usize,
    /// Trigger; default [`TriggerSpec::Free`].
    pub trigger: TriggerSpec,
    /// Trigger rate, Hz (at most 20; free running: the cameras' nominal
    /// rate); default 20.
    pub rate: f32,
    /// Ask every camera for `rate` frames per second (VIDIOC_S_PARM);
    /// default off.
    pub set_rate: bool,
    /// GPIO pulse width, microseconds; default 1000.
    pub pulse_us: u32,
    /// Pixel format; default `None`: the first of GREY, Y16, YUYV offered.
    pub format: Option<PixelFormat>,
    /// Keep whatever image size a camera gives instead of failing when it
    /// differs from the rig file's; default off.
    pub any_size: bool,
    /// A camera silent for this long is reopened; default 1 s.
    pub frame_timeout: Duration,
    /// Give up when no complete set arrives for this long (seconds, in
    /// `(0, 86400]`); default 10.
    pub stall_s: f64,
    /// Write into a non-empty `out` folder; default off.
    pub force: bool,
}

impl CaptureParams {
    /// `frames` sets from `devices` into `out`, every other parameter at
    /// its default.
    pub fn new(devices: Vec<PathBuf>, out: PathBuf, frames: usize) -> Self {
        Self {
            devices,
            rig_file: None,
            out,
            frames,
            trigger: TriggerSpec::Free,
            rate: 20.0,
            set_rate: false,
            pulse_us: 1000,
            format: None,
            any_size: false,
            frame_timeout: Duration::from_secs(1),
            stall_s: 10.0,
            force: false,
        }
    }
}

/// What a session wrote.
#[derive(Clone, Debug, PartialEq)]
pub struct CaptureReport {
    /// The dataset folder.
    pub out: PathBuf,
    /// Frame sets written.
    pub written: usize,
    /// Sets skipped while the writer was busy.
    pub skipped: u64,
    /// The board layer's counters (the contents of `capture.json`).
    pub summary: serde_json::Value,
    /// Every camera's health at the end ([`CaptureSession::health`]).
    pub health: String,
}

/// Sets waiting for the writer thread before new ones are skipped.
const WRITE_QUEUE: usize = 16;

/// One frame set copied out of the driver's buffers for the writer.
struct OwnedSet {
    /// Dataset frame number (1-based, contiguous).
    number: u64,
    /// Its `capture.csv` line.
    line: String,
    /// Packed grey image, width, height per camera.
    images: Vec<(Vec<u8>, usize, usize)>,
}

/// An open capture session; see the module documentation.
pub struct CaptureSession {
    /// The cameras and the trigger.
    rig: CaptureRig<Box<dyn Trigger>>,
    /// The trigger, in words.
    trigger: String,
    /// The dataset folder.
    out: PathBuf,
    /// Sets to write.
    frames: usize,
    /// No complete set for this long ends the run.
    stall: Duration,
    /// Sets written so far.
    written: usize,
    /// Sets skipped while the writer was busy.
    skipped: u64,
    /// Whether [`run`](Self::run) stopped on an error.
    failed: bool,
    /// The writer thread's queue (dropped to stop it).
    tx: Option<SyncSender<OwnedSet>>,
    /// The writer thread.
    writer: Option<JoinHandle<anyhow::Result<()>>>,
}

impl CaptureSession {
    /// Checks `params` against the rig before touching any device, opens
    /// the trigger and the cameras (checking their image sizes against the
    /// rig's), and creates the dataset with its config, masks and
    /// `capture.csv`, with the writer thread that encodes the PNGs.
    pub fn open(params: &CaptureParams) -> anyhow::Result<Self> {
        let rig_config = load_rig(params.rig_file.as_deref())?;
        check_params(params, &rig_config)?;
        let rate = TriggerRate::new(params.rate).map_err(|e| anyhow::anyhow!("--rate: {e}"))?;
        let trigger = params.trigger.open(rate, params.pulse_us)?;
        let n = params.devices.len();
        let (sync, key) = if trigger.is_free_running() {
            (SyncConfig::by_timestamp(n, rate.hz()), FrameKey::Timestamp)
        } else {
            (SyncConfig::by_trigger(n, rate.hz()), FrameKey::Sequence)
        };
        let cameras = params
            .devices
            .iter()
            .zip(&rig_config.cameras)
            .map(|(path, cam)| {
                let size = cam.model.image_size();
                CameraConfig {
                    width: size.width,
                    height: size.height,
                    format: params.format,
                    fps: params.set_rate.then(|| rate_fraction(params.rate)),
                    buffers: 6,
                    ..CameraConfig::new(path)
                }
            })
            .collect();
        let config = CaptureConfig {
            cameras,
            sync,
            frame_timeout: params.frame_timeout.max(Duration::from_millis(1)),
            key,
            log_interval: Some(Duration::from_secs(5)),
        };
        let describe = trigger.describe();
        let rig = CaptureRig::open(config, trigger).context("opening the cameras")?;
        let mut sizes = Vec::with_capacity(n);
        for (k, cam) in rig_config.cameras.iter().enumerate() {
            let pix = rig.format(k).context("camera format")?;
            let want = cam.model.image_size();
            if (pix.width, pix.height) != (want.width, want.height) && !params.any_size {
                bail!(
                    "{}: the camera gives {}×{} but {} calibrates cam{} at {}×{} \
                     (pass --any-size to capture anyway)",
                    params.devices[k].display(),
                    pix.width,
                    pix.height,
                    rig_config.name(),
                    cam.cam_id,
                    want.width,
                    want.height
                );
            }
            sizes.push((pix.width as usize, pix.height as usize));
        }
        log::info!(
            "capturing {} sets from {} cameras ({describe}, {} Hz) into {}",
            params.frames,
            n,
            rate.hz(),
            params.out.display()
        );

        let writer = DatasetWriter::create(&params.out, &rig_config, params.frames)?;
        write_masks(&writer, &rig_config, &sizes)?;
        // PNG encoding runs on a writer thread so that the capture loop keeps
        // dequeuing (a stalled loop would make the driver drop frames and the
        // health check time cameras out); when the writer falls behind, whole
        // sets are skipped and counted.
        let csv_path = params.out.join("capture.csv");
        let csv =
            std::fs::File::create(&csv_path).with_context(|| csv_path.display().to_string())?;
        let (tx, rx) = std::sync::mpsc::sync_channel::<OwnedSet>(WRITE_QUEUE);
        let writer = std::thread::spawn(move || write_sets(&writer, csv, n, rx));
        Ok(Self {
            rig,
            trigger: describe,
            out: params.out.clone(),
            frames: params.frames,
            stall: Duration::from_secs_f64(params.stall_s.max(0.1)),
            written: 0,
            skipped: 0,
            failed: false,
            tx: Some(tx),
            writer: Some(writer),
        })
    }

    /// Captures until every set is written; an error when no complete set
    /// arrives for the stall time, when the rig fails, or when the writer
    /// stopped. Reports each set written, and every tenth the sync
    /// counters as a note.
    pub fn run(&mut self, progress: &dyn Progress) -> anyhow::Result<()> {
        progress.start(self.frames);
        let result = self.capture(progress);
        self.failed = result.is_err();
        if !self.failed {
            progress.finish();
        }
        result
    }

    /// The capture loop of [`run`](Self::run).
    fn capture(&mut self, progress: &dyn Progress) -> anyhow::Result<()> {
        let mut last_set = Instant::now();
        let n = self.rig.health().len();
        while self.written < self.frames {
            let set = match self.rig.next_set(Duration::from_millis(200)) {
                Ok(Some(set)) => set,
                Ok(None) => {
                    if last_set.elapsed() > self.stall {
                        self.rig.log_stats();
                        bail!(
                            "no complete frame set for {:.1} s after {} sets (cameras: {})",
                            self.stall.as_secs_f64(),
                            self.written,
                            self.health()
                        );
                    }
                    continue;
                }
                Err(e) => return Err(e.into()),
            };
            last_set = Instant::now();
            let number = self.written as u64 + 1;
            let mut line = format!(
                "{number},{},{},{}",
                set.key(),
                set.skew_ns(),
                u8::from(set.skew_ok())
            );
            let mut images = Vec::with_capacity(n);
            for f in set.frames() {
                let v = f.view();
                let mut packed = Vec::with_capacity(v.width() * v.height());
                for r in 0..v.height() {
                    packed.extend_from_slice(v.row(r).context("frame row")?);
                }
                images.push((packed, v.width(), v.height()));
                line.push_str(&format!(",{},{}", f.meta().timestamp_ns, f.meta().sequence));
            }
            line.push('\n');
            drop(set); // hand the mmap buffers back to the driver
            let Some(tx) = &self.tx else { break };
            match tx.try_send(OwnedSet {
                number,
                line,
                images,
            }) {
                Ok(()) => self.written += 1,
                Err(TrySendError::Full(_)) => self.skipped += 1,
                // The writer stopped: its error comes out of `close`.
                Err(TrySendError::Disconnected(_)) => break,
            }
            let note = if self.written % 10 == 0 {
                let s = self.rig.sync_stats();
                format!(
                    "(incomplete {}, skipped {}, max skew {:.1} ms)",
                    s.sets_incomplete,
                    self.skipped,
                    s.max_skew_ns as f64 * 1e-6
                )
            } else {
                String::new()
            };
            progress.advance(self.written, &note);
        }
        Ok(())
    }

    /// Every camera's frames, drops and reopens in one line
    /// (`cam1 120 frames 0 drops 0 reopens; …`, `(down)` after a camera
    /// that is not streaming).
    pub fn health(&self) -> String {
        self.rig
            .health()
            .iter()
            .enumerate()
            .map(|(k, h)| {
                let c = h.counters();
                format!(
                    "cam{} {} frames {} drops {} reopens{}",
                    k + 1,
                    c.frames,
                    c.drops,
                    c.reopens,
                    if h.is_streaming() { "" } else { " (down)" }
                )
            })
            .collect::<Vec<_>>()
            .join("; ")
    }

    /// Stops the cameras and waits for the writer; after a complete
    /// [`run`](Self::run), writes `capture.json` and returns what was
    /// written. An error when the writer failed (or after a failed run:
    /// its error is the run's).
    pub fn close(mut self) -> anyhow::Result<CaptureReport> {
        self.rig.log_stats();
        let summary = summary_json(&self.rig, &self.trigger, self.written, self.skipped);
        self.rig.close();
        drop(self.tx.take());
        let written_ok = match self.writer.take() {
            Some(writer) => writer
                .join()
                .map_err(|_| anyhow::anyhow!("the dataset writer panicked"))?,
            None => Ok(()),
        };
        if self.failed {
            bail!("the capture failed");
        }
        written_ok?;
        let json_path = self.out.join("capture.json");
        std::fs::write(&json_path, serde_json::to_string_pretty(&summary)? + "\n")
            .with_context(|| json_path.display().to_string())?;
        Ok(CaptureReport {
            out: self.out.clone(),
            written: self.written,
            skipped: self.skipped,
            summary,
            health: self.health(),
        })
    }
}

/// The writer thread: the PNGs of every set it receives, and `capture.csv`.
fn write_sets(
    writer: &DatasetWriter,
    csv: std::fs::File,
    cameras: usize,
    rx: std::sync::mpsc::Receiver<OwnedSet>,
) -> anyhow::Result<()> {
    let mut csv = std::io::BufWriter::new(csv);
    write!(csv, "number,key,skew_ns,skew_ok")?;
    for k in 1..=cameras {
        write!(csv, ",cam{k}_timestamp_ns,cam{k}_sequence")?;
    }
    writeln!(csv)?;
    for set in rx {
        for (k, (data, w, h)) in set.images.iter().enumerate() {
            writer.write_image(k, set.number, data, *w, *h)?;
        }
        csv.write_all(set.line.as_bytes())?;
    }
    csv.flush()?;
    Ok(())
}

/// Checks the parameters against the rig before touching any device.
fn check_params(params: &CaptureParams, rig: &RigConfig) -> anyhow::Result<()> {
    if params.devices.len() != rig.cameras.len() {
        bail!(
            "--devices names {} camera(s) but {} has {}",
            params.devices.len(),
            rig.name(),
            rig.cameras.len()
        );
    }
    if params.frames == 0 {
        bail!("--frames must be at least 1");
    }
    let stall = params.stall_s;
    if !(stall.is_finite() && stall > 0.0 && stall <= 86_400.0) {
        bail!("--stall-s must be a number of seconds in (0, 86400], got {stall}");
    }
    for (i, d) in params.devices.iter().enumerate() {
        if params.devices[..i].contains(d) {
            bail!("--devices names {} twice", d.display());
        }
        if !d.exists() {
            bail!("{}: no such device", d.display());
        }
    }
    check_out(&params.out, params.force)
}

/// Checks the dataset folder: absent, empty, or written into with `force`.
fn check_out(out: &Path, force: bool) -> anyhow::Result<()> {
    if out.is_file() {
        bail!("--out {}: is a file", out.display());
    }
    if !force && out.is_dir() && std::fs::read_dir(out)?.next().is_some() {
        bail!(
            "--out {}: folder is not empty (pass --force to write into it)",
            out.display()
        );
    }
    Ok(())
}

/// `hz` as a frame-rate fraction for S_PARM.
fn rate_fraction(hz: f32) -> (u32, u32) {
    ((hz as f64 * 1000.0).round().max(1.0) as u32, 1000)
}

/// Writes every camera's invalid mask: pixels the model cannot unproject or
/// that look beyond its field of view; all valid when the captured size is
/// not the calibrated one.
fn write_masks(
    writer: &DatasetWriter,
    rig: &RigConfig,
    sizes: &[(usize, usize)],
) -> anyhow::Result<()> {
    for (k, (cam, &(w, h))) in rig.cameras.iter().zip(sizes).enumerate() {
        let size = cam.model.image_size();
        let mut mask = vec![0u8; w * h];
        if (size.width as usize, size.height as usize) == (w, h) {
            for (i, m) in mask.iter_mut().enumerate() {
                let px = Vector2::new((i % w) as f64, (i / w) as f64);
                let ok = cam
                    .model
                    .unproject(&px)
                    .is_some_and(|ray| cam.model.in_fov(&ray));
                if !ok {
                    *m = 255;
                }
            }
        }
        writer.write_mask(k, &mask, w, h)?;
    }
    Ok(())
}

/// The board layer's counters at the end of a session (`capture.json`).
fn summary_json<T: Trigger>(
    rig: &CaptureRig<T>,
    trigger: &str,
    written: usize,
    skipped: u64,
) -> serde_json::Value {
    let s = rig.sync_stats();
    let cameras: Vec<_> = rig
        .health()
        .iter()
        .map(|h| {
            let c = h.counters();
            serde_json::json!({
                "frames": c.frames,
                "driver_drops": c.drops,
                "repeats": c.repeats,
                "corrupt": c.corrupt,
                "non_monotonic": c.non_monotonic,
                "timeouts": c.timeouts,
                "failures": c.failures,
                "reopens": c.reopens,
                "reopen_failures": c.reopen_failures,
                "fps": c.fps,
                "streaming": h.is_streaming(),
            })
        })
        .collect();
    serde_json::json!({
        "trigger": trigger,
        "triggers_fired": rig.trigger().fired(),
        "trigger_overruns": rig.trigger_overruns(),
        "sets_written": written,
        "sets_skipped_writer_busy": skipped,
        "sync": {
            "frames_in": s.frames_in,
            "sets_complete": s.sets_complete,
            "sets_incomplete": s.sets_incomplete,
            "overflow_dropped": s.overflow_dropped,
            "duplicates": s.duplicates,
            "late": s.late,
            "non_monotonic": s.non_monotonic,
            "rejected": s.rejected,
            "missed": s.missed,
            "skew_exceeded": s.skew_exceeded,
            "max_skew_ns": s.max_skew_ns,
        },
        "cameras": cameras,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rate_fractions() {
        assert_eq!(rate_fraction(20.0), (20_000, 1000));
        assert_eq!(rate_fraction(12.5), (12_500, 1000));
    }
}
