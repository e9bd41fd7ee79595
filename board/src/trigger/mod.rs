//! Triggers: what makes the rig's cameras expose together. A GPIO pulse on
//! a line wired to every camera ([`GpioTrigger`]), a V4L2 button control
//! written on every camera ([`ControlTrigger`]), or nothing at all
//! ([`FreeRunning`]: the cameras stream at their own rate and frame sets are
//! matched by timestamp).

pub mod control;
pub mod free_running;
pub mod gpio;
pub mod gpio_cdev;

pub use control::ControlTrigger;
pub use free_running::FreeRunning;
pub use gpio::GpioTrigger;
pub use gpio_cdev::{CdevPin, StdDelay};

use crate::v4l2::{ControlInfo, V4l2Error};
use core::time::Duration;

/// The fastest trigger rate supported, Hz (the paper's rig runs at 20 Hz).
pub const MAX_RATE_HZ: f32 = 20.0;

/// A trigger rate in hertz, `0 < rate ≤ MAX_RATE_HZ`.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct TriggerRate(f32);

impl TriggerRate {
    /// Checks `hz`.
    pub fn new(hz: f32) -> Result<Self, TriggerError> {
        if hz.is_finite() && hz > 0.0 && hz <= MAX_RATE_HZ {
            Ok(Self(hz))
        } else {
            Err(TriggerError::BadRate(hz))
        }
    }

    /// Rate in hertz.
    pub fn hz(self) -> f32 {
        self.0
    }

    /// Trigger period (1/rate).
    pub fn period(self) -> Duration {
        Duration::from_nanos(self.period_ns())
    }

    /// Trigger period in nanoseconds, rounded to the nearest.
    pub fn period_ns(self) -> u64 {
        (1e9 / self.0 as f64).round() as u64
    }
}

/// Why a trigger could not fire.
#[derive(Debug, thiserror::Error)]
pub enum TriggerError {
    /// The rate is not in `(0, MAX_RATE_HZ]`.
    #[error("trigger rate {0} Hz outside (0, {MAX_RATE_HZ}] Hz")]
    BadRate(f32),
    /// The pulse width is zero or not shorter than the period.
    #[error("pulse width {width_ns} ns must be > 0 and < the period {period_ns} ns")]
    BadPulseWidth {
        /// Requested width, ns.
        width_ns: u64,
        /// Trigger period, ns.
        period_ns: u64,
    },
    /// The GPIO line could not be driven.
    #[error("GPIO pin error: {0}")]
    Pin(String),
    /// No camera accepted the trigger control.
    #[error("no camera accepted the trigger control {name:?}: {source}")]
    Control {
        /// Control name.
        name: String,
        /// The last camera's error.
        source: V4l2Error,
    },
}

/// The cameras a trigger may act on (the rig implements it over its
/// devices; tests implement it with fakes).
pub trait ControlTarget {
    /// Number of cameras.
    fn cameras(&self) -> usize;
    /// Looks up control `name` on camera `camera`.
    fn find_control(&mut self, camera: usize, name: &str) -> Result<ControlInfo, V4l2Error>;
    /// Writes `value` to control `control` of camera `camera`.
    fn write_control(
        &mut self,
        camera: usize,
        control: &ControlInfo,
        value: i64,
    ) -> Result<(), V4l2Error>;
}

/// A [`ControlTarget`] with no cameras (for triggers that need none).
pub struct NoCameras;

impl ControlTarget for NoCameras {
    fn cameras(&self) -> usize {
        0
    }
    fn find_control(&mut self, _: usize, name: &str) -> Result<ControlInfo, V4l2Error> {
        Err(V4l2Error::NoSuchControl(name.to_string()))
    }
    fn write_control(&mut self, _: usize, c: &ControlInfo, _: i64) -> Result<(), V4l2Error> {
        Err(V4l2Error::NoSuchControl(c.name.clone()))
    }
}

/// Something that makes all cameras take a frame now.
pub trait Trigger {
    /// Fires once; returns this trigger's sequence number (0 for the first).
    fn fire(&mut self, targets: &mut dyn ControlTarget) -> Result<u64, TriggerError>;
    /// How often the rig fires it.
    fn rate(&self) -> TriggerRate;
    /// Number of times it has fired.
    fn fired(&self) -> u64;
    /// True when firing does nothing and cameras run at their own rate
    /// (frame sets must then be matched by timestamp).
    fn is_free_running(&self) -> bool {
        false
    }
    /// A short description for logs (`gpio`, `ctrl:NAME`, `free`).
    fn describe(&self) -> String;
}

impl<T: Trigger + ?Sized> Trigger for Box<T> {
    fn fire(&mut self, targets: &mut dyn ControlTarget) -> Result<u64, TriggerError> {
        (**self).fire(targets)
    }
    fn rate(&self) -> TriggerRate {
        (**self).rate()
    }
    fn fired(&self) -> u64 {
        (**self).fired()
    }
    fn is_free_running(&self) -> bool {
        (**self).is_free_running()
    }
    fn describe(&self) -> String {
        (**self).describe()
    }
}
