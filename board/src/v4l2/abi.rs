//! The kernel's V4L2 user ABI (`<linux/videodev2.h>`), hand-written as
//! `#[repr(C)]` structs for 64-bit Linux, with compile-time size checks
//! against the sizes the kernel header gives (they are also encoded in the
//! ioctl numbers, which `ioctl.rs` tests against the header's values).

#![allow(missing_docs)] // field names follow the kernel header one to one

use core::mem::size_of;

/// `V4L2_BUF_TYPE_VIDEO_CAPTURE`.
pub const BUF_TYPE_VIDEO_CAPTURE: u32 = 1;
/// `V4L2_BUF_TYPE_VIDEO_OUTPUT`.
pub const BUF_TYPE_VIDEO_OUTPUT: u32 = 2;
/// `V4L2_MEMORY_MMAP`.
pub const MEMORY_MMAP: u32 = 1;
/// `V4L2_FIELD_ANY`.
pub const FIELD_ANY: u32 = 0;
/// `V4L2_FIELD_NONE` (progressive).
pub const FIELD_NONE: u32 = 1;

/// `V4L2_CAP_VIDEO_CAPTURE`.
pub const CAP_VIDEO_CAPTURE: u32 = 0x0000_0001;
/// `V4L2_CAP_VIDEO_OUTPUT`.
pub const CAP_VIDEO_OUTPUT: u32 = 0x0000_0002;
/// `V4L2_CAP_STREAMING`.
pub const CAP_STREAMING: u32 = 0x0400_0000;
/// `V4L2_CAP_DEVICE_CAPS`: `device_caps` is valid.
pub const CAP_DEVICE_CAPS: u32 = 0x8000_0000;

/// `V4L2_BUF_FLAG_MAPPED`.
pub const BUF_FLAG_MAPPED: u32 = 0x0001;
/// `V4L2_BUF_FLAG_QUEUED`.
pub const BUF_FLAG_QUEUED: u32 = 0x0002;
/// `V4L2_BUF_FLAG_DONE`.
pub const BUF_FLAG_DONE: u32 = 0x0004;
/// `V4L2_BUF_FLAG_ERROR`: the driver flagged the data as corrupt.
pub const BUF_FLAG_ERROR: u32 = 0x0040;
/// `V4L2_BUF_FLAG_TIMESTAMP_MASK`.
pub const BUF_FLAG_TIMESTAMP_MASK: u32 = 0xe000;
/// `V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC`.
pub const BUF_FLAG_TIMESTAMP_MONOTONIC: u32 = 0x2000;

/// `V4L2_CTRL_FLAG_NEXT_CTRL`: QUERYCTRL returns the control after `id`.
pub const CTRL_FLAG_NEXT_CTRL: u32 = 0x8000_0000;
/// `V4L2_CTRL_FLAG_NEXT_COMPOUND`.
pub const CTRL_FLAG_NEXT_COMPOUND: u32 = 0x4000_0000;
/// `V4L2_CTRL_FLAG_DISABLED`.
pub const CTRL_FLAG_DISABLED: u32 = 0x0001;
/// `V4L2_CTRL_WHICH_CUR_VAL`.
pub const CTRL_WHICH_CUR_VAL: u32 = 0;
/// `V4L2_CTRL_TYPE_INTEGER`.
pub const CTRL_TYPE_INTEGER: u32 = 1;
/// `V4L2_CTRL_TYPE_BOOLEAN`.
pub const CTRL_TYPE_BOOLEAN: u32 = 2;
/// `V4L2_CTRL_TYPE_MENU`.
pub const CTRL_TYPE_MENU: u32 = 3;
/// `V4L2_CTRL_TYPE_BUTTON`.
pub const CTRL_TYPE_BUTTON: u32 = 4;
/// `V4L2_CTRL_TYPE_INTEGER64`.
pub const CTRL_TYPE_INTEGER64: u32 = 5;
/// `V4L2_CTRL_TYPE_CTRL_CLASS`.
pub const CTRL_TYPE_CTRL_CLASS: u32 = 6;
/// `V4L2_CTRL_TYPE_STRING`.
pub const CTRL_TYPE_STRING: u32 = 7;
/// `V4L2_CTRL_TYPE_BITMASK`.
pub const CTRL_TYPE_BITMASK: u32 = 8;
/// `V4L2_CTRL_TYPE_INTEGER_MENU`.
pub const CTRL_TYPE_INTEGER_MENU: u32 = 9;

