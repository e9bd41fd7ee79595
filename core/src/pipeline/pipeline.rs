//! The pipeline's state machine.

use super::{DepthEstimator, DepthSchedule, MapIntegrator, PipelineMicros, PipelineStatus};
use crate::image::ImageView;
use crate::tsdf::DepthEncoding;
use crate::vo::odometry::{CameraFrame, FrameReport, Odometry, OdometryScratch, TrackingState};
use crate::vo::{DepthMapError, EquirectDepth, MapEncoding, RigDepth};

/// Why a frame set could not be processed (a frame set the odometry cannot
/// track is a [`TrackingState`], not an error).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum PipelineError<D, I> {
    /// The depth estimator failed.
    Depth(D),
    /// The map integrator failed.
    Map(I),
    /// The estimator lent a map whose values do not fit its grid.
    DepthMap(DepthMapError),
}

/// What one frame set did.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FrameOutcome<const CAMS: usize> {
    /// The odometry's report (pose, state, keyframe, tracking figures).
    pub report: FrameReport<CAMS>,
    /// The frame set got a depth map.
    pub depth: bool,
    /// Its depth map was given to the map.
    pub fused: bool,
    /// Time per stage.
    pub micros: PipelineMicros,
}

/// The system of a rig of `CAMS` cameras: an odometry (with the capacities
/// `T`, `M`, `K`, `O` of [`Odometry`]) and the rule that gives it depth and
/// fuses that depth.
///
/// Large (it holds the odometry): place it in a `static` or on the heap.
pub struct Pipeline<
    const CAMS: usize,
    const T: usize,
    const M: usize,
    const K: usize,
    const O: usize,
> {
    odometry: Odometry<CAMS, T, M, K, O>,
    schedule: DepthSchedule,
    clock: Option<fn() -> u64>,
    /// The pose is trusted for fusion: tracked, or the start pose before
    /// any loss (after a loss the odometry starts again from a stale pose).
    pose_trusted: bool,
    status: PipelineStatus,
}

