//! A Linux GPIO line as an `embedded-hal` output pin, through the GPIO
//! character device (`/dev/gpiochipN`, the v1 line-handle ioctls of
//! `<linux/gpio.h>`, present in every kernel with `CONFIG_GPIO_CDEV_V1`),
//! and a `std` delay: what [`super::GpioTrigger`] needs on a Linux board.

#![allow(missing_docs)] // raw kernel structs and ioctls, named after the header

use embedded_hal::delay::DelayNs;
use embedded_hal::digital::{ErrorKind, ErrorType, OutputPin};
use std::ffi::c_int;
use std::fs::File;
use std::os::fd::{AsRawFd, FromRawFd, OwnedFd};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// `GPIOHANDLES_MAX`: lines one handle may hold.
pub const GPIOHANDLES_MAX: usize = 64;
/// `GPIOHANDLE_REQUEST_OUTPUT`.
pub const GPIOHANDLE_REQUEST_OUTPUT: u32 = 1 << 1;

/// `struct gpiohandle_request` (364 bytes).
#[repr(C)]
#[derive(Clone, Copy)]
pub struct GpioHandleRequest {
    pub lineoffsets: [u32; GPIOHANDLES_MAX],
    pub flags: u32,
    pub default_values: [u8; GPIOHANDLES_MAX],
    pub consumer_label: [u8; 32],
    pub lines: u32,
    pub fd: c_int,
}

/// `struct gpiohandle_data` (64 bytes).
#[repr(C)]
#[derive(Clone, Copy)]
pub struct GpioHandleData {
    pub values: [u8; GPIOHANDLES_MAX],
}

nix::ioctl_readwrite!(gpio_get_linehandle, 0xB4, 0x03, GpioHandleRequest);
nix::ioctl_readwrite!(gpiohandle_set_line_values, 0xB4, 0x09, GpioHandleData);

/// Why a GPIO line could not be claimed or driven.
#[derive(Debug, thiserror::Error)]
pub enum GpioError {
    /// The chip could not be opened.
    #[error("{path}: {source}")]
    Open {
        /// The chip's node.
        path: PathBuf,
        /// The error.
        source: std::io::Error,
    },
    /// The line could not be requested as an output (busy, out of range…).
    #[error("{path} line {line}: cannot request it as an output: {errno}")]
    Request {
        /// The chip's node.
        path: PathBuf,
        /// Line offset on the chip.
        line: u32,
        /// The kernel's answer.
        errno: nix::errno::Errno,
    },
    /// Setting the line's value failed.
    #[error("GPIO line {line}: set value: {errno}")]
    Set {
        /// Line offset on the chip.
        line: u32,
        /// The kernel's answer.
        errno: nix::errno::Errno,
    },
}

impl embedded_hal::digital::Error for GpioError {
    fn kind(&self) -> ErrorKind {
        ErrorKind::Other
    }
}

/// One GPIO line claimed as an output (released when dropped).
#[derive(Debug)]
pub struct CdevPin {
    handle: OwnedFd,
    line: u32,
}

impl CdevPin {
    /// Claims line `line` of `chip` (`/dev/gpiochip0`, or just `gpiochip0`
    /// or `0`) as an output at level `initial_high`, labelled `consumer`.
    pub fn open(
        chip: &str,
        line: u32,
        initial_high: bool,
        consumer: &str,
    ) -> Result<Self, GpioError> {
        let path = chip_path(chip);
        let file = File::options()
            .read(true)
            .write(true)
            .open(&path)
            .map_err(|source| GpioError::Open {
                path: path.clone(),
                source,
            })?;
        let mut req = GpioHandleRequest {
            lineoffsets: [0; GPIOHANDLES_MAX],
            flags: GPIOHANDLE_REQUEST_OUTPUT,
            default_values: [0; GPIOHANDLES_MAX],
            consumer_label: [0; 32],
            lines: 1,
            fd: -1,
        };
        req.lineoffsets[0] = line;
        req.default_values[0] = u8::from(initial_high);
        let label = consumer.as_bytes();
        let n = label.len().min(31);
        req.consumer_label[..n].copy_from_slice(&label[..n]);
        // SAFETY: `file` is an open descriptor and `req` a valid, writable
        // `gpiohandle_request` the kernel fills in.
        unsafe { gpio_get_linehandle(file.as_raw_fd(), &mut req) }.map_err(|errno| {
            GpioError::Request {
                path: path.clone(),
                line,
                errno,
            }
        })?;
        if req.fd < 0 {
            return Err(GpioError::Request {
                path,
                line,
                errno: nix::errno::Errno::EBADF,
            });
        }
        // SAFETY: the kernel handed us this new descriptor; we own it now.
        let handle = unsafe { OwnedFd::from_raw_fd(req.fd) };
        Ok(Self { handle, line })
    }

