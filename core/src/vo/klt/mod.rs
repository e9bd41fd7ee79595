//! Pyramidal Lucas–Kanade (KLT) tracking of features between consecutive
//! frames of one camera, as in Bouguet's pyramidal implementation (OpenCV's
//! `calcOpticalFlowPyrLK`), with a forward–backward check and a photometric
//! check.
//!
//! The images are the cameras' hybrid-projection images (8-bit grey) with
//! an optional validity mask (0 = no image), summarised once per camera as
//! a [`KltMask`]. Each frame's octave
//! [`crate::image::Pyramid`] (factor 2) is built once by the caller and
//! serves as `next` for one call and `prev` for the following one
//! ([`crate::image::Pyramid::from_storage`] views a buffer a pyramid was
//! built into).
//! Positions are `[col, row]` pixels of level 0 (centres on integers).
//!
//! ```text
//! per camera, once:   KltMask::build(mask, &mut summary)
//! per frame t:        Pyramid::build(img_t, 2.0, L, &mut store[t % 2])      (then dropped)
//!                     prev = Pyramid::from_storage(img_{t−1}, 2.0, L, &store[(t+1) % 2])
//!                     next = Pyramid::from_storage(img_t, 2.0, L, &store[t % 2])
//!                     tracker.track(prev.levels(), next.levels(), Some(&mask), &points,
//!                                   Some(&predicted), &mut out)
//! ```

mod mask;
mod params;
mod patch;
mod status;
mod tracker;

#[cfg(test)]
mod tests;

pub use mask::{KltMask, MASK_BLOCK};
pub use params::{KltParams, MAX_WINDOW};
pub use status::{KltError, TrackStatus, TrackedPoint};
pub use tracker::{KltTracker, MIN_WARP_SCALE};
