//! No trigger: the cameras stream at their own rate.

use super::{ControlTarget, Trigger, TriggerError, TriggerRate};

/// Cameras run free; `fire` only counts. The rate is the nominal camera
/// rate (used for timeouts and the timestamp window).
#[derive(Clone, Debug)]
pub struct FreeRunning {
    rate: TriggerRate,
    fired: u64,
}

impl FreeRunning {
    /// Free running at a nominal `rate`.
    pub fn new(rate: TriggerRate) -> Self {
        Self { rate, fired: 0 }
    }
}

impl Trigger for FreeRunning {
    fn fire(&mut self, _: &mut dyn ControlTarget) -> Result<u64, TriggerError> {
        self.fired += 1;
        Ok(self.fired - 1)
    }
    fn rate(&self) -> TriggerRate {
        self.rate
    }
    fn fired(&self) -> u64 {
        self.fired
    }
    fn is_free_running(&self) -> bool {
        true
    }
    fn describe(&self) -> String {
        "free".into()
    }
}