impl<const CAMS: usize, const T: usize, const M: usize, const K: usize, const O: usize>
    Pipeline<CAMS, T, M, K, O>
{
    /// A pipeline around `odometry` asking depth on the frame sets
    /// `schedule` picks.
    pub fn new(odometry: Odometry<CAMS, T, M, K, O>, schedule: DepthSchedule) -> Self {
        let status = PipelineStatus {
            frames: 0,
            state: odometry.state(),
            T_world_rig: *odometry.pose(),
            keyframes: 0,
            tracked: 0,
            lost: 0,
            depth_maps: 0,
            fused: 0,
            map: Default::default(),
            last: PipelineMicros::default(),
            total: PipelineMicros::default(),
        };
        Self {
            odometry,
            schedule,
            clock: None,
            pose_trusted: true,
            status,
        }
    }

    /// Times each stage with `clock` (microseconds from any origin) into
    /// [`PipelineStatus::last`] and [`PipelineStatus::total`].
    pub fn with_clock(mut self, clock: fn() -> u64) -> Self {
        self.clock = Some(clock);
        self
    }

    /// The odometry (its map, window and tracks).
    pub fn odometry(&self) -> &Odometry<CAMS, T, M, K, O> {
        &self.odometry
    }

    /// Which frame sets get depth.
    pub fn schedule(&self) -> DepthSchedule {
        self.schedule
    }

    /// The state after the last frame set.
    pub fn status(&self) -> &PipelineStatus {
        &self.status
    }

    /// Processes frame set number `frame` of the run (0, 1, 2, …): `fisheye`
    /// holds the cameras' images (for the depth estimator), `prev` and
    /// `cur` their hybrid frames of the previous and of this frame set (for
    /// the odometry, as in [`Odometry::process`]). Depth maps are asked of
    /// `depth` as the schedule says, given to the odometry on keyframes and
    /// fused into `map` at the estimated pose when that pose is trusted.
    #[allow(clippy::too_many_arguments)]
    pub fn process<const L: usize, D, I>(
        &mut self,
        frame: u32,
        fisheye: &[ImageView<'_>; CAMS],
        prev: &[Option<CameraFrame<'_, L>>; CAMS],
        cur: &[Option<CameraFrame<'_, L>>; CAMS],
        depth: &mut D,
        map: &mut I,
        scratch: &mut OdometryScratch<'_>,
    ) -> Result<FrameOutcome<CAMS>, PipelineError<D::Error, I::Error>>
    where
        D: DepthEstimator<CAMS>,
        I: MapIntegrator,
    {
        let mut micros = PipelineMicros::default();
        let clock = self.clock;
        let now = || clock.map_or(0, |c| c());
        let mut requested = self.schedule.before_tracking(frame)
            || (self.schedule == DepthSchedule::Keyframes && self.odometry.keyframe_expected());
        let t = now();
        if requested {
            depth
                .request(frame, fisheye)
                .map_err(PipelineError::Depth)?;
        }
        // Time spent in the estimator's calls is time spent waiting for
        // depth (an estimator that computes in `request` waits there).
        micros.depth_wait = now().saturating_sub(t);
        let max_depth = self.odometry.params().max_landmark_depth;

        let t0 = now();
        let mut step = self.odometry.begin(prev, cur, scratch);
        let t1 = now();
        micros.tracking = t1.saturating_sub(t0);
        if !requested && self.schedule.after_tracking(step.keyframe_due()) {
            depth
                .request(frame, fisheye)
                .map_err(PipelineError::Depth)?;
            requested = true;
        }
        let t1b = now();
        micros.depth_wait += t1b.saturating_sub(t1);
        step.prepare_keyframe(cur, scratch);
        let t2 = now();
        micros.keyframe_features = t2.saturating_sub(t1b);

        let map_ref = if requested {
            Some(depth.receive(frame).map_err(PipelineError::Depth)?)
        } else {
            None
        };
        let t3 = now();
        micros.depth_wait += t3.saturating_sub(t2);
        let view = match &map_ref {
            Some(m) => Some(
                EquirectDepth::new(
                    m.grid,
                    m.values,
                    m.confidence,
                    map_encoding(m.encoding),
                    max_depth,
                )
                .map_err(PipelineError::DepthMap)?,
            ),
            None => None,
        };
        let report = step.finish(cur, view.as_ref().map(|v| v as &dyn RigDepth), scratch);
        let t4 = now();
        micros.keyframe = t4.saturating_sub(t3);

        match report.state {
            TrackingState::Tracking => self.pose_trusted = true,
            TrackingState::Lost => self.pose_trusted = false,
            TrackingState::Initializing => {}
        }
        let fused = match &map_ref {
            Some(m) if self.pose_trusted => {
                map.integrate(frame, m, &report.T_world_rig)
                    .map_err(PipelineError::Map)?;
                true
            }
            _ => false,
        };
        micros.integration = now().saturating_sub(t4);

        let s = &mut self.status;
        s.frames += 1;
        s.state = report.state;
        s.T_world_rig = report.T_world_rig;
        s.keyframes += u32::from(report.keyframe);
        s.tracked += u32::from(report.state == TrackingState::Tracking);
        s.lost += u32::from(report.state == TrackingState::Lost);
        s.depth_maps += u32::from(map_ref.is_some());
        s.fused += u32::from(fused);
        s.map = map.stats();
        s.last = micros;
        s.total.add(&micros);
        Ok(FrameOutcome {
            report,
            depth: map_ref.is_some(),
            fused,
            micros,
        })
    }
}

/// The odometry's reading of a map's encoding.
fn map_encoding(e: DepthEncoding) -> MapEncoding {
    match e {
        DepthEncoding::InverseDepthIndex(h) => MapEncoding::Index(h),
        DepthEncoding::InverseDepth => MapEncoding::InverseDepth,
    }
}