/// `V4L2_INPUT_TYPE_CAMERA`.
pub const INPUT_TYPE_CAMERA: u32 = 2;
/// `V4L2_DV_BT_656_1120`: BT timings in `v4l2_dv_timings`.
pub const DV_BT_656_1120: u32 = 0;

/// `struct v4l2_capability`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default)]
pub struct Capability {
    pub driver: [u8; 16],
    pub card: [u8; 32],
    pub bus_info: [u8; 32],
    pub version: u32,
    pub capabilities: u32,
    pub device_caps: u32,
    pub reserved: [u32; 3],
}

/// `struct v4l2_fmtdesc`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default)]
pub struct FmtDesc {
    pub index: u32,
    pub type_: u32,
    pub flags: u32,
    pub description: [u8; 32],
    pub pixelformat: u32,
    pub mbus_code: u32,
    pub reserved: [u32; 3],
}

/// `struct v4l2_pix_format` (single-planar).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct PixFormat {
    pub width: u32,
    pub height: u32,
    pub pixelformat: u32,
    pub field: u32,
    pub bytesperline: u32,
    pub sizeimage: u32,
    pub colorspace: u32,
    pub priv_: u32,
    pub flags: u32,
    pub ycbcr_enc: u32,
    pub quantization: u32,
    pub xfer_func: u32,
}

/// The `fmt` union of `struct v4l2_format` (200 bytes, pointer-aligned
/// because `struct v4l2_window` holds pointers).
#[repr(C)]
#[derive(Clone, Copy)]
pub union FormatUnion {
    pub pix: PixFormat,
    pub raw_data: [u64; 25],
}

/// `struct v4l2_format`.
#[repr(C)]
#[derive(Clone, Copy)]
pub struct Format {
    pub type_: u32,
    pub fmt: FormatUnion,
}

impl Format {
    /// A zeroed format of buffer type `type_`.
    pub fn new(type_: u32) -> Self {
        Self {
            type_,
            fmt: FormatUnion { raw_data: [0; 25] },
        }
    }
}

/// `struct v4l2_fract`: `numerator / denominator` seconds.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Fract {
    pub numerator: u32,
    pub denominator: u32,
}

/// `struct v4l2_captureparm` (also the layout of `v4l2_outputparm`).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default)]
pub struct CaptureParm {
    pub capability: u32,
    pub capturemode: u32,
    pub timeperframe: Fract,
    pub extendedmode: u32,
    pub readbuffers: u32,
    pub reserved: [u32; 4],
}

/// The `parm` union of `struct v4l2_streamparm`.
#[repr(C)]
#[derive(Clone, Copy)]
pub union StreamParmUnion {
    pub capture: CaptureParm,
    pub raw_data: [u8; 200],
}

/// `struct v4l2_streamparm`.
#[repr(C)]
#[derive(Clone, Copy)]
pub struct StreamParm {
    pub type_: u32,
    pub parm: StreamParmUnion,
}

/// `V4L2_CAP_TIMEPERFRAME` in `v4l2_captureparm::capability`.
pub const CAP_TIMEPERFRAME: u32 = 0x1000;

/// `struct v4l2_requestbuffers`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default)]
pub struct RequestBuffers {
    pub count: u32,
    pub type_: u32,
    pub memory: u32,
    pub capabilities: u32,
    pub flags: u8,
    pub reserved: [u8; 3],
}

/// `struct timeval` (64-bit).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default)]
pub struct Timeval {
    pub tv_sec: i64,
    pub tv_usec: i64,
}

