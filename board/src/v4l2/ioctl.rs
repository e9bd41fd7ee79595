//! The V4L2 ioctls used by the board layer, generated with `nix`'s ioctl
//! macros from the structs in [`super::abi`]. The request numbers (which
//! encode direction, type `'V'`, number and struct size) are tested against
//! the values of `<linux/videodev2.h>` on 64-bit Linux.

#![allow(missing_docs)] // one raw wrapper per kernel ioctl, named after it

use super::abi::*;
use core::ffi::c_int;

nix::ioctl_read!(vidioc_querycap, b'V', 0, Capability);
nix::ioctl_readwrite!(vidioc_enum_fmt, b'V', 2, FmtDesc);
nix::ioctl_readwrite!(vidioc_g_fmt, b'V', 4, Format);
nix::ioctl_readwrite!(vidioc_s_fmt, b'V', 5, Format);
nix::ioctl_readwrite!(vidioc_reqbufs, b'V', 8, RequestBuffers);
nix::ioctl_readwrite!(vidioc_querybuf, b'V', 9, Buffer);
nix::ioctl_readwrite!(vidioc_qbuf, b'V', 15, Buffer);
nix::ioctl_readwrite!(vidioc_dqbuf, b'V', 17, Buffer);
nix::ioctl_write_ptr!(vidioc_streamon, b'V', 18, c_int);
nix::ioctl_write_ptr!(vidioc_streamoff, b'V', 19, c_int);
nix::ioctl_readwrite!(vidioc_g_parm, b'V', 21, StreamParm);
nix::ioctl_readwrite!(vidioc_s_parm, b'V', 22, StreamParm);
nix::ioctl_readwrite!(vidioc_enuminput, b'V', 26, Input);
nix::ioctl_readwrite!(vidioc_queryctrl, b'V', 36, QueryCtrl);
nix::ioctl_read!(vidioc_g_input, b'V', 38, c_int);
nix::ioctl_readwrite!(vidioc_s_input, b'V', 39, c_int);
nix::ioctl_read!(vidioc_g_output, b'V', 46, c_int);
nix::ioctl_readwrite!(vidioc_s_output, b'V', 47, c_int);
nix::ioctl_readwrite!(vidioc_enumoutput, b'V', 48, Output);
nix::ioctl_readwrite!(vidioc_g_ext_ctrls, b'V', 71, ExtControls);
nix::ioctl_readwrite!(vidioc_s_ext_ctrls, b'V', 72, ExtControls);
nix::ioctl_readwrite!(vidioc_s_dv_timings, b'V', 87, DvTimings);
nix::ioctl_readwrite!(vidioc_g_dv_timings, b'V', 88, DvTimings);
nix::ioctl_readwrite!(vidioc_enum_dv_timings, b'V', 98, EnumDvTimings);

#[cfg(test)]
mod tests {
    use super::*;
    use core::mem::size_of;

    #[test]
    fn request_numbers_match_the_kernel_header() {
        // (request computed by nix from our structs, value from videodev2.h)
        let cases: [(u64, u64, &str); 22] = [
            (
                nix::request_code_read!(b'V', 0, size_of::<Capability>()) as u64,
                0x8068_5600,
                "QUERYCAP",
            ),
            (
                nix::request_code_readwrite!(b'V', 2, size_of::<FmtDesc>()) as u64,
                0xc040_5602,
                "ENUM_FMT",
            ),
            (
                nix::request_code_readwrite!(b'V', 4, size_of::<Format>()) as u64,
                0xc0d0_5604,
                "G_FMT",
            ),
            (
                nix::request_code_readwrite!(b'V', 5, size_of::<Format>()) as u64,
                0xc0d0_5605,
                "S_FMT",
            ),
            (
                nix::request_code_readwrite!(b'V', 8, size_of::<RequestBuffers>()) as u64,
                0xc014_5608,
                "REQBUFS",
            ),
            (
                nix::request_code_readwrite!(b'V', 9, size_of::<Buffer>()) as u64,
                0xc058_5609,
                "QUERYBUF",
            ),
            (
                nix::request_code_readwrite!(b'V', 15, size_of::<Buffer>()) as u64,
                0xc058_560f,
                "QBUF",
            ),
            (
                nix::request_code_readwrite!(b'V', 17, size_of::<Buffer>()) as u64,
                0xc058_5611,
                "DQBUF",
            ),
            (
                nix::request_code_write!(b'V', 18, size_of::<c_int>()) as u64,
                0x4004_5612,
                "STREAMON",
            ),
            (
                nix::request_code_write!(b'V', 19, size_of::<c_int>()) as u64,
                0x4004_5613,
                "STREAMOFF",
            ),
            (
                nix::request_code_readwrite!(b'V', 21, size_of::<StreamParm>()) as u64,
                0xc0cc_5615,
                "G_PARM",
            ),
            (
                nix::request_code_readwrite!(b'V', 22, size_of::<StreamParm>()) as u64,
                0xc0cc_5616,
                "S_PARM",
            ),
            (
                nix::request_code_readwrite!(b'V', 26, size_of::<Input>()) as u64,
                0xc050_561a,
                "ENUMINPUT",
            ),
            (
                nix::request_code_readwrite!(b'V', 36, size_of::<QueryCtrl>()) as u64,
                0xc044_5624,
                "QUERYCTRL",
            ),
            (
                nix::request_code_readwrite!(b'V', 39, size_of::<c_int>()) as u64,
                0xc004_5627,
                "S_INPUT",
            ),
            (
                nix::request_code_readwrite!(b'V', 47, size_of::<c_int>()) as u64,
                0xc004_562f,
                "S_OUTPUT",
            ),
            (
                nix::request_code_readwrite!(b'V', 48, size_of::<Output>()) as u64,
                0xc048_5630,
                "ENUMOUTPUT",
            ),
            (
                nix::request_code_readwrite!(b'V', 71, size_of::<ExtControls>()) as u64,
                0xc020_5647,
                "G_EXT_CTRLS",
            ),
            (
                nix::request_code_readwrite!(b'V', 72, size_of::<ExtControls>()) as u64,
                0xc020_5648,
                "S_EXT_CTRLS",
            ),
            (
                nix::request_code_readwrite!(b'V', 87, size_of::<DvTimings>()) as u64,
                0xc084_5657,
                "S_DV_TIMINGS",
            ),
            (
                nix::request_code_readwrite!(b'V', 88, size_of::<DvTimings>()) as u64,
                0xc084_5658,
                "G_DV_TIMINGS",
            ),
            (
                nix::request_code_readwrite!(b'V', 98, size_of::<EnumDvTimings>()) as u64,
                0xc094_5662,
                "ENUM_DV_TIMINGS",
            ),
        ];
        for (ours, header, name) in cases {
            assert_eq!(ours, header, "VIDIOC_{name}: {ours:#x} != {header:#x}");
        }
    }
}
