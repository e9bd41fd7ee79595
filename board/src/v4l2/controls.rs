//! V4L2 controls: enumeration with `VIDIOC_QUERYCTRL`, lookup by name, and
//! reads/writes with `VIDIOC_G_EXT_CTRLS`/`VIDIOC_S_EXT_CTRLS`.

use super::abi::{self, ExtControl, ExtControls, QueryCtrl};
use super::device::{xioctl, Device};
use super::ioctl::{vidioc_g_ext_ctrls, vidioc_queryctrl, vidioc_s_ext_ctrls};
use super::V4l2Error;
use nix::errno::Errno;

/// The kind of value a control holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ControlKind {
    /// Signed 32-bit integer.
    Integer,
    /// 0 or 1.
    Boolean,
    /// An index into a menu.
    Menu,
    /// An action without a value (writing any value presses it).
    Button,
    /// Signed 64-bit integer.
    Integer64,
    /// A string (not read or written by this module).
    String,
    /// A bit mask.
    Bitmask,
    /// An index into a menu of integers.
    IntegerMenu,
    /// Something else (compound types).
    Other(u32),
}

impl ControlKind {
    fn from_raw(t: u32) -> Self {
        match t {
            abi::CTRL_TYPE_INTEGER => Self::Integer,
            abi::CTRL_TYPE_BOOLEAN => Self::Boolean,
            abi::CTRL_TYPE_MENU => Self::Menu,
            abi::CTRL_TYPE_BUTTON => Self::Button,
            abi::CTRL_TYPE_INTEGER64 => Self::Integer64,
            abi::CTRL_TYPE_STRING => Self::String,
            abi::CTRL_TYPE_BITMASK => Self::Bitmask,
            abi::CTRL_TYPE_INTEGER_MENU => Self::IntegerMenu,
            other => Self::Other(other),
        }
    }
}

/// One control of a node, as `VIDIOC_QUERYCTRL` describes it.
#[derive(Clone, Debug)]
pub struct ControlInfo {
    /// Control id (`V4L2_CID_*` or driver-private).
    pub id: u32,
    /// Name as the driver spells it (e.g. `Percentage of Dropped Buffers`).
    pub name: String,
    /// Value type.
    pub kind: ControlKind,
    /// Smallest value.
    pub minimum: i64,
    /// Largest value.
    pub maximum: i64,
    /// Value step.
    pub step: i64,
    /// Default value.
    pub default: i64,
    /// `V4L2_CTRL_FLAG_*`.
    pub flags: u32,
}

/// Folds a control name for matching: lower case, with spaces, `_` and `-`
/// removed, so `"Loop Video"`, `"loop_video"` and `"loop-video"` match.
pub fn normalize_control_name(name: &str) -> String {
    name.chars()
        .filter(|c| !matches!(c, ' ' | '_' | '-'))
        .map(|c| c.to_ascii_lowercase())
        .collect()
}

impl Device {
    /// Every control of the node (control-class headings left out).
    pub fn controls(&self) -> Result<Vec<ControlInfo>, V4l2Error> {
        let mut out = Vec::new();
        let mut id = abi::CTRL_FLAG_NEXT_CTRL;
        for _ in 0..4096 {
            let mut q = QueryCtrl {
                id,
                ..Default::default()
            };
            match xioctl("QUERYCTRL", self.raw(), &mut q, vidioc_queryctrl) {
                Ok(()) => {}
                Err(V4l2Error::Ioctl {
                    errno: Errno::EINVAL,
                    ..
                }) => break,
                Err(e) => return Err(e),
            }
            if q.type_ != abi::CTRL_TYPE_CTRL_CLASS && q.flags & abi::CTRL_FLAG_DISABLED == 0 {
                out.push(ControlInfo {
                    id: q.id,
                    name: abi::c_str(&q.name).to_string(),
                    kind: ControlKind::from_raw(q.type_),
                    minimum: q.minimum.into(),
                    maximum: q.maximum.into(),
                    step: q.step.into(),
                    default: q.default_value.into(),
                    flags: q.flags,
                });
            }
            id = q.id | abi::CTRL_FLAG_NEXT_CTRL;
        }
        Ok(out)
    }

    /// The control called `name` (matched after [`normalize_control_name`]).
    pub fn find_control(&self, name: &str) -> Result<ControlInfo, V4l2Error> {
        let want = normalize_control_name(name);
        self.controls()?
            .into_iter()
            .find(|c| normalize_control_name(&c.name) == want)
            .ok_or_else(|| V4l2Error::NoSuchControl(name.to_string()))
    }

    fn ext_ctrl(&self, id: u32, value: i64, set: bool) -> Result<i64, V4l2Error> {
        let mut c = ExtControl {
            id,
            size: 0,
            reserved2: [0],
            value64: value,
        };
        let mut cs = ExtControls {
            which: abi::CTRL_WHICH_CUR_VAL,
            count: 1,
            error_idx: 0,
            request_fd: 0,
            reserved: [0],
            controls: &mut c as *mut ExtControl,
        };
        if set {
            xioctl("S_EXT_CTRLS", self.raw(), &mut cs, vidioc_s_ext_ctrls)?;
        } else {
            xioctl("G_EXT_CTRLS", self.raw(), &mut cs, vidioc_g_ext_ctrls)?;
        }
        Ok(c.value64)
    }

    /// The current value of control `info` (a 32-bit control's value is
    /// sign-extended).
    pub fn get_control(&self, info: &ControlInfo) -> Result<i64, V4l2Error> {
        let v = self.ext_ctrl(info.id, 0, false)?;
        Ok(match info.kind {
            ControlKind::Integer64 => v,
            _ => i64::from(v as i32),
        })
    }

    /// Writes `value` to control `info` (for a button: presses it).
    pub fn set_control(&self, info: &ControlInfo, value: i64) -> Result<(), V4l2Error> {
        let raw = match info.kind {
            ControlKind::Integer64 => value,
            _ => i64::from(value as i32) & 0xffff_ffff,
        };
        self.ext_ctrl(info.id, raw, true).map(|_| ())
    }

    /// Finds control `name` and writes `value` to it.
    pub fn set_control_by_name(&self, name: &str, value: i64) -> Result<(), V4l2Error> {
        let info = self.find_control(name)?;
        self.set_control(&info, value)
    }

    /// Sets every control back to its default value; returns how many were
    /// written. Buttons and read-only or write-only-once controls are left out.
    pub fn reset_controls(&self) -> Result<usize, V4l2Error> {
        const READ_ONLY: u32 = 0x0004;
        const INACTIVE: u32 = 0x0010;
        let mut n = 0;
        for c in self.controls()? {
            if matches!(
                c.kind,
                ControlKind::Button | ControlKind::String | ControlKind::Other(_)
            ) || c.flags & (READ_ONLY | INACTIVE) != 0
            {
                continue;
            }
            if self.set_control(&c, c.default).is_ok() {
                n += 1;
            }
        }
        Ok(n)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_match_across_spellings() {
        assert_eq!(normalize_control_name("Loop Video"), "loopvideo");
        assert_eq!(normalize_control_name("loop_video"), "loopvideo");
        assert_eq!(
            normalize_control_name("Percentage of Dropped Buffers"),
            normalize_control_name("percentage-of-dropped-buffers")
        );
    }
}
