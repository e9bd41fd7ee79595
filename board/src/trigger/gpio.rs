//! A trigger pulse on a GPIO line wired to every camera's trigger input.

use super::{ControlTarget, Trigger, TriggerError, TriggerRate};
use embedded_hal::delay::DelayNs;
use embedded_hal::digital::OutputPin;

/// Drives `pin` active for `pulse_width_ns`, then inactive, on each fire.
/// The line rests inactive. `D` times the pulse width (and, in
/// [`GpioTrigger::pulse_train`], the gaps between pulses).
pub struct GpioTrigger<P: OutputPin, D: DelayNs> {
    pin: P,
    delay: D,
    rate: TriggerRate,
    pulse_width_ns: u32,
    active_high: bool,
    fired: u64,
}

impl<P: OutputPin, D: DelayNs> GpioTrigger<P, D> {
    /// A trigger pulsing `pin` for `pulse_width_ns` nanoseconds at `rate`;
    /// `active_high` selects the pulse polarity. Drives the line to its
    /// resting (inactive) level. The width must be > 0 and shorter than
    /// the period.
    pub fn new(
        pin: P,
        delay: D,
        rate: TriggerRate,
        pulse_width_ns: u32,
        active_high: bool,
    ) -> Result<Self, TriggerError> {
        let period_ns = rate.period_ns();
        if pulse_width_ns == 0 || u64::from(pulse_width_ns) >= period_ns {
            return Err(TriggerError::BadPulseWidth {
                width_ns: pulse_width_ns.into(),
                period_ns,
            });
        }
        let mut t = Self {
            pin,
            delay,
            rate,
            pulse_width_ns,
            active_high,
            fired: 0,
        };
        t.set(false)?;
        Ok(t)
    }

    fn set(&mut self, active: bool) -> Result<(), TriggerError> {
        let r = if active == self.active_high {
            self.pin.set_high()
        } else {
            self.pin.set_low()
        };
        r.map_err(|e| TriggerError::Pin(format!("{e:?}")))
    }

    /// One pulse: active, wait the pulse width, inactive.
    pub fn pulse(&mut self) -> Result<u64, TriggerError> {
        self.set(true)?;
        self.delay.delay_ns(self.pulse_width_ns);
        self.set(false)?;
        self.fired += 1;
        Ok(self.fired - 1)
    }

    /// `count` pulses at the trigger rate, timed by the delay alone (for a
    /// board without a scheduler): after each pulse it waits the rest of the
    /// period, so rising edges are one period apart.
    pub fn pulse_train(&mut self, count: u32) -> Result<(), TriggerError> {
        let rest_ns = self.rate.period_ns() - u64::from(self.pulse_width_ns);
        for _ in 0..count {
            self.pulse()?;
            let mut left = rest_ns;
            while left > 0 {
                let step = left.min(u64::from(u32::MAX)) as u32;
                self.delay.delay_ns(step);
                left -= u64::from(step);
            }
        }
        Ok(())
    }

    /// Pulse width, nanoseconds.
    pub fn pulse_width_ns(&self) -> u32 {
        self.pulse_width_ns
    }

    /// Gives back the pin and the delay.
    pub fn release(self) -> (P, D) {
        (self.pin, self.delay)
    }
}

