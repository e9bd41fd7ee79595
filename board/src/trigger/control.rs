//! A trigger written as a V4L2 control on every camera (e.g. a camera's
//! software-trigger button).

use super::{ControlTarget, Trigger, TriggerError, TriggerRate};
use crate::v4l2::{ControlInfo, ControlKind, V4l2Error};

/// Writes the control `name` on every camera each time it fires: a button
/// is pressed; any other control is written with `value`. Cameras that
/// fail are skipped (and counted); firing fails only when none accepted.
#[derive(Debug)]
pub struct ControlTrigger {
    name: String,
    value: i64,
    rate: TriggerRate,
    fired: u64,
    controls: Vec<Option<ControlInfo>>,
    failures: u64,
}

impl ControlTrigger {
    /// A trigger pressing button control `name` at `rate`.
    pub fn new(name: &str, rate: TriggerRate) -> Self {
        Self::with_value(name, 1, rate)
    }

    /// A trigger writing `value` to control `name` at `rate`.
    pub fn with_value(name: &str, value: i64, rate: TriggerRate) -> Self {
        Self {
            name: name.to_string(),
            value,
            rate,
            fired: 0,
            controls: Vec::new(),
            failures: 0,
        }
    }

    /// Per-camera writes that failed so far.
    pub fn failures(&self) -> u64 {
        self.failures
    }

    /// Forgets the looked-up control ids (after a camera was reopened).
    pub fn forget(&mut self) {
        self.controls.clear();
    }

    fn write_one(&mut self, targets: &mut dyn ControlTarget, cam: usize) -> Result<(), V4l2Error> {
        if self.controls[cam].is_none() {
            self.controls[cam] = Some(targets.find_control(cam, &self.name)?);
        }
        let Some(c) = &self.controls[cam] else {
            return Err(V4l2Error::NoSuchControl(self.name.clone()));
        };
        let v = if c.kind == ControlKind::Button {
            1
        } else {
            self.value
        };
        targets.write_control(cam, c, v)
    }
}

impl Trigger for ControlTrigger {
    fn fire(&mut self, targets: &mut dyn ControlTarget) -> Result<u64, TriggerError> {
        let n = targets.cameras();
        self.controls.resize(n, None);
        let mut ok = 0;
        let mut last_err = None;
        for cam in 0..n {
            match self.write_one(targets, cam) {
                Ok(()) => ok += 1,
                Err(e) => {
                    self.failures += 1;
                    self.controls[cam] = None;
                    last_err = Some(e);
                }
            }
        }
        if ok == 0 {
            return Err(TriggerError::Control {
                name: self.name.clone(),
                source: last_err.unwrap_or(V4l2Error::NoSuchControl(self.name.clone())),
            });
        }
        self.fired += 1;
        Ok(self.fired - 1)
    }
    fn rate(&self) -> TriggerRate {
        self.rate
    }
    fn fired(&self) -> u64 {
        self.fired
    }
    fn describe(&self) -> String {
        format!("ctrl:{}", self.name)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::v4l2::controls::normalize_control_name;

    /// Cameras with one button each; camera `broken` fails every write.
    struct Fake {
        presses: Vec<u32>,
        lookups: u32,
        broken: Option<usize>,
    }

    impl ControlTarget for Fake {
        fn cameras(&self) -> usize {
            self.presses.len()
        }
        fn find_control(&mut self, _: usize, name: &str) -> Result<ControlInfo, V4l2Error> {
            self.lookups += 1;
            if normalize_control_name(name) != "softwaretrigger" {
                return Err(V4l2Error::NoSuchControl(name.into()));
            }
            Ok(ControlInfo {
                id: 0x9a0901,
                name: "Software Trigger".into(),
                kind: ControlKind::Button,
                minimum: 0,
                maximum: 0,
                step: 0,
                default: 0,
                flags: 0,
            })
        }
        fn write_control(&mut self, cam: usize, c: &ControlInfo, v: i64) -> Result<(), V4l2Error> {
            assert_eq!((c.id, v), (0x9a0901, 1));
            if Some(cam) == self.broken {
                return Err(V4l2Error::Disconnected);
            }
            self.presses[cam] += 1;
            Ok(())
        }
    }

    #[test]
    fn presses_every_camera_and_caches_the_lookup() {
        let mut cams = Fake {
            presses: vec![0; 4],
            lookups: 0,
            broken: None,
        };
        let mut t = ControlTrigger::new("software_trigger", TriggerRate::new(20.0).unwrap());
        for k in 0..3 {
            assert_eq!(t.fire(&mut cams).unwrap(), k);
        }
        assert_eq!(cams.presses, vec![3; 4]);
        assert_eq!(cams.lookups, 4, "looked up once per camera");
    }

    #[test]
    fn a_failing_camera_is_skipped_and_counted() {
        let mut cams = Fake {
            presses: vec![0; 3],
            lookups: 0,
            broken: Some(1),
        };
        let mut t = ControlTrigger::new("Software Trigger", TriggerRate::new(10.0).unwrap());
        t.fire(&mut cams).unwrap();
        assert_eq!(cams.presses, vec![1, 0, 1]);
        assert_eq!(t.failures(), 1);
    }

    #[test]
    fn no_camera_accepting_is_an_error() {
        let mut cams = Fake {
            presses: vec![0; 2],
            lookups: 0,
            broken: None,
        };
        let mut t = ControlTrigger::new("Nope", TriggerRate::new(10.0).unwrap());
        assert!(matches!(
            t.fire(&mut cams),
            Err(TriggerError::Control { .. })
        ));
        assert_eq!(t.fired(), 0);
    }
}
