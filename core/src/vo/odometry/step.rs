//! One frame set in progress: the odometry split where its depth map is
//! needed, so that a caller can compute that map beside the tracking.
//!
//! [`super::Odometry::process`] runs a frame set in one call. A system that
//! computes its depth maps on another processor (the GPU) or thread starts
//! a frame set with [`super::Odometry::begin`] (KLT and the pose), learns
//! from [`FrameStep::keyframe_due`] whether the frame set becomes a
//! keyframe, lets the depth run while [`FrameStep::prepare_keyframe`]
//! detects the keyframe's ORB features, and hands the map to
//! [`FrameStep::finish`], which makes the landmarks and runs local BA. The
//! result is the same as `process` with the same map.

use super::odometry::{CameraFrame, OdometryScratch};
use super::{FrameReport, Odometry};
use crate::math::Se3;
use crate::vo::RigDepth;

/// A frame set that [`Odometry::begin`] has tracked and posed, to be
/// finished by [`FrameStep::finish`] (a step dropped unfinished leaves the
/// odometry without this frame set's keyframe and motion update: the next
/// frame set still tracks, from the pose found here).
#[must_use = "a frame set is complete only after FrameStep::finish"]
pub struct FrameStep<
    'o,
    const CAMS: usize,
    const T: usize,
    const M: usize,
    const K: usize,
    const O: usize,
> {
    odometry: &'o mut Odometry<CAMS, T, M, K, O>,
    report: FrameReport<CAMS>,
    T_prev: Se3,
    prepared: bool,
}

impl<'o, const CAMS: usize, const T: usize, const M: usize, const K: usize, const O: usize>
    FrameStep<'o, CAMS, T, M, K, O>
{
    /// The step of a frame set tracked into `report` from the pose `T_prev`.
    pub(super) fn new(
        odometry: &'o mut Odometry<CAMS, T, M, K, O>,
        report: FrameReport<CAMS>,
        T_prev: Se3,
    ) -> Self {
        Self {
            odometry,
            report,
            T_prev,
            prepared: false,
        }
    }

    /// This frame set becomes a keyframe: [`FrameStep::finish`] will use a
    /// depth map if given one.
    pub fn keyframe_due(&self) -> bool {
        self.report.keyframe
    }

    /// The frame set so far: its tracking state, the pose after tracking
    /// (`T_world_rig`, before the keyframe's refinements) and the tracking
    /// figures.
    pub fn report(&self) -> &FrameReport<CAMS> {
        &self.report
    }

    /// Does the keyframe work that needs no depth map (ORB features in the
    /// cells tracking left empty, snapping the tracks to their corners);
    /// nothing when the frame set is no keyframe or this ran already.
    /// `cur` must be the frames given to [`Odometry::begin`].
    pub fn prepare_keyframe<const L: usize>(
        &mut self,
        cur: &[Option<CameraFrame<'_, L>>; CAMS],
        scratch: &mut OdometryScratch<'_>,
    ) {
        if self.report.keyframe && !self.prepared {
            self.odometry
                .prepare_keyframe(cur, scratch, &mut self.report);
            self.prepared = true;
        }
    }

    /// Completes the frame set: on a keyframe, the rest of the keyframe work
    /// (landmarks from `depth`, a 360° depth map of this frame set, where
    /// given; inter-view matching; local BA); then the motion model. `cur`
    /// must be the frames given to [`Odometry::begin`]. Returns the frame
    /// set's report.
    pub fn finish<const L: usize>(
        mut self,
        cur: &[Option<CameraFrame<'_, L>>; CAMS],
        depth: Option<&dyn RigDepth>,
        scratch: &mut OdometryScratch<'_>,
    ) -> FrameReport<CAMS> {
        self.prepare_keyframe(cur, scratch);
        self.odometry.end(self.report, self.T_prev, depth, scratch)
    }
}