    /// The line's offset on its chip.
    pub fn line(&self) -> u32 {
        self.line
    }

    fn set(&mut self, high: bool) -> Result<(), GpioError> {
        let mut data = GpioHandleData {
            values: [0; GPIOHANDLES_MAX],
        };
        data.values[0] = u8::from(high);
        // SAFETY: `handle` is the line handle's descriptor and `data` a
        // valid `gpiohandle_data`.
        unsafe { gpiohandle_set_line_values(self.handle.as_raw_fd(), &mut data) }
            .map(|_| ())
            .map_err(|errno| GpioError::Set {
                line: self.line,
                errno,
            })
    }
}

/// `/dev/gpiochipN` for `N`, `gpiochipN` or a full path.
pub fn chip_path(chip: &str) -> PathBuf {
    if chip.contains('/') {
        PathBuf::from(chip)
    } else if chip.bytes().all(|b| b.is_ascii_digit()) && !chip.is_empty() {
        Path::new("/dev").join(format!("gpiochip{chip}"))
    } else {
        Path::new("/dev").join(chip)
    }
}

impl ErrorType for CdevPin {
    type Error = GpioError;
}

impl OutputPin for CdevPin {
    fn set_low(&mut self) -> Result<(), Self::Error> {
        self.set(false)
    }
    fn set_high(&mut self) -> Result<(), Self::Error> {
        self.set(true)
    }
}

/// A `std` delay: sleeps for waits over 200 µs, spins (on the monotonic
/// clock) for shorter ones, where a sleep's wake-up latency would dominate a
/// trigger pulse's width.
#[derive(Clone, Copy, Debug, Default)]
pub struct StdDelay;

impl DelayNs for StdDelay {
    fn delay_ns(&mut self, ns: u32) {
        let d = Duration::from_nanos(u64::from(ns));
        if d > Duration::from_micros(200) {
            std::thread::sleep(d);
        } else {
            let end = Instant::now() + d;
            while Instant::now() < end {
                std::hint::spin_loop();
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use core::mem::size_of;

    #[test]
    fn structs_and_request_numbers_match_linux_gpio_h() {
        assert_eq!(size_of::<GpioHandleRequest>(), 364);
        assert_eq!(size_of::<GpioHandleData>(), 64);
        assert_eq!(
            nix::request_code_readwrite!(0xB4, 0x03, size_of::<GpioHandleRequest>()) as u64,
            0xc16c_b403
        );
        assert_eq!(
            nix::request_code_readwrite!(0xB4, 0x09, size_of::<GpioHandleData>()) as u64,
            0xc040_b409
        );
    }

    #[test]
    fn chip_names_resolve_to_dev_nodes() {
        assert_eq!(chip_path("0"), PathBuf::from("/dev/gpiochip0"));
        assert_eq!(chip_path("gpiochip3"), PathBuf::from("/dev/gpiochip3"));
        assert_eq!(chip_path("/dev/gpiochip1"), PathBuf::from("/dev/gpiochip1"));
    }

    #[test]
    fn a_missing_chip_is_a_clear_error() {
        let e = CdevPin::open("/nonexistent/gpiochip9", 4, false, "omnislam").unwrap_err();
        assert!(matches!(e, GpioError::Open { .. }), "{e}");
        assert!(e.to_string().contains("/nonexistent/gpiochip9"), "{e}");
    }

    #[test]
    fn std_delay_waits_at_least_the_requested_time() {
        let mut d = StdDelay;
        for ns in [50_000u32, 1_000_000] {
            let t = Instant::now();
            d.delay_ns(ns);
            assert!(t.elapsed() >= Duration::from_nanos(u64::from(ns)));
        }
    }
}
