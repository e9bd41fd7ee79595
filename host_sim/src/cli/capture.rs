//! `omnislam capture`: synchronized frame sets from the rig's V4L2 cameras,
//! written as a dataset in the OmniMVS layout (`config.yaml`,
//! `cam1..cam4/NNNNN.png`, `mask1..mask4.png`) plus `capture.csv` (one line
//! per set: key, skew and every camera's driver timestamp and sequence) and
//! `capture.json` (the board layer's counters at the end).
//!
//! The board layer ([`omnislam_board`]) opens the cameras, fires the trigger
//! (`free`: cameras run at their own rate, sets matched by timestamp;
//! `gpio:CHIP:LINE`: a pulse on a GPIO line wired to every camera;
//! `ctrl:NAME`: a V4L2 button control written on every camera; with a
//! trigger, sets are matched by the driver's sequence numbers), reopens
//! cameras that fail, and counts drops and skew.

use crate::calib::RigConfig;
use crate::dataset::DatasetWriter;
use anyhow::{bail, Context};
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use omnislam_board::v4l2::PixelFormat;
use omnislam_board::{
    CameraConfig, CaptureRig, CdevPin, ControlTrigger, FrameKey, FreeRunning, GpioTrigger,
    StdDelay, SyncConfig, Trigger, TriggerRate,
};
use omnislam_core::camera::CameraModel;
use omnislam_core::math::Vector2;
use std::io::Write;
use std::path::PathBuf;
use std::str::FromStr;
use std::sync::mpsc::TrySendError;
use std::time::{Duration, Instant};

/// Arguments of `omnislam capture`.
#[derive(Debug, Args)]
pub struct CaptureArgs {
    /// Camera nodes in rig order (cam1 first), comma separated:
    /// `/dev/video0,/dev/video1,/dev/video2,/dev/video3`.
    #[arg(long, value_delimiter = ',', required = true)]
    devices: Vec<PathBuf>,
    /// Rig file (OmniMVS config.yaml, Kalibr camchain.yaml or an OCamCalib
    /// rig file) written into the dataset; default: the built-in rig.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Dataset folder to create.
    #[arg(long)]
    out: PathBuf,
    /// Number of frame sets to write.
    #[arg(long)]
    frames: usize,
    /// Trigger: `free`, `gpio:CHIP:LINE` (e.g. `gpio:gpiochip0:17`) or
    /// `ctrl:NAME` (a V4L2 button control, e.g. `ctrl:Button`). With a
    /// trigger, sets are matched by the driver's sequence numbers, which
    /// assumes cameras in external-trigger mode (one frame per trigger);
    /// cameras that stream on their own (e.g. vivid) need `free`.
    #[arg(long, default_value = "free")]
    trigger: TriggerSpec,
    /// Trigger rate, Hz (at most 20; with `free`, the cameras' nominal rate,
    /// also requested from them with S_PARM when `--set-rate` is given).
    #[arg(long, default_value_t = 20.0)]
    rate: f32,
    /// Ask every camera for `--rate` frames per second (VIDIOC_S_PARM).
    #[arg(long)]
    set_rate: bool,
    /// GPIO pulse width, microseconds.
    #[arg(long, default_value_t = 1000)]
    pulse_us: u32,
    /// Pixel format: `auto` (first of GREY, Y16, YUYV offered), `grey`,
    /// `y16` or `yuyv`.
    #[arg(long, default_value = "auto")]
    format: FormatArg,
    /// Keep whatever image size a camera gives instead of failing when it
    /// differs from the rig file's (the dataset's masks then mark every
    /// pixel valid and the calibration does not fit the images).
    #[arg(long)]
    any_size: bool,
    /// A camera silent for this long (milliseconds) is reopened.
    #[arg(long, default_value_t = 1000)]
    timeout_ms: u64,
    /// Give up when no complete set arrives for this long (seconds).
    #[arg(long, default_value_t = 10.0)]
    stall_s: f64,
    /// Overwrite a non-empty `--out` folder.
    #[arg(long)]
    force: bool,
}

/// The `--trigger` value.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum TriggerSpec {
    /// No trigger: cameras stream at their own rate.
    Free,
    /// A pulse on line `line` of GPIO chip `chip` (`gpiochip0`, `0`, or a path).
    Gpio {
        /// The chip.
        chip: String,
        /// Line offset on the chip.
        line: u32,
    },
    /// A V4L2 button control, written on every camera.
    Ctrl(String),
}

