//! One V4L2 video node opened for mmap streaming: capability query, format,
//! frame interval, input/output and DV-timing selection, buffer setup,
//! queueing and dequeueing. Controls are in `controls.rs`.

use super::abi::{self, Buffer, Capability, Format, PixFormat, RequestBuffers, StreamParm};
use super::ioctl::*;
use super::V4l2Error;
use nix::errno::Errno;
use nix::poll::{PollFd, PollFlags, PollTimeout};
use nix::sys::mman::{mmap, munmap, MapFlags, ProtFlags};
use std::ffi::c_void;
use std::num::NonZeroUsize;
use std::os::fd::{AsFd, AsRawFd, BorrowedFd, OwnedFd, RawFd};
use std::os::unix::fs::OpenOptionsExt;
use std::path::{Path, PathBuf};
use std::ptr::NonNull;
use std::sync::{Arc, Mutex};
use std::time::Duration;

/// Runs a raw V4L2 ioctl, retrying on `EINTR`, mapping failures to
/// [`V4l2Error::Ioctl`] (or [`V4l2Error::Disconnected`] on `ENODEV`).
pub(crate) fn xioctl<T>(
    op: &'static str,
    fd: RawFd,
    arg: &mut T,
    f: unsafe fn(i32, *mut T) -> nix::Result<i32>,
) -> Result<(), V4l2Error> {
    loop {
        // SAFETY: `arg` is a valid, exclusively borrowed struct of the type the
        // request was generated for (the macros encode its size).
        match unsafe { f(fd, arg as *mut T) } {
            Ok(_) => return Ok(()),
            Err(Errno::EINTR) => continue,
            Err(Errno::ENODEV) => return Err(V4l2Error::Disconnected),
            Err(errno) => return Err(V4l2Error::Ioctl { op, errno }),
        }
    }
}

/// What `VIDIOC_QUERYCAP` says about a node.
#[derive(Clone, Debug)]
pub struct DeviceInfo {
    /// Driver name (e.g. `vivid`).
    pub driver: String,
    /// Card name.
    pub card: String,
    /// Bus information (e.g. `platform:vivid-000`).
    pub bus_info: String,
    /// The node's `V4L2_CAP_*` capabilities (`device_caps`).
    pub caps: u32,
}

/// One pixel format a node offers (`VIDIOC_ENUM_FMT`).
#[derive(Clone, Debug)]
pub struct FormatDesc {
    /// FourCC code.
    pub fourcc: u32,
    /// Driver's description.
    pub description: String,
}

/// A video input or output of a node (`VIDIOC_ENUMINPUT`/`ENUMOUTPUT`).
#[derive(Clone, Debug)]
pub struct Port {
    /// Index to pass to `set_input`/`set_output`.
    pub index: u32,
    /// Name (e.g. `HDMI 0`).
    pub name: String,
    /// `V4L2_INPUT_TYPE_*` / `V4L2_OUTPUT_TYPE_*`.
    pub kind: u32,
}

/// A buffer the driver handed back (`VIDIOC_DQBUF`).
#[derive(Clone, Copy, Debug)]
pub struct Dequeued {
    /// Buffer index.
    pub index: u32,
    /// Bytes of valid data.
    pub bytes_used: usize,
    /// The driver's frame sequence number (gaps mean dropped frames).
    pub sequence: u32,
    /// Timestamp, nanoseconds of `CLOCK_MONOTONIC` (V4L2's timestamp clock).
    pub timestamp_ns: u64,
    /// `V4L2_BUF_FLAG_*`.
    pub flags: u32,
}

impl Dequeued {
    /// The driver flagged this buffer's data as corrupt (`V4L2_BUF_FLAG_ERROR`).
    pub fn is_error(&self) -> bool {
        self.flags & abi::BUF_FLAG_ERROR != 0
    }
}

/// One mmap'ed driver buffer; unmapped when the last holder drops it. The
/// mapping stays valid after the node is closed (the kernel keeps the
/// memory alive while it is mapped).
pub struct Mapping {
    ptr: NonNull<c_void>,
    len: usize,
}

// SAFETY: the mapping is plain shared memory owned by this value; access is
// through `&[u8]` (shared) or `&mut [u8]` behind `&mut Device`.
unsafe impl Send for Mapping {}
// SAFETY: as above.
unsafe impl Sync for Mapping {}

