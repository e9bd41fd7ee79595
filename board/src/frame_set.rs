//! Frames and frame sets: what the board hands to `host_sim` and `core`.
//! A [`Frame`] of a GREY camera is a zero-copy view into the driver's mmap
//! buffer (returned to the driver when the frame drops); other formats are
//! converted once into an owned grey buffer.

use crate::v4l2::BufferLease;
use omnislam_core::image::{ImageError, ImageView};

/// Where and when a frame was taken.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct FrameMeta {
    /// Camera index in the rig (0-based, the order of `--devices`).
    pub camera: usize,
    /// The driver's frame sequence number (restarts at 0 on STREAMON).
    pub sequence: u32,
    /// Capture timestamp, nanoseconds of `CLOCK_MONOTONIC`.
    pub timestamp_ns: u64,
    /// The trigger this frame answers (trigger sequence number), when known.
    pub trigger: Option<u64>,
}

/// Anything [`crate::sync::FrameSync`] can group: it carries a [`FrameMeta`].
pub trait Timestamped {
    /// The frame's metadata.
    fn meta(&self) -> &FrameMeta;
}

impl Timestamped for FrameMeta {
    fn meta(&self) -> &FrameMeta {
        self
    }
}

/// The pixels of a frame.
#[derive(Debug)]
enum Pixels {
    /// The driver's buffer itself (8-bit grey with a row stride).
    Mapped(BufferLease),
    /// A converted, tightly packed grey copy.
    Owned(Vec<u8>),
}

/// One camera's 8-bit grey frame.
#[derive(Debug)]
pub struct Frame {
    meta: FrameMeta,
    width: usize,
    height: usize,
    stride: usize,
    pixels: Pixels,
}

impl Frame {
    /// A frame viewing a leased GREY driver buffer (rows `stride` bytes
    /// apart) without copying. Fails when the buffer is too small.
    pub fn mapped(
        meta: FrameMeta,
        lease: BufferLease,
        width: usize,
        height: usize,
        stride: usize,
    ) -> Result<Self, ImageError> {
        ImageView::new(lease.bytes(), width, height, stride)?;
        Ok(Self {
            meta,
            width,
            height,
            stride,
            pixels: Pixels::Mapped(lease),
        })
    }

    /// A frame owning a packed `width × height` grey buffer.
    pub fn owned(
        meta: FrameMeta,
        grey: Vec<u8>,
        width: usize,
        height: usize,
    ) -> Result<Self, ImageError> {
        ImageView::packed(&grey, width, height)?;
        Ok(Self {
            meta,
            width,
            height,
            stride: width,
            pixels: Pixels::Owned(grey),
        })
    }

    /// The image (borrowing the driver buffer for zero-copy frames).
    pub fn view(&self) -> ImageView<'_> {
        let data = match &self.pixels {
            Pixels::Mapped(l) => l.bytes(),
            Pixels::Owned(v) => v.as_slice(),
        };
        // Checked in the constructors; fall back to an empty-looking 1×1
        // view rather than panic if it ever were not.
        ImageView::new(data, self.width, self.height, self.stride)
            .unwrap_or_else(|_| ImageView::packed(&[0], 1, 1).unwrap_or_else(|_| unreachable!()))
    }

    /// Where and when the frame was taken.
    pub fn meta(&self) -> &FrameMeta {
        &self.meta
    }

    /// True when the pixels are the driver's buffer (no copy was made).
    pub fn is_zero_copy(&self) -> bool {
        matches!(self.pixels, Pixels::Mapped(_))
    }

    /// Width in pixels.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Height in pixels.
    pub fn height(&self) -> usize {
        self.height
    }

    /// Sets the trigger this frame answers.
    pub fn set_trigger(&mut self, trigger: Option<u64>) {
        self.meta.trigger = trigger;
    }
}

impl Timestamped for Frame {
    fn meta(&self) -> &FrameMeta {
        &self.meta
    }
}

/// One frame per camera, all answering the same trigger (or, when synced by
/// timestamp, taken within one window). `frames()[i]` is camera `i`.
#[derive(Debug)]
pub struct FrameSet<F = Frame> {
    pub(crate) key: u64,
    pub(crate) frames: Vec<F>,
    pub(crate) skew_ns: u64,
    pub(crate) skew_ok: bool,
}

impl<F: Timestamped> FrameSet<F> {
    /// The set's trigger sequence number (by-trigger sync) or its running
    /// index (by-timestamp sync).
    pub fn key(&self) -> u64 {
        self.key
    }

    /// The frames, indexed by camera.
    pub fn frames(&self) -> &[F] {
        &self.frames
    }

    /// Camera `camera`'s frame.
    pub fn get(&self, camera: usize) -> Option<&F> {
        self.frames.get(camera)
    }

    /// Largest minus smallest timestamp in the set, nanoseconds.
    pub fn skew_ns(&self) -> u64 {
        self.skew_ns
    }

    /// False when the skew exceeded the sync's tolerance.
    pub fn skew_ok(&self) -> bool {
        self.skew_ok
    }

    /// The earliest timestamp of the set, nanoseconds of `CLOCK_MONOTONIC`.
    pub fn timestamp_ns(&self) -> u64 {
        self.frames
            .iter()
            .map(|f| f.meta().timestamp_ns)
            .min()
            .unwrap_or(0)
    }

    /// The frames, consuming the set.
    pub fn into_frames(self) -> Vec<F> {
        self.frames
    }
}