impl FromStr for TriggerSpec {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let bad = || format!("trigger {s:?}: expected free, gpio:CHIP:LINE or ctrl:NAME");
        if s == "free" {
            return Ok(Self::Free);
        }
        if let Some(name) = s.strip_prefix("ctrl:") {
            if name.trim().is_empty() {
                return Err(bad());
            }
            return Ok(Self::Ctrl(name.to_owned()));
        }
        if let Some(rest) = s.strip_prefix("gpio:") {
            let (chip, line) = rest.rsplit_once(':').ok_or_else(bad)?;
            let line = line
                .parse::<u32>()
                .map_err(|_| format!("trigger {s:?}: line {line:?} is not a number"))?;
            if chip.is_empty() {
                return Err(bad());
            }
            return Ok(Self::Gpio {
                chip: chip.to_owned(),
                line,
            });
        }
        Err(bad())
    }
}

/// The `--format` value.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FormatArg {
    /// The first of GREY, Y16, YUYV the camera offers.
    Auto,
    /// A fixed format.
    Fixed(PixelFormat),
}

impl FromStr for FormatArg {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s.to_ascii_lowercase().as_str() {
            "auto" => Ok(Self::Auto),
            "grey" | "gray" => Ok(Self::Fixed(PixelFormat::Grey)),
            "y16" => Ok(Self::Fixed(PixelFormat::Y16)),
            "yuyv" => Ok(Self::Fixed(PixelFormat::Yuyv)),
            _ => Err(format!("format {s:?}: expected auto, grey, y16 or yuyv")),
        }
    }
}