impl Mapping {
    /// The whole mapped buffer.
    pub fn bytes(&self) -> &[u8] {
        // SAFETY: `ptr` maps `len` readable bytes for the life of `self`.
        unsafe { std::slice::from_raw_parts(self.ptr.as_ptr().cast::<u8>(), self.len) }
    }

    /// Length in bytes.
    pub fn len(&self) -> usize {
        self.len
    }

    /// True for a zero-length mapping (never made by [`Device`]).
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }
}

impl Drop for Mapping {
    fn drop(&mut self) {
        // SAFETY: `ptr`/`len` came from a successful mmap and are unmapped once.
        let _ = unsafe { munmap(self.ptr, self.len) };
    }
}

/// A dequeued capture buffer lent out without copying; on drop its index
/// goes back to the device, which queues it again at the next
/// [`Device::recycle`].
pub struct BufferLease {
    map: Arc<Mapping>,
    index: u32,
    len: usize,
    returns: Arc<Mutex<Vec<u32>>>,
}

impl BufferLease {
    /// The valid bytes of the buffer.
    pub fn bytes(&self) -> &[u8] {
        let all = self.map.bytes();
        &all[..self.len.min(all.len())]
    }
}

impl Drop for BufferLease {
    fn drop(&mut self) {
        if let Ok(mut r) = self.returns.lock() {
            r.push(self.index);
        }
    }
}

impl core::fmt::Debug for BufferLease {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(f, "BufferLease(#{}, {} B)", self.index, self.len)
    }
}

/// Where a buffer currently is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum BufState {
    /// With the application (never queued, or dequeued and not lent).
    User,
    /// Queued to the driver.
    Queued,
    /// Lent out as a [`BufferLease`].
    Lent,
}

/// A V4L2 node opened for single-planar mmap streaming (capture or output).
pub struct Device {
    fd: OwnedFd,
    path: PathBuf,
    info: DeviceInfo,
    buf_type: u32,
    buffers: Vec<Arc<Mapping>>,
    state: Vec<BufState>,
    returns: Arc<Mutex<Vec<u32>>>,
    streaming: bool,
}

impl Device {
    /// Opens `path` (non-blocking) and checks that it streams video capture
    /// or output; a node that can do both is used for capture.
    pub fn open(path: &Path) -> Result<Self, V4l2Error> {
        let file = std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .custom_flags(nix::libc::O_NONBLOCK | nix::libc::O_CLOEXEC)
            .open(path)
            .map_err(|e| V4l2Error::Open {
                path: path.to_path_buf(),
                source: e,
            })?;
        let fd: OwnedFd = file.into();
        let mut cap = Capability::default();
        xioctl("QUERYCAP", fd.as_raw_fd(), &mut cap, vidioc_querycap)?;
        let caps = if cap.capabilities & abi::CAP_DEVICE_CAPS != 0 {
            cap.device_caps
        } else {
            cap.capabilities
        };
        let buf_type = if caps & abi::CAP_VIDEO_CAPTURE != 0 {
            abi::BUF_TYPE_VIDEO_CAPTURE
        } else if caps & abi::CAP_VIDEO_OUTPUT != 0 {
            abi::BUF_TYPE_VIDEO_OUTPUT
        } else {
            return Err(V4l2Error::NotVideo(path.to_path_buf()));
        };
        if caps & abi::CAP_STREAMING == 0 {
            return Err(V4l2Error::NoStreaming(path.to_path_buf()));
        }
        let info = DeviceInfo {
            driver: abi::c_str(&cap.driver).to_string(),
            card: abi::c_str(&cap.card).to_string(),
            bus_info: abi::c_str(&cap.bus_info).to_string(),
            caps,
        };
        Ok(Self {
            fd,
            path: path.to_path_buf(),
            info,
            buf_type,
            buffers: Vec::new(),
            state: Vec::new(),
            returns: Arc::new(Mutex::new(Vec::new())),
            streaming: false,
        })
    }

    /// The node's path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// What `QUERYCAP` reported.
    pub fn info(&self) -> &DeviceInfo {
        &self.info
    }

    /// True for an output (display) node, false for capture.
    pub fn is_output(&self) -> bool {
        self.buf_type == abi::BUF_TYPE_VIDEO_OUTPUT
    }

    pub(crate) fn raw(&self) -> RawFd {
        self.fd.as_raw_fd()
    }

