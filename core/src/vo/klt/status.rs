//! What the tracker says about each point, and why a whole call can fail.

/// Outcome of tracking one point.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum TrackStatus {
    /// Found; `position` is its place in the next image.
    Tracked,
    /// The level-0 window at the start or at the tracked place does not lie
    /// wholly inside the image (or the point or its guess is not finite).
    OutOfImage,
    /// The start or the tracked place is on a masked pixel (mask 0), or too
    /// few window pixels are valid ([`super::KltParams::min_valid_fraction`]).
    Masked,
    /// The window's gradients are too weak or one-dimensional (minimum
    /// eigenvalue below [`super::KltParams::min_eigenvalue`] at level 0).
    LowTexture,
    /// The iteration did not settle within
    /// [`super::KltParams::max_iterations`] at level 0, or left the numbers.
    Diverged,
    /// Tracked back into the previous image, the point did not return within
    /// [`super::KltParams::fb_threshold`] of where it started.
    ForwardBackwardFailed,
    /// The windows differ by more than [`super::KltParams::max_error`] grey
    /// levels on average (occlusion, a change of appearance).
    PhotometricMismatch,
}

/// One point's result.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct TrackedPoint {
    /// Position `[col, row]` in the next image (level-0 pixels, centres on
    /// integers); the last estimate when not tracked (the start when none).
    pub position: [f32; 2],
    /// What happened.
    pub status: TrackStatus,
    /// Mean absolute difference between the two windows (grey levels) at the
    /// tracked place; `f32::INFINITY` when not computed.
    pub error: f32,
    /// Distance (pixels) between the start and the point tracked back; `0`
    /// without the check, `f32::INFINITY` when the backward pass failed.
    pub fb_distance: f32,
}

impl TrackedPoint {
    /// A result that did not get past the first check.
    pub(crate) fn rejected(position: [f32; 2], status: TrackStatus) -> Self {
        Self {
            position,
            status,
            error: f32::INFINITY,
            fb_distance: f32::INFINITY,
        }
    }
}

/// Why [`super::KltTracker`] refused a request (nothing was tracked).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum KltError {
    /// The window is even, below 3 or above [`super::MAX_WINDOW`].
    BadWindow {
        /// The side asked for.
        window: usize,
    },
    /// A parameter is out of its range (the field's name).
    BadParameter(&'static str),
    /// A pyramid has fewer levels than [`super::KltParams::levels`].
    TooFewLevels {
        /// Levels needed.
        needed: usize,
        /// Levels the pyramid holds.
        got: usize,
    },
    /// The two pyramids differ in size at some level.
    SizeMismatch {
        /// The first level that differs.
        level: usize,
    },
    /// The mask is not the size of level 0.
    MaskSizeMismatch,
    /// [`super::KltMask::build`] was lent too little storage.
    MaskStorageTooSmall {
        /// Values needed.
        needed: usize,
        /// Values given.
        got: usize,
    },
    /// The guesses are not one per point.
    GuessCountMismatch {
        /// Points.
        points: usize,
        /// Guesses.
        guesses: usize,
    },
    /// The warps are not one per point.
    WarpCountMismatch {
        /// Points.
        points: usize,
        /// Warps.
        warps: usize,
    },
    /// The output slice is shorter than the points.
    OutputTooShort {
        /// Slots needed (one per point).
        needed: usize,
        /// Slots given.
        got: usize,
    },
}
