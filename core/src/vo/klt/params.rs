//! The knobs of the pyramidal Lucas–Kanade tracker and their checks.

use super::KltError;

/// Largest window side [`KltParams::window`] may take: the tracker's scratch
/// ([`super::KltTracker`]) holds patches of this size.
pub const MAX_WINDOW: usize = 31;

/// Parameters of [`super::KltTracker`]; [`KltParams::default`] gives
/// OpenCV's `calcOpticalFlowPyrLK` settings (21 × 21, 4 levels, 30
/// iterations or 0.01 px, minimum eigenvalue 1e-4 in OpenCV's scale) with a
/// 0.5 px forward–backward check (two levels) and a photometric check.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct KltParams {
    /// Side of the square integration window in pixels (odd, 3 … [`MAX_WINDOW`]),
    /// the same at every level.
    pub window: usize,
    /// Pyramid levels used, finest (0) to coarsest (`levels − 1`), each half
    /// the size of the one before; both pyramids must hold at least this many.
    /// Motion up to about `window/2 · 2^(levels−1)` pixels is found without
    /// a guess.
    pub levels: usize,
    /// Most Gauss–Newton iterations per level.
    pub max_iterations: u32,
    /// A level's iteration stops when the step is at most this long (pixels
    /// of that level).
    pub epsilon: f32,
    /// Smallest accepted minimum eigenvalue of the window's mean gradient
    /// matrix `(1/N) Σ ∇I ∇Iᵀ`, gradients in grey levels per pixel:
    /// `(grey/px)²`. Below it, at level 0, the point is
    /// [`super::TrackStatus::LowTexture`]; at coarser levels the level is
    /// skipped. OpenCV's `minEigThreshold` 1e-4 is 0.1024 here (OpenCV's
    /// gradients are 32× and its sums 2⁻²⁰×).
    pub min_eigenvalue: f32,
    /// Forward–backward check: the tracked point is tracked back into the
    /// previous image and rejected when it returns farther than this from
    /// where it started (pixels of level 0). `None` skips the backward pass
    /// (half the work).
    pub fb_threshold: Option<f32>,
    /// Levels of the backward pass (at most [`KltParams::levels`]). It
    /// starts at the point's start and only has to confirm it, so fewer
    /// levels than the forward pass suffice (VINS-Fusion's flow-back uses 2).
    pub fb_levels: usize,
    /// Photometric check: rejected when the mean absolute difference between
    /// the window in the previous image and in the next image at the tracked
    /// position exceeds this (grey levels). `None` skips it.
    pub max_error: Option<f32>,
    /// With a mask: smallest fraction (0 … 1) of the window's pixels that
    /// must lie on valid (non-zero mask) pixels of both images, else
    /// [`super::TrackStatus::Masked`].
    pub min_valid_fraction: f32,
}

impl Default for KltParams {
    fn default() -> Self {
        Self {
            window: 21,
            levels: 4,
            max_iterations: 30,
            epsilon: 0.01,
            min_eigenvalue: 0.1024,
            fb_threshold: Some(0.5),
            fb_levels: 2,
            max_error: Some(25.0),
            min_valid_fraction: 0.5,
        }
    }
}

impl KltParams {
    /// Checks every field; the first bad one is the error.
    pub fn validate(&self) -> Result<(), KltError> {
        if self.window < 3 || self.window > MAX_WINDOW || self.window % 2 == 0 {
            return Err(KltError::BadWindow {
                window: self.window,
            });
        }
        if self.levels == 0 {
            return Err(KltError::BadParameter("levels"));
        }
        if self.fb_levels == 0 {
            return Err(KltError::BadParameter("fb_levels"));
        }
        if self.max_iterations == 0 {
            return Err(KltError::BadParameter("max_iterations"));
        }
        if !(self.epsilon > 0.0) || !self.epsilon.is_finite() {
            return Err(KltError::BadParameter("epsilon"));
        }
        if !(self.min_eigenvalue >= 0.0) || !self.min_eigenvalue.is_finite() {
            return Err(KltError::BadParameter("min_eigenvalue"));
        }
        if let Some(t) = self.fb_threshold {
            if !(t >= 0.0) {
                return Err(KltError::BadParameter("fb_threshold"));
            }
        }
        if let Some(e) = self.max_error {
            if !(e >= 0.0) {
                return Err(KltError::BadParameter("max_error"));
            }
        }
        if !(0.0..=1.0).contains(&self.min_valid_fraction) {
            return Err(KltError::BadParameter("min_valid_fraction"));
        }
        Ok(())
    }
}