    /// The open file descriptor (for `poll`, or for tests that need to
    /// break the node under a running capture loop).
    pub fn fd(&self) -> BorrowedFd<'_> {
        self.fd.as_fd()
    }

    /// Replaces the node's file descriptor in place by a duplicate of
    /// `other` (`dup2`): the node is closed under its user, as when a
    /// device is yanked. For fault-injection tests.
    pub fn clobber_fd_with(&mut self, other: BorrowedFd<'_>) -> Result<(), V4l2Error> {
        nix::unistd::dup2(other, &mut self.fd)
            .map_err(|errno| V4l2Error::Ioctl { op: "dup2", errno })
    }

    /// The pixel formats the node offers (`VIDIOC_ENUM_FMT`).
    pub fn formats(&self) -> Result<Vec<FormatDesc>, V4l2Error> {
        let mut out = Vec::new();
        for index in 0..256 {
            let mut d = abi::FmtDesc {
                index,
                type_: self.buf_type,
                ..Default::default()
            };
            match xioctl("ENUM_FMT", self.raw(), &mut d, vidioc_enum_fmt) {
                Ok(()) => out.push(FormatDesc {
                    fourcc: d.pixelformat,
                    description: abi::c_str(&d.description).to_string(),
                }),
                Err(V4l2Error::Ioctl {
                    errno: Errno::EINVAL,
                    ..
                }) => break,
                Err(e) => return Err(e),
            }
        }
        Ok(out)
    }

    /// The current format (`VIDIOC_G_FMT`).
    pub fn format(&self) -> Result<PixFormat, V4l2Error> {
        let mut f = Format::new(self.buf_type);
        xioctl("G_FMT", self.raw(), &mut f, vidioc_g_fmt)?;
        // SAFETY: for single-planar capture/output types the driver fills `pix`.
        Ok(unsafe { f.fmt.pix })
    }

    /// Asks for `width × height` pixels in `fourcc`, progressive
    /// (`VIDIOC_S_FMT`); returns what the driver chose, which may differ in
    /// size. A different FourCC is an error.
    pub fn set_format(
        &mut self,
        width: u32,
        height: u32,
        fourcc: u32,
    ) -> Result<PixFormat, V4l2Error> {
        let mut f = Format::new(self.buf_type);
        f.fmt.pix = PixFormat {
            width,
            height,
            pixelformat: fourcc,
            field: abi::FIELD_NONE,
            ..Default::default()
        };
        xioctl("S_FMT", self.raw(), &mut f, vidioc_s_fmt)?;
        // SAFETY: as in `format`.
        let pix = unsafe { f.fmt.pix };
        if pix.pixelformat != fourcc {
            return Err(V4l2Error::UnsupportedFormat(fourcc));
        }
        Ok(pix)
    }

    /// The frame interval (`VIDIOC_G_PARM`), or `None` when the node does not
    /// let it be set.
    pub fn frame_interval(&self) -> Result<Option<abi::Fract>, V4l2Error> {
        let mut p = StreamParm {
            type_: self.buf_type,
            parm: abi::StreamParmUnion { raw_data: [0; 200] },
        };
        xioctl("G_PARM", self.raw(), &mut p, vidioc_g_parm)?;
        // SAFETY: capture and output parms share this layout.
        let c = unsafe { p.parm.capture };
        Ok((c.capability & abi::CAP_TIMEPERFRAME != 0).then_some(c.timeperframe))
    }

    /// Sets the frame rate to `fps_num / fps_den` frames per second
    /// (`VIDIOC_S_PARM`); returns the frame interval (seconds, as a fraction)
    /// the driver chose, or `None` when the node's rate is not settable (e.g.
    /// an HDMI input, whose rate follows its timings).
    pub fn set_frame_rate(
        &mut self,
        fps_num: u32,
        fps_den: u32,
    ) -> Result<Option<abi::Fract>, V4l2Error> {
        if self.frame_interval()?.is_none() {
            return Ok(None);
        }
        let mut p = StreamParm {
            type_: self.buf_type,
            parm: abi::StreamParmUnion { raw_data: [0; 200] },
        };
        p.parm.capture = abi::CaptureParm {
            timeperframe: abi::Fract {
                numerator: fps_den,
                denominator: fps_num,
            },
            ..Default::default()
        };
        xioctl("S_PARM", self.raw(), &mut p, vidioc_s_parm)?;
        // SAFETY: as in `frame_interval`.
        Ok(Some(unsafe { p.parm.capture.timeperframe }))
    }

    /// The node's video inputs (capture) or outputs (output).
    pub fn ports(&self) -> Result<Vec<Port>, V4l2Error> {
        let mut out = Vec::new();
        for index in 0..64 {
            let r = if self.is_output() {
                let mut o = abi::Output {
                    index,
                    ..Default::default()
                };
                xioctl("ENUMOUTPUT", self.raw(), &mut o, vidioc_enumoutput).map(|()| Port {
                    index,
                    name: abi::c_str(&o.name).to_string(),
                    kind: o.type_,
                })
            } else {
                let mut i = abi::Input {
                    index,
                    ..Default::default()
                };
                xioctl("ENUMINPUT", self.raw(), &mut i, vidioc_enuminput).map(|()| Port {
                    index,
                    name: abi::c_str(&i.name).to_string(),
                    kind: i.type_,
                })
            };
            match r {
                Ok(p) => out.push(p),
                Err(V4l2Error::Ioctl {
                    errno: Errno::EINVAL,
                    ..
                }) => break,
                Err(e) => return Err(e),
            }
        }
        Ok(out)
    }

    /// Selects input (capture) or output (output) `index`.
    pub fn select_port(&mut self, index: u32) -> Result<(), V4l2Error> {
        let mut i = index as i32;
        if self.is_output() {
            xioctl("S_OUTPUT", self.raw(), &mut i, vidioc_s_output)
        } else {
            xioctl("S_INPUT", self.raw(), &mut i, vidioc_s_input)
        }
    }

    /// Selects the first input/output whose name contains `name`
    /// (case-insensitive); returns its index.
    pub fn select_port_by_name(&mut self, name: &str) -> Result<u32, V4l2Error> {
        let want = name.to_ascii_lowercase();
        let port = self
            .ports()?
            .into_iter()
            .find(|p| p.name.to_ascii_lowercase().contains(&want))
            .ok_or_else(|| V4l2Error::NoSuchPort(name.to_string()))?;
        self.select_port(port.index)?;
        Ok(port.index)
    }

    /// The DV timings the current (digital) input/output supports.
    pub fn dv_timings(&self) -> Result<Vec<abi::DvTimings>, V4l2Error> {
        let mut out = Vec::new();
        for index in 0..1024 {
            let mut e = abi::EnumDvTimings {
                index,
                pad: 0,
                reserved: [0; 2],
                timings: abi::DvTimings {
                    type_: 0,
                    bt: [0; 128],
                },
            };
            match xioctl(
                "ENUM_DV_TIMINGS",
                self.raw(),
                &mut e,
                vidioc_enum_dv_timings,
            ) {
                Ok(()) => out.push(e.timings),
                Err(V4l2Error::Ioctl {
                    errno: Errno::EINVAL | Errno::ENODATA | Errno::ENOTTY,
                    ..
                }) => break,
                Err(e) => return Err(e),
            }
        }
        Ok(out)
    }

    /// Sets the DV timings of the current input/output.
    pub fn set_dv_timings(&mut self, timings: &abi::DvTimings) -> Result<(), V4l2Error> {
        let mut t = *timings;
        xioctl("S_DV_TIMINGS", self.raw(), &mut t, vidioc_s_dv_timings)
    }

    /// Requests `count` mmap buffers (the driver may give a different
    /// number, returned) and maps them. Replaces earlier buffers.
    pub fn request_buffers(&mut self, count: u32) -> Result<usize, V4l2Error> {
        self.buffers.clear();
        self.state.clear();
        let mut rb = RequestBuffers {
            count,
            type_: self.buf_type,
            memory: abi::MEMORY_MMAP,
            ..Default::default()
        };
        xioctl("REQBUFS", self.raw(), &mut rb, vidioc_reqbufs)?;
        if rb.count == 0 {
            return Err(V4l2Error::NoBuffers);
        }
        for index in 0..rb.count {
            let mut b = Buffer::new(self.buf_type, index);
            xioctl("QUERYBUF", self.raw(), &mut b, vidioc_querybuf)?;
            let len = NonZeroUsize::new(b.length as usize).ok_or(V4l2Error::NoBuffers)?;
            // SAFETY: `offset` of an mmap buffer is a cookie for this fd.
            let offset = unsafe { b.m.offset };
            // SAFETY: a fresh shared mapping of the driver's buffer; nothing
            // else aliases it in this process.
            let ptr = unsafe {
                mmap(
                    None,
                    len,
                    ProtFlags::PROT_READ | ProtFlags::PROT_WRITE,
                    MapFlags::MAP_SHARED,
                    &self.fd,
                    offset as nix::libc::off_t,
                )
            }
            .map_err(|errno| V4l2Error::Ioctl { op: "mmap", errno })?;
            self.buffers.push(Arc::new(Mapping {
                ptr,
                len: len.get(),
            }));
            self.state.push(BufState::User);
        }
        Ok(self.buffers.len())
    }

    /// Number of mapped buffers.
    pub fn buffer_count(&self) -> usize {
        self.buffers.len()
    }

    /// Queues buffer `index` (`VIDIOC_QBUF`); for output nodes `bytes_used`
    /// says how much of it holds the frame.
    pub fn queue(&mut self, index: u32, bytes_used: usize) -> Result<(), V4l2Error> {
        let i = index as usize;
        match self.state.get(i) {
            Some(BufState::User) => {}
            _ => return Err(V4l2Error::BadBuffer(index)),
        }
        let mut b = Buffer::new(self.buf_type, index);
        b.bytesused = bytes_used as u32;
        b.field = abi::FIELD_NONE;
        xioctl("QBUF", self.raw(), &mut b, vidioc_qbuf)?;
        self.state[i] = BufState::Queued;
        Ok(())
    }

    /// Queues every buffer the application holds (capture start-up).
    pub fn queue_all(&mut self) -> Result<(), V4l2Error> {
        for i in 0..self.state.len() {
            if self.state[i] == BufState::User {
                self.queue(i as u32, 0)?;
            }
        }
        Ok(())
    }

    /// Queues again the capture buffers whose leases were dropped.
    pub fn recycle(&mut self) -> Result<(), V4l2Error> {
        let back: Vec<u32> = match self.returns.lock() {
            Ok(mut r) => r.drain(..).collect(),
            Err(_) => Vec::new(),
        };
        for index in back {
            if let Some(s @ BufState::Lent) = self.state.get_mut(index as usize) {
                *s = BufState::User;
                if self.streaming {
                    self.queue(index, 0)?;
                }
            }
        }
        Ok(())
    }

    /// Starts streaming; capture nodes first queue all their free buffers.
    pub fn stream_on(&mut self) -> Result<(), V4l2Error> {
        if !self.is_output() {
            self.recycle()?;
            self.queue_all()?;
        }
        let mut t = self.buf_type as i32;
        // SAFETY: STREAMON takes a pointer to the buffer type.
        loop {
            match unsafe { vidioc_streamon(self.raw(), &mut t as *const i32) } {
                Ok(_) => break,
                Err(Errno::EINTR) => continue,
                Err(Errno::ENODEV) => return Err(V4l2Error::Disconnected),
                Err(errno) => {
                    return Err(V4l2Error::Ioctl {
                        op: "STREAMON",
                        errno,
                    })
                }
            }
        }
        self.streaming = true;
        Ok(())
    }

    /// Stops streaming; every queued buffer returns to the application.
    pub fn stream_off(&mut self) -> Result<(), V4l2Error> {
        let t = self.buf_type as i32;
        // SAFETY: STREAMOFF takes a pointer to the buffer type.
        let r = unsafe { vidioc_streamoff(self.raw(), &t as *const i32) };
        self.streaming = false;
        for s in &mut self.state {
            if *s == BufState::Queued {
                *s = BufState::User;
            }
        }
        match r {
            Ok(_) => Ok(()),
            Err(Errno::ENODEV) => Err(V4l2Error::Disconnected),
            Err(errno) => Err(V4l2Error::Ioctl {
                op: "STREAMOFF",
                errno,
            }),
        }
    }

    /// True between `stream_on` and `stream_off`.
    pub fn is_streaming(&self) -> bool {
        self.streaming
    }

    /// Waits up to `timeout` for a buffer to be ready for `dequeue`; `false`
    /// on timeout. An error condition on the node (`POLLERR`, `POLLHUP`,
    /// `POLLNVAL`) is an error.
    pub fn wait(&self, timeout: Duration) -> Result<bool, V4l2Error> {
        let want = if self.is_output() {
            PollFlags::POLLOUT
        } else {
            PollFlags::POLLIN
        };
        let mut fds = [PollFd::new(self.fd.as_fd(), want)];
        let ms = PollTimeout::try_from(timeout).unwrap_or(PollTimeout::MAX);
        match nix::poll::poll(&mut fds, ms) {
            Ok(0) | Err(Errno::EINTR) => Ok(false),
            Ok(_) => {
                let ev = fds[0].revents().unwrap_or(PollFlags::empty());
                if ev.intersects(PollFlags::POLLERR | PollFlags::POLLHUP | PollFlags::POLLNVAL) {
                    Err(V4l2Error::PollError(ev.bits()))
                } else {
                    Ok(ev.intersects(want))
                }
            }
            Err(errno) => Err(V4l2Error::Ioctl { op: "poll", errno }),
        }
    }

    /// Takes a finished buffer from the driver (`VIDIOC_DQBUF`), or `None`
    /// when none is ready. The buffer stays with the application until it
    /// is queued again (or, via [`Device::lease`], until its lease drops).
    pub fn dequeue(&mut self) -> Result<Option<Dequeued>, V4l2Error> {
        let mut b = Buffer::new(self.buf_type, 0);
        match xioctl("DQBUF", self.raw(), &mut b, vidioc_dqbuf) {
            Ok(()) => {}
            Err(V4l2Error::Ioctl {
                errno: Errno::EAGAIN,
                ..
            }) => return Ok(None),
            Err(e) => return Err(e),
        }
        let i = b.index as usize;
        if i >= self.state.len() {
            return Err(V4l2Error::BadBuffer(b.index));
        }
        self.state[i] = BufState::User;
        let ts = b.timestamp;
        let timestamp_ns =
            (ts.tv_sec.max(0) as u64) * 1_000_000_000 + (ts.tv_usec.max(0) as u64) * 1000;
        Ok(Some(Dequeued {
            index: b.index,
            bytes_used: b.bytesused as usize,
            sequence: b.sequence,
            timestamp_ns,
            flags: b.flags,
        }))
    }

    /// A buffer the application holds (never queued, or dequeued), for
    /// reading a captured frame or writing one to output.
    pub fn buffer_mut(&mut self, index: u32) -> Result<&mut [u8], V4l2Error> {
        let i = index as usize;
        match (self.state.get(i), self.buffers.get(i)) {
            (Some(BufState::User), Some(m)) => {
                // SAFETY: the buffer is neither queued nor lent, and `&mut self`
                // makes this the only access to it.
                Ok(unsafe { std::slice::from_raw_parts_mut(m.ptr.as_ptr().cast::<u8>(), m.len) })
            }
            _ => Err(V4l2Error::BadBuffer(index)),
        }
    }

    /// Read access to a buffer the application holds.
    pub fn buffer(&self, index: u32) -> Result<&[u8], V4l2Error> {
        let i = index as usize;
        match (self.state.get(i), self.buffers.get(i)) {
            (Some(BufState::User), Some(m)) => Ok(m.bytes()),
            _ => Err(V4l2Error::BadBuffer(index)),
        }
    }

    /// An index of a buffer the application holds and may fill (output).
    pub fn free_buffer(&self) -> Option<u32> {
        self.state
            .iter()
            .position(|s| *s == BufState::User)
            .map(|i| i as u32)
    }

    /// Lends a dequeued capture buffer out without copying.
    pub fn lease(&mut self, d: &Dequeued) -> Result<BufferLease, V4l2Error> {
        let i = d.index as usize;
        match (self.state.get(i), self.buffers.get(i)) {
            (Some(BufState::User), Some(m)) => {
                let lease = BufferLease {
                    map: Arc::clone(m),
                    index: d.index,
                    len: d.bytes_used.min(m.len),
                    returns: Arc::clone(&self.returns),
                };
                self.state[i] = BufState::Lent;
                Ok(lease)
            }
            _ => Err(V4l2Error::BadBuffer(d.index)),
        }
    }
}

impl Drop for Device {
    fn drop(&mut self) {
        if self.streaming {
            let _ = self.stream_off();
        }
    }
}

impl core::fmt::Debug for Device {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Device")
            .field("path", &self.path)
            .field("card", &self.info.card)
            .field("output", &self.is_output())
            .field("buffers", &self.buffers.len())
            .field("streaming", &self.streaming)
            .finish()
    }
}
