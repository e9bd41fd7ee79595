//! Which trigger a capture session fires, as written on the command line
//! (`free`, `gpio:CHIP:LINE`, `ctrl:NAME`), and the board trigger it opens.

use omnislam_board::{
    CdevPin, ControlTrigger, FreeRunning, GpioTrigger, StdDelay, Trigger, TriggerRate,
};
use std::str::FromStr;

/// The trigger of a capture session.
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

impl TriggerSpec {
    /// Opens the trigger at `rate`; a GPIO pulse lasts `pulse_us`
    /// microseconds.
    pub fn open(&self, rate: TriggerRate, pulse_us: u32) -> anyhow::Result<Box<dyn Trigger>> {
        Ok(match self {
            TriggerSpec::Free => Box::new(FreeRunning::new(rate)),
            TriggerSpec::Ctrl(name) => Box::new(ControlTrigger::new(name, rate)),
            TriggerSpec::Gpio { chip, line } => {
                let pin = CdevPin::open(chip, *line, false, "omnislam capture")?;
                Box::new(GpioTrigger::new(
                    pin,
                    StdDelay,
                    rate,
                    pulse_us.saturating_mul(1000),
                    true,
                )?)
            }
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
}
