//! `omnislam capture`: synchronized frame sets from the rig's V4L2 cameras,
//! written as a dataset in the OmniMVS layout: a
//! [`crate::capture::CaptureSession`] (which says what is written) with its
//! options parsed.
//!
//! The board layer ([`omnislam_board`]) opens the cameras, fires the trigger
//! (`free`: cameras run at their own rate, sets matched by timestamp;
//! `gpio:CHIP:LINE`: a pulse on a GPIO line wired to every camera;
//! `ctrl:NAME`: a V4L2 button control written on every camera; with a
//! trigger, sets are matched by the driver's sequence numbers), reopens
//! cameras that fail, and counts drops and skew.

use super::progress::Bar;
use crate::capture::{CaptureParams, CaptureSession, TriggerSpec};
use clap::Args;
use omnislam_board::v4l2::PixelFormat;
use std::path::PathBuf;
use std::str::FromStr;
use std::time::Duration;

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

impl CaptureArgs {
    /// The session's parameters these options describe.
    pub fn params(&self) -> CaptureParams {
        CaptureParams {
            devices: self.devices.clone(),
            rig_file: self.config.clone(),
            out: self.out.clone(),
            frames: self.frames,
            trigger: self.trigger.clone(),
            rate: self.rate,
            set_rate: self.set_rate,
            pulse_us: self.pulse_us,
            format: match self.format {
                FormatArg::Auto => None,
                FormatArg::Fixed(p) => Some(p),
            },
            any_size: self.any_size,
            frame_timeout: Duration::from_millis(self.timeout_ms),
            stall_s: self.stall_s,
            force: self.force,
        }
    }
}

/// The bar of a capture session.
const CAPTURE_SETS: &str = "capture [{bar:40}] {pos}/{len} sets {msg}";

/// Runs `omnislam capture`.
pub fn run(args: &CaptureArgs) -> anyhow::Result<()> {
    let mut session = CaptureSession::open(&args.params())?;
    let ran = session.run(&Bar::new(CAPTURE_SETS));
    let closed = session.close();
    ran?;
    let report = closed?;
    let s = &report.summary["sync"];
    println!(
        "wrote {} frame sets to {} (incomplete sets {}, sets dropped by the sync queue {}, \
         skipped while the writer was busy {}, skew over tolerance {}, max skew {:.2} ms; \
         cameras: {})",
        report.written,
        report.out.display(),
        s["sets_incomplete"],
        s["overflow_dropped"],
        report.skipped,
        s["skew_exceeded"],
        s["max_skew_ns"].as_f64().unwrap_or(0.0) * 1e-6,
        report.health
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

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
}