/// Runs `omnislam capture`.
pub fn run(args: &CaptureArgs) -> anyhow::Result<()> {
    let rig_config = crate::calib::load_rig(args.config.as_deref())?;
    check_args(args, &rig_config)?;
    let rate = TriggerRate::new(args.rate).map_err(|e| anyhow::anyhow!("--rate: {e}"))?;
    let trigger: Box<dyn Trigger> = match &args.trigger {
        TriggerSpec::Free => Box::new(FreeRunning::new(rate)),
        TriggerSpec::Ctrl(name) => Box::new(ControlTrigger::new(name, rate)),
        TriggerSpec::Gpio { chip, line } => {
            let pin = CdevPin::open(chip, *line, false, "omnislam capture")?;
            Box::new(GpioTrigger::new(
                pin,
                StdDelay,
                rate,
                args.pulse_us.saturating_mul(1000),
                true,
            )?)
        }
    };
    let n = args.devices.len();
    let (sync, key) = if trigger.is_free_running() {
        (SyncConfig::by_timestamp(n, rate.hz()), FrameKey::Timestamp)
    } else {
        (SyncConfig::by_trigger(n, rate.hz()), FrameKey::Sequence)
    };
    let cameras = args
        .devices
        .iter()
        .zip(&rig_config.cameras)
        .map(|(path, cam)| {
            let size = cam.model.image_size();
            CameraConfig {
                width: size.width,
                height: size.height,
                format: match args.format {
                    FormatArg::Auto => None,
                    FormatArg::Fixed(p) => Some(p),
                },
                fps: args.set_rate.then(|| rate_fraction(args.rate)),
                buffers: 6,
                ..CameraConfig::new(path)
            }
        })
        .collect();
    let config = omnislam_board::CaptureConfig {
        cameras,
        sync,
        frame_timeout: Duration::from_millis(args.timeout_ms.max(1)),
        key,
        log_interval: Some(Duration::from_secs(5)),
    };
    let describe = trigger.describe();
    let mut rig = CaptureRig::open(config, trigger).context("opening the cameras")?;
    let mut sizes = Vec::with_capacity(n);
    for (k, cam) in rig_config.cameras.iter().enumerate() {
        let pix = rig.format(k).context("camera format")?;
        let want = cam.model.image_size();
        if (pix.width, pix.height) != (want.width, want.height) && !args.any_size {
            bail!(
                "{}: the camera gives {}×{} but {} calibrates cam{} at {}×{} \
                 (pass --any-size to capture anyway)",
                args.devices[k].display(),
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
        args.frames,
        n,
        rate.hz(),
        args.out.display()
    );

    let writer = DatasetWriter::create(&args.out, &rig_config, args.frames)?;
    write_masks(&writer, &rig_config, &sizes)?;
    // PNG encoding runs on a writer thread so that the capture loop keeps
    // dequeuing (a stalled loop would make the driver drop frames and the
    // health check time cameras out); when the writer falls behind, whole
    // sets are skipped and counted.
    let csv_path = args.out.join("capture.csv");
    let csv = std::fs::File::create(&csv_path).with_context(|| csv_path.display().to_string())?;
    let (tx, rx) = std::sync::mpsc::sync_channel::<OwnedSet>(WRITE_QUEUE);
    let writer_thread = std::thread::spawn(move || write_sets(&writer, csv, n, rx));

    let bar = ProgressBar::new(args.frames as u64);
    bar.set_style(
        ProgressStyle::with_template("{prefix} [{bar:40}] {pos}/{len} sets {msg}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    bar.set_prefix("capture");
    let stall = Duration::from_secs_f64(args.stall_s.max(0.1));
    let mut last_set = Instant::now();
    let mut written = 0usize;
    let mut skipped = 0u64;
    let mut failure = None;
    while written < args.frames {
        let set = match rig.next_set(Duration::from_millis(200)) {
            Ok(Some(set)) => set,
            Ok(None) => {
                if last_set.elapsed() > stall {
                    rig.log_stats();
                    failure = Some(anyhow::anyhow!(
                        "no complete frame set for {:.1} s after {written} sets (cameras: {})",
                        stall.as_secs_f64(),
                        health_line(&rig)
                    ));
                    break;
                }
                continue;
            }
            Err(e) => {
                failure = Some(e.into());
                break;
            }
        };
        last_set = Instant::now();
        let number = written as u64 + 1;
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
        match tx.try_send(OwnedSet {
            number,
            line,
            images,
        }) {
            Ok(()) => {
                written += 1;
                bar.inc(1);
            }
            Err(TrySendError::Full(_)) => skipped += 1,
            // The writer stopped: its error comes out of `join` below.
            Err(TrySendError::Disconnected(_)) => break,
        }
        if written % 10 == 0 {
            let s = rig.sync_stats();
            bar.set_message(format!(
                "(incomplete {}, skipped {skipped}, max skew {:.1} ms)",
                s.sets_incomplete,
                s.max_skew_ns as f64 * 1e-6
            ));
        }
    }
    rig.log_stats();
    let summary = summary_json(&rig, &describe, written, skipped);
    rig.close();
    drop(tx);
    let written_ok = writer_thread
        .join()
        .map_err(|_| anyhow::anyhow!("the dataset writer panicked"))?;
    if let Some(e) = failure {
        bar.abandon();
        return Err(e);
    }
    written_ok?;
    bar.finish();
    let json_path = args.out.join("capture.json");
    std::fs::write(&json_path, serde_json::to_string_pretty(&summary)? + "\n")
        .with_context(|| json_path.display().to_string())?;
    let s = &summary["sync"];
    println!(
        "wrote {written} frame sets to {} (incomplete sets {}, sets dropped by the sync queue {}, \
         skipped while the writer was busy {skipped}, skew over tolerance {}, max skew {:.2} ms; \
         cameras: {})",
        args.out.display(),
        s["sets_incomplete"],
        s["overflow_dropped"],
        s["skew_exceeded"],
        s["max_skew_ns"].as_f64().unwrap_or(0.0) * 1e-6,
        health_line(&rig)
    );
    Ok(())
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

/// Checks the arguments against the rig before touching any device.
fn check_args(args: &CaptureArgs, rig: &RigConfig) -> anyhow::Result<()> {
    if args.devices.len() != rig.cameras.len() {
        bail!(
            "--devices names {} camera(s) but {} has {}",
            args.devices.len(),
            rig.name(),
            rig.cameras.len()
        );
    }
    if args.frames == 0 {
        bail!("--frames must be at least 1");
    }
    if !(args.stall_s.is_finite() && args.stall_s > 0.0 && args.stall_s <= 86_400.0) {
        bail!(
            "--stall-s must be a number of seconds in (0, 86400], got {}",
            args.stall_s
        );
    }
    for (i, d) in args.devices.iter().enumerate() {
        if args.devices[..i].contains(d) {
            bail!("--devices names {} twice", d.display());
        }
        if !d.exists() {
            bail!("{}: no such device", d.display());
        }
    }
    let out = &args.out;
    if out.is_file() {
        bail!("--out {}: is a file", out.display());
    }
    if !args.force && out.is_dir() && std::fs::read_dir(out)?.next().is_some() {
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

fn health_line<T: Trigger>(rig: &CaptureRig<T>) -> String {
    rig.health()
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
    use std::path::Path;

    #[test]
    fn trigger_specs_parse() {
        assert_eq!("free".parse::<TriggerSpec>(), Ok(TriggerSpec::Free));
        assert_eq!(
            "ctrl:Button".parse::<TriggerSpec>(),
            Ok(TriggerSpec::Ctrl("Button".into()))
        );
        assert_eq!(
            "gpio:gpiochip0:17".parse::<TriggerSpec>(),
            Ok(TriggerSpec::Gpio {
                chip: "gpiochip0".into(),
                line: 17
            })
        );
        assert_eq!(
            "gpio:/dev/gpiochip1:3".parse::<TriggerSpec>(),
            Ok(TriggerSpec::Gpio {
                chip: "/dev/gpiochip1".into(),
                line: 3
            })
        );
        for bad in [
            "", "gpio", "gpio:0", "gpio::4", "gpio:0:x", "ctrl:", "pwm:1",
        ] {
            assert!(bad.parse::<TriggerSpec>().is_err(), "{bad:?} accepted");
        }
    }

    #[test]
    fn formats_parse() {
        assert_eq!("auto".parse::<FormatArg>(), Ok(FormatArg::Auto));
        assert_eq!(
            "GREY".parse::<FormatArg>(),
            Ok(FormatArg::Fixed(PixelFormat::Grey))
        );
        assert!("rgb".parse::<FormatArg>().is_err());
    }

    fn args(devices: &[&str], out: &Path, frames: usize) -> CaptureArgs {
        CaptureArgs {
            devices: devices.iter().map(PathBuf::from).collect(),
            config: None,
            out: out.to_owned(),
            frames,
            trigger: TriggerSpec::Free,
            rate: 20.0,
            set_rate: false,
            pulse_us: 1000,
            format: FormatArg::Auto,
            any_size: false,
            timeout_ms: 1000,
            stall_s: 10.0,
            force: false,
        }
    }

    #[test]
    fn bad_arguments_are_clear_errors_before_any_device_is_opened() {
        let tmp = std::env::temp_dir().join(format!("omnislam-capture-{}", std::process::id()));
        let err = |a: &CaptureArgs| run(a).unwrap_err().to_string();
        let e = err(&args(&["/dev/null", "/dev/zero"], &tmp, 5));
        assert!(e.contains("2 camera(s)") && e.contains("has 4"), "{e}");
        let e = err(&args(&["/dev/null"; 4], &tmp, 5));
        assert!(e.contains("twice"), "{e}");
        let e = err(&args(
            &["/dev/null", "/dev/zero", "/dev/full", "/dev/omnislam-none"],
            &tmp,
            5,
        ));
        assert!(e.contains("/dev/omnislam-none: no such device"), "{e}");
        let e = err(&args(
            &["/dev/null", "/dev/zero", "/dev/full", "/dev/random"],
            &tmp,
            0,
        ));
        assert!(e.contains("--frames"), "{e}");
        assert!(!tmp.exists(), "nothing written on bad arguments");
    }

    #[test]
    fn a_node_that_is_not_a_camera_fails_to_open_with_its_name() {
        let tmp = std::env::temp_dir().join(format!("omnislam-capture-nc-{}", std::process::id()));
        let a = args(
            &["/dev/null", "/dev/zero", "/dev/full", "/dev/random"],
            &tmp,
            1,
        );
        let e = format!("{:#}", run(&a).unwrap_err());
        assert!(e.contains("/dev/null"), "{e}");
        assert!(!tmp.exists(), "nothing written when a camera fails to open");
    }

    #[test]
    fn rate_fractions() {
        assert_eq!(rate_fraction(20.0), (20_000, 1000));
        assert_eq!(rate_fraction(12.5), (12_500, 1000));
    }
}