impl<P: OutputPin, D: DelayNs> Trigger for GpioTrigger<P, D> {
    fn fire(&mut self, _: &mut dyn ControlTarget) -> Result<u64, TriggerError> {
        self.pulse()
    }
    fn rate(&self) -> TriggerRate {
        self.rate
    }
    fn fired(&self) -> u64 {
        self.fired
    }
    fn describe(&self) -> String {
        format!("gpio ({} ns pulses)", self.pulse_width_ns)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use embedded_hal_mock::eh1::delay::{CheckedDelay, Transaction as DelayTx};
    use embedded_hal_mock::eh1::digital::{Mock as PinMock, State, Transaction as PinTx};
    use std::cell::RefCell;
    use std::rc::Rc;

    #[test]
    fn pulse_is_high_for_exactly_the_width() {
        let pin = PinMock::new(&[
            PinTx::set(State::Low), // resting level at construction
            PinTx::set(State::High),
            PinTx::set(State::Low),
            PinTx::set(State::High),
            PinTx::set(State::Low),
        ]);
        let delay = CheckedDelay::new(&[DelayTx::delay_ns(100_000), DelayTx::delay_ns(100_000)]);
        let mut t =
            GpioTrigger::new(pin, delay, TriggerRate::new(20.0).unwrap(), 100_000, true).unwrap();
        assert_eq!(t.pulse().unwrap(), 0);
        assert_eq!(t.pulse().unwrap(), 1);
        let (mut pin, mut delay) = t.release();
        pin.done();
        delay.done();
    }

    #[test]
    fn active_low_polarity_inverts_the_levels() {
        let pin = PinMock::new(&[
            PinTx::set(State::High),
            PinTx::set(State::Low),
            PinTx::set(State::High),
        ]);
        let delay = CheckedDelay::new(&[DelayTx::delay_ns(2_000)]);
        let mut t =
            GpioTrigger::new(pin, delay, TriggerRate::new(10.0).unwrap(), 2_000, false).unwrap();
        t.pulse().unwrap();
        let (mut pin, mut delay) = t.release();
        pin.done();
        delay.done();
    }

    #[test]
    fn pulse_train_waits_the_rest_of_the_period() {
        // 20 Hz → 50 ms period; 1 ms pulse; 49 ms rest.
        let pin = PinMock::new(&[
            PinTx::set(State::Low),
            PinTx::set(State::High),
            PinTx::set(State::Low),
            PinTx::set(State::High),
            PinTx::set(State::Low),
        ]);
        let delay = CheckedDelay::new(&[
            DelayTx::delay_ns(1_000_000),
            DelayTx::delay_ns(49_000_000),
            DelayTx::delay_ns(1_000_000),
            DelayTx::delay_ns(49_000_000),
        ]);
        let mut t =
            GpioTrigger::new(pin, delay, TriggerRate::new(20.0).unwrap(), 1_000_000, true).unwrap();
        t.pulse_train(2).unwrap();
        let (mut pin, mut delay) = t.release();
        pin.done();
        delay.done();
    }

    #[test]
    fn rejects_bad_widths_and_rates() {
        let rate = TriggerRate::new(20.0).unwrap();
        for width in [0, 50_000_000, 60_000_000] {
            let bench = Bench::default();
            let r = GpioTrigger::new(bench.clone(), bench.clone(), rate, width, true);
            let Err(TriggerError::BadPulseWidth { .. }) = r else {
                panic!("width {width} accepted");
            };
            assert!(bench.edges.borrow().is_empty(), "line untouched");
        }
        assert!(TriggerRate::new(20.0).is_ok());
        assert!(TriggerRate::new(20.5).is_err());
        assert!(TriggerRate::new(0.0).is_err());
        assert!(TriggerRate::new(f32::NAN).is_err());
        assert_eq!(TriggerRate::new(20.0).unwrap().period_ns(), 50_000_000);
        assert_eq!(TriggerRate::new(15.0).unwrap().period_ns(), 66_666_667);
    }

    /// A pin and a delay sharing one virtual clock: records the line's
    /// edges at the virtual time they happen.
    #[derive(Clone, Default)]
    struct Bench {
        now_ns: Rc<RefCell<u64>>,
        edges: Rc<RefCell<Vec<(u64, bool)>>>,
    }
    impl embedded_hal::digital::ErrorType for Bench {
        type Error = core::convert::Infallible;
    }
    impl OutputPin for Bench {
        fn set_high(&mut self) -> Result<(), Self::Error> {
            self.edges.borrow_mut().push((*self.now_ns.borrow(), true));
            Ok(())
        }
        fn set_low(&mut self) -> Result<(), Self::Error> {
            self.edges.borrow_mut().push((*self.now_ns.borrow(), false));
            Ok(())
        }
    }
    impl DelayNs for Bench {
        fn delay_ns(&mut self, ns: u32) {
            *self.now_ns.borrow_mut() += u64::from(ns);
        }
    }

    #[test]
    fn pulse_timing_on_a_virtual_clock() {
        // 20 Hz, 100 µs pulses: rising edges 50 ms apart, 100 µs high.
        let bench = Bench::default();
        let mut t = GpioTrigger::new(
            bench.clone(),
            bench.clone(),
            TriggerRate::new(20.0).unwrap(),
            100_000,
            true,
        )
        .unwrap();
        t.pulse_train(20).unwrap();
        let edges = bench.edges.borrow();
        assert_eq!(edges[0], (0, false), "rests low");
        let pulses: Vec<(u64, u64)> = edges[1..]
            .chunks(2)
            .map(|e| {
                assert!(e[0].1 && !e[1].1, "high then low");
                (e[0].0, e[1].0)
            })
            .collect();
        assert_eq!(pulses.len(), 20);
        for (i, (rise, fall)) in pulses.iter().enumerate() {
            assert_eq!(*rise, i as u64 * 50_000_000, "rising edge {i}");
            assert_eq!(fall - rise, 100_000, "width of pulse {i}");
        }
        assert_eq!(*bench.now_ns.borrow(), 20 * 50_000_000);
    }
}