/// `struct v4l2_timecode`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default)]
pub struct Timecode {
    pub type_: u32,
    pub flags: u32,
    pub frames: u8,
    pub seconds: u8,
    pub minutes: u8,
    pub hours: u8,
    pub userbits: [u8; 4],
}

/// The `m` union of `struct v4l2_buffer`.
#[repr(C)]
#[derive(Clone, Copy)]
pub union BufferM {
    pub offset: u32,
    pub userptr: u64,
    pub planes: *mut core::ffi::c_void,
    pub fd: i32,
}

/// `struct v4l2_buffer`.
#[repr(C)]
#[derive(Clone, Copy)]
pub struct Buffer {
    pub index: u32,
    pub type_: u32,
    pub bytesused: u32,
    pub flags: u32,
    pub field: u32,
    pub timestamp: Timeval,
    pub timecode: Timecode,
    pub sequence: u32,
    pub memory: u32,
    pub m: BufferM,
    pub length: u32,
    pub reserved2: u32,
    pub request_fd: i32,
}

impl Buffer {
    /// A zeroed mmap buffer descriptor of type `type_` and index `index`.
    pub fn new(type_: u32, index: u32) -> Self {
        Self {
            index,
            type_,
            bytesused: 0,
            flags: 0,
            field: 0,
            timestamp: Timeval::default(),
            timecode: Timecode::default(),
            sequence: 0,
            memory: MEMORY_MMAP,
            m: BufferM { userptr: 0 },
            length: 0,
            reserved2: 0,
            request_fd: 0,
        }
    }
}

/// `struct v4l2_queryctrl`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default)]
pub struct QueryCtrl {
    pub id: u32,
    pub type_: u32,
    pub name: [u8; 32],
    pub minimum: i32,
    pub maximum: i32,
    pub step: i32,
    pub default_value: i32,
    pub flags: u32,
    pub reserved: [u32; 2],
}

/// `struct v4l2_ext_control` (packed in the kernel header).
#[repr(C, packed)]
#[derive(Clone, Copy)]
pub struct ExtControl {
    pub id: u32,
    pub size: u32,
    pub reserved2: [u32; 1],
    /// The value union (`value`, `value64` or a pointer); as `i64` here,
    /// `value` being its low 32 bits on little-endian machines.
    pub value64: i64,
}

/// `struct v4l2_ext_controls`.
#[repr(C)]
#[derive(Clone, Copy)]
pub struct ExtControls {
    /// `ctrl_class` / `which`.
    pub which: u32,
    pub count: u32,
    pub error_idx: u32,
    pub request_fd: i32,
    pub reserved: [u32; 1],
    pub controls: *mut ExtControl,
}

/// `struct v4l2_input`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default)]
pub struct Input {
    pub index: u32,
    pub name: [u8; 32],
    pub type_: u32,
    pub audioset: u32,
    pub tuner: u32,
    pub std: u64,
    pub status: u32,
    pub capabilities: u32,
    pub reserved: [u32; 3],
}

/// `struct v4l2_output`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default)]
pub struct Output {
    pub index: u32,
    pub name: [u8; 32],
    pub type_: u32,
    pub audioset: u32,
    pub modulator: u32,
    pub std: u64,
    pub capabilities: u32,
    pub reserved: [u32; 3],
}

/// `struct v4l2_dv_timings` (packed in the kernel header): `type_` and the
/// 128-byte union, of which `struct v4l2_bt_timings` starts with `width`,
/// `height`, `interlaced`, `polarities` (u32) and `pixelclock` (u64, Hz).
#[repr(C, packed)]
#[derive(Clone, Copy)]
pub struct DvTimings {
    pub type_: u32,
    pub bt: [u8; 128],
}

impl DvTimings {
    fn u32_at(&self, offset: usize) -> u32 {
        let mut b = [0u8; 4];
        b.copy_from_slice(&self.bt[offset..offset + 4]);
        u32::from_ne_bytes(b)
    }
    /// Active width in pixels.
    pub fn width(&self) -> u32 {
        self.u32_at(0)
    }
    /// Active height in lines.
    pub fn height(&self) -> u32 {
        self.u32_at(4)
    }
    /// Non-zero for interlaced timings.
    pub fn interlaced(&self) -> u32 {
        self.u32_at(8)
    }
}

/// `struct v4l2_enum_dv_timings`.
#[repr(C)]
#[derive(Clone, Copy)]
pub struct EnumDvTimings {
    pub index: u32,
    pub pad: u32,
    pub reserved: [u32; 2],
    pub timings: DvTimings,
}

// Sizes from <linux/videodev2.h> on x86_64 / aarch64 (LP64).
const _: () = assert!(size_of::<Capability>() == 104);
const _: () = assert!(size_of::<FmtDesc>() == 64);
const _: () = assert!(size_of::<PixFormat>() == 48);
const _: () = assert!(size_of::<Format>() == 208);
const _: () = assert!(size_of::<CaptureParm>() == 40);
const _: () = assert!(size_of::<StreamParm>() == 204);
const _: () = assert!(size_of::<RequestBuffers>() == 20);
const _: () = assert!(size_of::<Timecode>() == 16);
const _: () = assert!(size_of::<Buffer>() == 88);
const _: () = assert!(core::mem::offset_of!(Buffer, timestamp) == 24);
const _: () = assert!(core::mem::offset_of!(Buffer, sequence) == 56);
const _: () = assert!(core::mem::offset_of!(Buffer, m) == 64);
const _: () = assert!(size_of::<QueryCtrl>() == 68);
const _: () = assert!(size_of::<ExtControl>() == 20);
const _: () = assert!(size_of::<ExtControls>() == 32);
const _: () = assert!(size_of::<Input>() == 80);
const _: () = assert!(size_of::<Output>() == 72);
const _: () = assert!(size_of::<DvTimings>() == 132);
const _: () = assert!(size_of::<EnumDvTimings>() == 148);

/// A V4L2 FourCC code from its four characters.
pub const fn fourcc(code: &[u8; 4]) -> u32 {
    (code[0] as u32) | (code[1] as u32) << 8 | (code[2] as u32) << 16 | (code[3] as u32) << 24
}

/// `V4L2_PIX_FMT_GREY`: 8-bit grey.
pub const PIX_FMT_GREY: u32 = fourcc(b"GREY");
/// `V4L2_PIX_FMT_Y16`: 16-bit grey, little-endian.
pub const PIX_FMT_Y16: u32 = fourcc(b"Y16 ");
/// `V4L2_PIX_FMT_YUYV`: packed 4:2:2 YUV, `Y0 U Y1 V`.
pub const PIX_FMT_YUYV: u32 = fourcc(b"YUYV");

/// A NUL-terminated fixed-size C string field as `&str` (lossy: stops at
/// the first NUL or invalid UTF-8 byte).
pub fn c_str(bytes: &[u8]) -> &str {
    let end = bytes.iter().position(|&b| b == 0).unwrap_or(bytes.len());
    match core::str::from_utf8(&bytes[..end]) {
        Ok(s) => s,
        Err(e) => core::str::from_utf8(&bytes[..e.valid_up_to()]).unwrap_or(""),
    }
}

/// A FourCC code as its four characters (non-printable bytes as `.`).
pub fn fourcc_str(code: u32) -> [char; 4] {
    let mut out = ['.'; 4];
    for (i, c) in out.iter_mut().enumerate() {
        let b = (code >> (8 * i)) as u8;
        if b.is_ascii_graphic() || b == b' ' {
            *c = b as char;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fourcc_matches_header_values() {
        // Values of the macros in <linux/videodev2.h>.
        assert_eq!(PIX_FMT_GREY, 0x5945_5247);
        assert_eq!(PIX_FMT_YUYV, 0x5659_5559);
        assert_eq!(PIX_FMT_Y16, 0x2036_3159);
        assert_eq!(fourcc_str(PIX_FMT_YUYV), ['Y', 'U', 'Y', 'V']);
    }

    #[test]
    fn c_str_stops_at_nul() {
        assert_eq!(c_str(b"vivid\0\0\0"), "vivid");
        assert_eq!(c_str(b"full"), "full");
    }
}
