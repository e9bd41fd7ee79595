//! The odometry's state machine: one call per frame set.
//!
//! For each frame set ([`Odometry::process`]):
//! 1. **Track**: every feature is followed by pyramidal KLT from the previous
//!    hybrid image of its camera, starting from where the constant-velocity
//!    prediction of the pose puts its landmark (or, without one, its ray at
//!    infinity); forward–backward failures are dropped. When most tracks
//!    with a landmark fail (a turn the prediction did not foresee), their
//!    descriptors matched to fresh ORB features give a pose to track again
//!    from (`recovery.rs`).
//! 2. **Pose**: the tracked features with landmarks are 2D–3D
//!    correspondences of all cameras; multi-view P3P RANSAC finds the pose and
//!    its inliers, pose-only BA refines it. Too few inliers is a loss: the
//!    pose stays where it was, the map is dropped and made again from there,
//!    so the trajectory has no hole.
//! 3. **Keyframe** (by [`super::KeyframePolicy`]): ORB features fill the
//!    occupancy cells that tracking left empty; features without a landmark
//!    get one — from the depth map where there is one (ROVO+), else from an
//!    inter-view match with the neighbouring camera (epipolar search and
//!    triangulation), else along their own KLT track once it has parallax;
//!    the keyframe joins the window and local BA refines the window.

use super::interview::best_match;
use super::step::FrameStep;
use super::warp::{is_negligible, predicted_warp};
use super::{
    match_along_epipolar, match_by_point, FrameReport, Keyframe, KeyframeObservation, LandmarkId,
    LandmarkOrigin, Landmarks, OdometryParams, StageMicros, Track, TrackingState, ViewRays,
};
use crate::image::Pyramid;
use crate::math::{Rng, Se3};
use crate::vo::hybrid::HybridProjection;
use crate::vo::klt::{KltError, KltMask, KltTracker, TrackStatus, TrackedPoint};
use crate::vo::local_ba::{
    extrinsics_scratch_len, local_bundle_adjustment, refine_extrinsics, scratch_len, BaKeyframe,
    BaLandmark, BaObservation, ExtrinsicsWindow, LocalBaOptions, LocalBaProblem,
};
use crate::vo::orb::{Keypoint, OrbExtractor};
use crate::vo::{
    angular_error, point_from_rig_depth, ransac_rig_pose, refine_rig_pose, Correspondence,
    RigDepth, Triangulated,
};
use nalgebra::{Matrix6, Vector3};

/// One camera's image of a frame set, as the odometry reads it: the pyramid
/// of its hybrid image (factor 2, at least the KLT's levels) and the hybrid
/// image's validity mask (0 = no image there), summarised once per camera
/// for KLT.
#[derive(Clone, Debug)]
pub struct CameraFrame<'a, const L: usize> {
    /// Pyramid of the hybrid image.
    pub pyramid: Pyramid<'a, L>,
    /// Validity mask of level 0.
    pub mask: Option<&'a KltMask<'a>>,
}

/// Why the odometry could not be set up or run a frame set at all (a bad
/// frame set is a state, not an error: see [`TrackingState`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum OdometryError {
    /// The KLT parameters are invalid.
    Klt(KltError),
    /// The caller's scratch for local BA is shorter than
    /// [`OdometryScratch::required`] says.
    ScratchTooShort,
}

/// Memory the caller lends to every [`Odometry::process`] call: the parts
/// whose size depends on the images and the window (see
/// [`OdometryScratch::required`]).
pub struct OdometryScratch<'w> {
    /// ORB's scratch ([`crate::vo::orb::scratch_len`] for the hybrid size).
    pub orb: &'w mut [u8],
    /// Local BA: one landmark per live landmark.
    pub ba_landmarks: &'w mut [BaLandmark],
    /// Local BA: the window's observations.
    pub ba_observations: &'w mut [BaObservation],
    /// Local BA: one flag per observation.
    pub ba_outliers: &'w mut [bool],
    /// Local BA's real-valued scratch (lent to the extrinsics refinement after it).
    pub ba_reals: &'w mut [f64],
    /// Local BA's index scratch (lent likewise).
    pub ba_indices: &'w mut [usize],
}

/// Lengths of the slices of an [`OdometryScratch`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ScratchLengths {
    /// [`OdometryScratch::ba_landmarks`].
    pub ba_landmarks: usize,
    /// [`OdometryScratch::ba_observations`] and [`OdometryScratch::ba_outliers`].
    pub ba_observations: usize,
    /// [`OdometryScratch::ba_reals`].
    pub ba_reals: usize,
    /// [`OdometryScratch::ba_indices`].
    pub ba_indices: usize,
}

impl OdometryScratch<'_> {
    /// What an odometry of `cams` cameras, `landmarks` landmarks, a window of
    /// `keyframes` keyframes of at most `observations` observations each
    /// needs (besides ORB's own scratch).
    pub const fn required(
        cams: usize,
        landmarks: usize,
        keyframes: usize,
        observations: usize,
    ) -> ScratchLengths {
        const fn max(a: usize, b: usize) -> usize {
            if a > b {
                a
            } else {
                b
            }
        }
        let obs = keyframes * observations;
        // The extrinsics refinement borrows local BA's scratch after it.
        let ba = scratch_len(keyframes, cams, landmarks, obs);
        let extrinsics = extrinsics_scratch_len(cams, keyframes, landmarks, obs);
        ScratchLengths {
            ba_landmarks: landmarks,
            ba_observations: obs,
            ba_reals: max(ba.reals, extrinsics.reals),
            ba_indices: max(ba.indices, extrinsics.indices),
        }
    }
}

/// The odometry of a rig of `CAMS` cameras with at most `T` tracked features
/// (all cameras together), `M` landmarks, a window of `K` keyframes of at
/// most `O` observations each.
///
/// It is large (tens of kilobytes per thousand tracks): place it in a
/// `static` or on the heap, not on a small stack.
pub struct Odometry<
    const CAMS: usize,
    const T: usize,
    const M: usize,
    const K: usize,
    const O: usize,
> {
    pub(super) params: OdometryParams,
    pub(super) hybrid: [HybridProjection; CAMS],
    pub(super) T_rig_cam: [Se3; CAMS],
    /// The information of each camera's refined extrinsics (see
    /// [`crate::vo::local_ba::refine_extrinsics`]), from the prior about the
    /// calibration on.
    extrinsics_information: [Matrix6<f64>; CAMS],
    klt: KltTracker,
    pub(super) orb: OrbExtractor,
    pub(super) rng: Rng,
    clock: Option<fn() -> u64>,
    state: TrackingState,
    frame: u32,
    T_world_rig: Se3,
    /// Motion of the last frame set, `T_prev_cur` (rig frame).
    velocity: Se3,
    pub(super) tracks: heapless::Vec<Track, T>,
    pub(super) landmarks: Landmarks<M>,
    window: heapless::Deque<Keyframe<O>, K>,
    frames_since_keyframe: u32,
    landmarks_at_keyframe: usize,
    T_world_keyframe: Se3,
    // Per-track scratch of one call (kept here so the stack stays small).
    points: heapless::Vec<[f32; 2], T>,
    guesses: heapless::Vec<[f32; 2], T>,
    /// Per point of `points`, the patch's predicted warp (a landmark's).
    warps: heapless::Vec<Option<[f32; 4]>, T>,
    klt_out: heapless::Vec<TrackedPoint, T>,
    keep: heapless::Vec<bool, T>,
    pub(super) correspondences: heapless::Vec<Correspondence, T>,
    corr_track: heapless::Vec<u32, T>,
    pub(super) inliers: heapless::Vec<bool, T>,
    dirs_a: heapless::Vec<Vector3<f64>, T>,
    dirs_b: heapless::Vec<Vector3<f64>, T>,
    index_a: heapless::Vec<u32, T>,
    index_b: heapless::Vec<u32, T>,
    pairs: heapless::Vec<Option<(usize, Triangulated)>, T>,
    guided: heapless::Vec<Option<usize>, T>,
    points_a: heapless::Vec<Option<Vector3<f64>>, T>,
    local_index: heapless::Vec<u32, M>,
    pub(super) keypoints: heapless::Vec<Keypoint, T>,
    /// Each track's pixel in the previous frame set (a recovery tracks again
    /// from there).
    prev_pixels: heapless::Vec<[f32; 2], T>,
}

/// Microseconds from `a` to `b`, saturating.
fn micros(a: u64, b: u64) -> u32 {
    b.saturating_sub(a).min(u64::from(u32::MAX)) as u32
}

/// No local index (a landmark outside the adjustment).
const NONE: u32 = u32::MAX;

impl<const CAMS: usize, const T: usize, const M: usize, const K: usize, const O: usize>
    Odometry<CAMS, T, M, K, O>
{
    /// An odometry for the rig's cameras (their hybrid projections and
    /// `T_rig_cam`), starting at `T_world_rig`, with RANSAC seeded by `seed`.
    pub fn new(
        params: OdometryParams,
        hybrid: [HybridProjection; CAMS],
        T_rig_cam: [Se3; CAMS],
        T_world_rig: Se3,
        seed: u64,
    ) -> Result<Self, OdometryError> {
        let klt = KltTracker::new(params.klt).map_err(OdometryError::Klt)?;
        let orb = OrbExtractor::new(crate::vo::orb::OrbParams {
            features: params.features_per_camera,
            ..params.orb
        });
        Ok(Self {
            params,
            hybrid,
            T_rig_cam,
            extrinsics_information: [params
                .refine_extrinsics
                .map_or(Matrix6::zeros(), |r| r.prior_information());
                CAMS],
            klt,
            orb,
            rng: Rng::new(seed),
            clock: None,
            state: TrackingState::Initializing,
            frame: 0,
            T_world_rig,
            velocity: Se3::identity(),
            tracks: heapless::Vec::new(),
            landmarks: Landmarks::new(),
            window: heapless::Deque::new(),
            frames_since_keyframe: 0,
            landmarks_at_keyframe: 0,
            T_world_keyframe: T_world_rig,
            points: heapless::Vec::new(),
            guesses: heapless::Vec::new(),
            warps: heapless::Vec::new(),
            klt_out: heapless::Vec::new(),
            keep: heapless::Vec::new(),
            correspondences: heapless::Vec::new(),
            corr_track: heapless::Vec::new(),
            inliers: heapless::Vec::new(),
            dirs_a: heapless::Vec::new(),
            dirs_b: heapless::Vec::new(),
            index_a: heapless::Vec::new(),
            index_b: heapless::Vec::new(),
            pairs: heapless::Vec::new(),
            guided: heapless::Vec::new(),
            points_a: heapless::Vec::new(),
            local_index: heapless::Vec::new(),
            keypoints: heapless::Vec::new(),
            prev_pixels: heapless::Vec::new(),
        })
    }

    /// Times each stage with `clock` (microseconds from any origin) into
    /// [`FrameReport::micros`].
    pub fn with_clock(mut self, clock: fn() -> u64) -> Self {
        self.clock = Some(clock);
        self
    }

    fn now(&self) -> u64 {
        self.clock.map_or(0, |c| c())
    }

    /// The parameters it runs with.
    pub fn params(&self) -> &OdometryParams {
        &self.params
    }

    /// The state after the last frame set.
    pub fn state(&self) -> TrackingState {
        self.state
    }

    /// The current pose (rig → world).
    pub fn pose(&self) -> &Se3 {
        &self.T_world_rig
    }

    /// The features followed now (all cameras).
    pub fn tracks(&self) -> &[Track] {
        &self.tracks
    }

    /// The rig's extrinsics, `T_rig_cam` per camera: the calibration, or
    /// its refinement when [`OdometryParams::refine_extrinsics`] is set.
    pub fn extrinsics(&self) -> &[Se3; CAMS] {
        &self.T_rig_cam
    }

    /// The live landmarks.
    pub fn landmarks(&self) -> &Landmarks<M> {
        &self.landmarks
    }

    /// The keyframes of the window, oldest first.
    pub fn window(&self) -> impl Iterator<Item = &Keyframe<O>> {
        self.window.iter()
    }

    /// Processes one frame set: `prev` and `cur` hold each camera's frame of
    /// the previous and of this frame set (`None`: no image from that
    /// camera), `depth` a 360° depth map of this frame set if there is one.
    ///
    /// The same as [`Odometry::begin`] followed by [`FrameStep::finish`];
    /// a caller whose depth map is computed beside the odometry uses those
    /// two to ask for it only when the frame set becomes a keyframe.
    pub fn process<const L: usize>(
        &mut self,
        prev: &[Option<CameraFrame<'_, L>>; CAMS],
        cur: &[Option<CameraFrame<'_, L>>; CAMS],
        depth: Option<&dyn RigDepth>,
        scratch: &mut OdometryScratch<'_>,
    ) -> FrameReport<CAMS> {
        self.begin(prev, cur, scratch).finish(cur, depth, scratch)
    }

    /// Starts one frame set: tracks every camera from `prev` into `cur` and
    /// estimates the pose (recovering it by descriptor matching when the
    /// tracking lost most landmarks, see
    /// [`OdometryParams::recovery_share`]; `scratch` serves that
    /// recovery's ORB). The returned step says whether the frame set is to
    /// become a keyframe (the only case in which a depth map is used) and
    /// must be finished with [`FrameStep::finish`].
    pub fn begin<const L: usize>(
        &mut self,
        prev: &[Option<CameraFrame<'_, L>>; CAMS],
        cur: &[Option<CameraFrame<'_, L>>; CAMS],
        scratch: &mut OdometryScratch<'_>,
    ) -> FrameStep<'_, CAMS, T, M, K, O> {
        self.frame = self.frame.wrapping_add(1);
        let mut report = FrameReport {
            state: self.state,
            T_world_rig: self.T_world_rig,
            keyframe: false,
            tracked: [0; CAMS],
            features: [0; CAMS],
            correspondences: [0; CAMS],
            inliers: [0; CAMS],
            landmarks: 0,
            new_landmarks: 0,
            camera_missing: [false; CAMS],
            recovered: false,
            micros: StageMicros::default(),
        };
        let t0 = self.now();
        let T_pred = self.T_world_rig.compose(&self.velocity);
        let landmarks_before = self.tracked_landmarks();
        // Tracks KLT loses are marked here and removed after the pose (a
        // recovery may still find them).
        self.keep.clear();
        let _ = self.keep.resize(self.tracks.len(), true);
        self.prev_pixels.clear();
        for t in &self.tracks {
            // Capacity: at most T tracks.
            let _ = self.prev_pixels.push(t.pixel);
        }
        for c in 0..CAMS {
            let pair = (
                prev.get(c).and_then(Option::as_ref),
                cur.get(c).and_then(Option::as_ref),
            );
            let tracked = match pair {
                (Some(p), Some(n)) => self.track_camera(c, p, n, &T_pred),
                _ => {
                    self.drop_camera(c);
                    0
                }
            };
            report.tracked[c] = tracked as u16;
            report.camera_missing[c] = cur.get(c).is_none_or(Option::is_none);
        }

        report.micros.klt = micros(t0, self.now());
        if landmarks_before > 0
            && (self.kept_landmarks() as f32) < self.params.recovery_share * landmarks_before as f32
        {
            let t = self.now();
            if let Some(T_recovered) = self.recovered_prediction(cur, scratch) {
                // KLT again, from where the tracks were, towards the
                // recovered pose.
                // (A track the first pass kept has been aged once already.)
                for ((t, p), k) in self
                    .tracks
                    .iter_mut()
                    .zip(&self.prev_pixels)
                    .zip(self.keep.iter_mut())
                {
                    t.pixel = *p;
                    if *k {
                        t.age = t.age.saturating_sub(1);
                    }
                    *k = true;
                }
                for c in 0..CAMS {
                    match (
                        prev.get(c).and_then(Option::as_ref),
                        cur.get(c).and_then(Option::as_ref),
                    ) {
                        (Some(p), Some(n)) => {
                            report.tracked[c] = self.track_camera(c, p, n, &T_recovered) as u16
                        }
                        _ => self.drop_camera(c),
                    }
                }
                report.recovered = true;
            }
            report.micros.recovery = micros(t, self.now());
        }
        self.remove_unkept();
        let T_prev = self.T_world_rig;
        let had_map = !self.landmarks.is_empty();
        match self.estimate_pose(&mut report) {
            Some(pose) => {
                self.T_world_rig = pose;
                self.state = TrackingState::Tracking;
            }
            None if had_map => {
                // Lost: stay at the last pose and start the map again here.
                self.state = TrackingState::Lost;
                self.reset_map();
            }
            None => self.state = TrackingState::Initializing,
        }
        self.frames_since_keyframe += 1;
        report.keyframe = self.wants_keyframe() && cur.iter().any(Option::is_some);
        report.state = self.state;
        report.T_world_rig = self.T_world_rig;
        FrameStep::new(self, report, T_prev)
    }

    /// The end of a frame set begun by [`Odometry::begin`]: the keyframe's
    /// landmarks and local BA where it is one, then the motion model and
    /// the report.
    pub(super) fn end(
        &mut self,
        mut report: FrameReport<CAMS>,
        T_prev: Se3,
        depth: Option<&dyn RigDepth>,
        scratch: &mut OdometryScratch<'_>,
    ) -> FrameReport<CAMS> {
        if report.keyframe {
            report.new_landmarks = self.make_keyframe(depth, scratch, &mut report);
        }
        // The motion of this frame set, after the keyframe's refinements.
        self.velocity = if self.state == TrackingState::Tracking {
            T_prev.inverse().compose(&self.T_world_rig)
        } else {
            Se3::identity()
        };
        if self.state == TrackingState::Lost && !self.landmarks.is_empty() {
            // The map is made again: the next frame set tracks from it.
            self.state = TrackingState::Initializing;
            report.state = TrackingState::Lost;
        } else {
            report.state = self.state;
        }
        report.T_world_rig = self.T_world_rig;
        report.landmarks = self.landmarks.len() as u32;
        for t in &self.tracks {
            if let Some(n) = report.features.get_mut(usize::from(t.camera)) {
                *n += 1;
            }
        }
        report
    }

    /// Tracks camera `c`'s features from `prev` into `cur`; returns how many
    /// were tracked. Lost features are marked in `keep` (the caller removes
    /// them, releasing their landmarks).
    fn track_camera<const L: usize>(
        &mut self,
        c: usize,
        prev: &CameraFrame<'_, L>,
        cur: &CameraFrame<'_, L>,
        T_pred: &Se3,
    ) -> usize {
        let Some(hybrid) = self.hybrid.get(c) else {
            return 0;
        };
        let T_cam_world_pred = T_pred.compose(&self.T_rig_cam[c]).inverse();
        let T_world_cam_prev = self.T_world_rig.compose(&self.T_rig_cam[c]);
        // The camera's predicted motion, previous → this frame set.
        let T_next_prev = T_cam_world_pred.compose(&T_world_cam_prev);
        let T_cam_world_prev = T_world_cam_prev.inverse();
        self.points.clear();
        self.guesses.clear();
        self.warps.clear();
        self.index_a.clear();
        for (i, t) in self.tracks.iter().enumerate() {
            if usize::from(t.camera) != c {
                continue;
            }
            let landmark = t.landmark.and_then(|id| self.landmarks.get(id));
            let guess_bearing = match landmark {
                Some(l) => T_cam_world_pred.transform_point(&l.point),
                None => T_next_prev.transform_vector(&t.bearing),
            };
            let guess = hybrid
                .bearing_to_pixel(&guess_bearing)
                .map_or(t.pixel, |p| [p.x as f32, p.y as f32]);
            let warp = landmark.filter(|_| self.params.predict_warp).and_then(|l| {
                let range = T_cam_world_prev.transform_point(&l.point).dot(&t.bearing);
                predicted_warp(hybrid, t.pixel, &t.bearing, range, &T_next_prev)
                    .filter(|w| !is_negligible(w))
            });
            // Capacities: at most T tracks, so at most T of each.
            let _ = self.points.push(t.pixel);
            let _ = self.guesses.push(guess);
            let _ = self.warps.push(warp);
            let _ = self.index_a.push(i as u32);
        }
        let n = self.points.len();
        self.klt_out.clear();
        let rejected = TrackedPoint {
            position: [0.0; 2],
            status: TrackStatus::Diverged,
            error: f32::INFINITY,
            fb_distance: f32::INFINITY,
        };
        let _ = self.klt_out.resize(n, rejected);
        let ok = self.klt.track_warped(
            prev.pyramid.levels(),
            cur.pyramid.levels(),
            cur.mask,
            &self.points,
            Some(&self.guesses),
            Some(&self.warps),
            &mut self.klt_out,
        );
        if ok.is_err() {
            self.klt_out.iter_mut().for_each(|r| *r = rejected);
        }
        let mut tracked = 0;
        for (k, r) in self.klt_out.iter().enumerate() {
            let i = self.index_a[k] as usize;
            let bearing = (r.status == TrackStatus::Tracked)
                .then(|| {
                    hybrid.pixel_to_bearing(f64::from(r.position[0]), f64::from(r.position[1]))
                })
                .flatten();
            match bearing {
                Some(b) => {
                    let t = &mut self.tracks[i];
                    t.pixel = r.position;
                    t.bearing = b;
                    t.age += 1;
                    tracked += 1;
                }
                None => {
                    if let Some(k) = self.keep.get_mut(i) {
                        *k = false;
                    }
                }
            }
        }
        tracked
    }

    /// Marks every track of camera `c` for removal (its image is missing).
    fn drop_camera(&mut self, c: usize) {
        for (t, k) in self.tracks.iter().zip(self.keep.iter_mut()) {
            *k &= usize::from(t.camera) != c;
        }
    }

    /// Removes the tracks whose `keep` flag is false, releasing their landmarks.
    fn remove_unkept(&mut self) {
        let mut i = 0;
        let keep = &self.keep;
        let landmarks = &mut self.landmarks;
        self.tracks.retain(|t| {
            let k = keep.get(i).copied().unwrap_or(true);
            i += 1;
            if !k {
                if let Some(id) = t.landmark {
                    landmarks.release(id);
                }
            }
            k
        });
    }

    /// The tracks with landmarks as correspondences (and which track each is).
    fn collect_correspondences(&mut self) {
        self.correspondences.clear();
        self.corr_track.clear();
        for (i, t) in self.tracks.iter().enumerate() {
            let Some(l) = t.landmark.and_then(|id| self.landmarks.get(id)) else {
                continue;
            };
            // Capacity: at most T tracks, so at most T of each.
            let _ = self.correspondences.push(Correspondence {
                camera: usize::from(t.camera),
                bearing: t.bearing,
                point: l.point,
            });
            let _ = self.corr_track.push(i as u32);
        }
    }

    /// RANSAC and pose-only BA over the tracked landmarks; `None` when too
    /// few agree. Outlier tracks lose their landmark.
    fn estimate_pose(&mut self, report: &mut FrameReport<CAMS>) -> Option<Se3> {
        self.collect_correspondences();
        for c in &self.correspondences {
            if let Some(n) = report.correspondences.get_mut(c.camera) {
                *n += 1;
            }
        }
        if self.correspondences.len() < self.params.min_inliers {
            return None;
        }
        self.inliers.clear();
        let _ = self.inliers.resize(self.correspondences.len(), false);
        let t0 = self.now();
        let found = ransac_rig_pose(
            &self.correspondences,
            &self.T_rig_cam,
            &self.params.ransac,
            &mut self.rng,
            &mut self.inliers,
        )
        .ok()?;
        let t1 = self.now();
        report.micros.ransac = micros(t0, t1);
        let refined = refine_rig_pose(
            &self.correspondences,
            &self.T_rig_cam,
            &found.T_world_rig,
            &self.params.pose_ba,
            &mut self.inliers,
        )
        .ok()?;
        report.micros.pose_ba = micros(t1, self.now());
        let count = self.inliers.iter().filter(|&&b| b).count();
        if count < self.params.min_inliers {
            return None;
        }
        for (k, &inlier) in self.inliers.iter().enumerate() {
            let i = self.corr_track[k] as usize;
            let t = &mut self.tracks[i];
            if inlier {
                if let Some(n) = report.inliers.get_mut(usize::from(t.camera)) {
                    *n += 1;
                }
            } else if let Some(id) = t.landmark.take() {
                self.landmarks.release(id);
            }
        }
        Some(refined.T_world_rig)
    }

    /// Forgets every landmark and keyframe (after a loss).
    fn reset_map(&mut self) {
        for t in self.tracks.iter_mut() {
            t.landmark = None;
            t.anchor = None;
        }
        self.window.clear();
        self.landmarks.clear();
    }

    fn tracked_landmarks(&self) -> usize {
        self.tracks.iter().filter(|t| t.landmark.is_some()).count()
    }

    /// Tracks with a landmark that `keep` still keeps.
    fn kept_landmarks(&self) -> usize {
        self.tracks
            .iter()
            .zip(self.keep.iter())
            .filter(|(t, &k)| k && t.landmark.is_some())
            .count()
    }

    /// The keyframe rule ([`super::KeyframePolicy`]).
    fn wants_keyframe(&self) -> bool {
        let p = &self.params.keyframe;
        let few_tracked = (self.tracked_landmarks() as f32)
            < p.min_tracked_ratio * self.landmarks_at_keyframe as f32;
        self.keyframe_rule(self.frames_since_keyframe, &self.T_world_rig, few_tracked)
    }

    /// Whether the next frame set is expected to become a keyframe: the
    /// keyframe rule for a rig that keeps its last motion and a tracking
    /// that keeps its landmarks (their share, the rule's one part that
    /// cannot be foreseen, is left out). A system whose depth takes longer
    /// than a frame set asks for the next frame set's depth ahead on it.
    pub fn keyframe_expected(&self) -> bool {
        let next = self.T_world_rig.compose(&self.velocity);
        self.keyframe_rule(self.frames_since_keyframe + 1, &next, false)
    }

    /// The keyframe rule for a frame set `frames` after the last keyframe
    /// at `T_world_rig`, `few_tracked` saying whether too few landmarks
    /// were tracked.
    fn keyframe_rule(&self, frames: u32, T_world_rig: &Se3, few_tracked: bool) -> bool {
        if self.window.is_empty() || self.landmarks.is_empty() {
            return true;
        }
        let p = &self.params.keyframe;
        let moved = self.T_world_keyframe.inverse().compose(T_world_rig);
        frames >= p.max_frames
            || few_tracked
            || moved.translation.norm() > p.max_translation
            || moved.rotation.angle() > p.max_rotation
    }

    /// The part of a keyframe that needs no depth map: tracks too old to
    /// trust are dropped, ORB features fill the cells tracking left empty
    /// and the tracks are snapped to their keyframe corners.
    pub(super) fn prepare_keyframe<const L: usize>(
        &mut self,
        cur: &[Option<CameraFrame<'_, L>>; CAMS],
        scratch: &mut OdometryScratch<'_>,
        report: &mut FrameReport<CAMS>,
    ) {
        let t0 = self.now();
        if self.params.max_track_age > 0 {
            self.keep.clear();
            for t in &self.tracks {
                let _ = self.keep.push(t.age <= self.params.max_track_age);
            }
            self.remove_unkept();
        }
        for (c, frame) in cur.iter().enumerate() {
            if let Some(f) = frame {
                self.replenish(c, f, scratch);
            }
        }
        if self.state == TrackingState::Tracking && self.params.snap_radius > 0.0 {
            self.refine_again();
        }
        report.micros.orb = micros(t0, self.now());
    }

    /// Makes landmarks (from `depth` where given), adds the keyframe and
    /// runs local BA, after [`Self::prepare_keyframe`]; returns the number
    /// of new landmarks.
    fn make_keyframe(
        &mut self,
        depth: Option<&dyn RigDepth>,
        scratch: &mut OdometryScratch<'_>,
        report: &mut FrameReport<CAMS>,
    ) -> u32 {
        let t1 = self.now();
        let mut made = 0;
        if let Some(map) = depth {
            made += self.landmarks_from_depth(map);
        }
        made += self.landmarks_between_cameras(depth.is_some());
        made += self.landmarks_along_tracks();
        for (c, missing) in report.camera_missing.iter_mut().enumerate() {
            *missing |= !self.tracks.iter().any(|t| usize::from(t.camera) == c);
        }
        self.push_keyframe();
        let t2 = self.now();
        report.micros.matching = micros(t1, t2);
        self.adjust_window(scratch);
        report.micros.local_ba = micros(t2, self.now());
        self.frames_since_keyframe = 0;
        self.landmarks_at_keyframe = self.tracked_landmarks();
        self.T_world_keyframe = self.T_world_rig;
        made
    }

    /// Detects ORB features in camera `c` and adds those in cells no track
    /// occupies, up to the budget.
    fn replenish<const L: usize>(
        &mut self,
        c: usize,
        frame: &CameraFrame<'_, L>,
        scratch: &mut OdometryScratch<'_>,
    ) {
        let Some(image) = frame.pyramid.level(0) else {
            return;
        };
        // One bit per cell, at most 64 × 64 cells: a larger image (a
        // 1600-pixel fisheye's hybrid) gets larger cells.
        let cell = (self.params.cell_size.max(1) as usize)
            .max(image.width().div_ceil(64))
            .max(image.height().div_ceil(64));
        let mut occupied = [0u64; 64];
        let mark = |occ: &mut [u64; 64], p: &[f32; 2]| {
            let (x, y) = (
                (p[0].max(0.0) as usize) / cell,
                (p[1].max(0.0) as usize) / cell,
            );
            if x < 64 && y < 64 {
                occ[y] |= 1 << x;
            }
        };
        let is_set = |occ: &[u64; 64], p: &[f32; 2]| {
            let (x, y) = (
                (p[0].max(0.0) as usize) / cell,
                (p[1].max(0.0) as usize) / cell,
            );
            x >= 64 || y >= 64 || occ[y] & (1 << x) != 0
        };
        let mask = frame.mask.map(|m| m.view().data());
        if self
            .orb
            .extract(image, mask, scratch.orb, &mut self.keypoints)
            .is_err()
        {
            return;
        }
        self.snap_tracks(c);
        let Some(hybrid) = self.hybrid.get(c) else {
            return;
        };
        let mut count = 0;
        for t in self.tracks.iter().filter(|t| usize::from(t.camera) == c) {
            mark(&mut occupied, &t.pixel);
            count += 1;
        }
        let budget = self.params.features_per_camera;
        for kp in &self.keypoints {
            if count >= budget || self.tracks.is_full() {
                break;
            }
            let position = [kp.x, kp.y];
            if is_set(&occupied, &position) {
                continue;
            }
            let Some(bearing) = hybrid.pixel_to_bearing(f64::from(kp.x), f64::from(kp.y)) else {
                continue;
            };
            let _ = self.tracks.push(Track {
                camera: c as u8,
                pixel: position,
                bearing,
                landmark: None,
                descriptor: kp.descriptor,
                anchor: None,
                age: 0,
            });
            mark(&mut occupied, &position);
            count += 1;
        }
    }

    /// Moves each track of camera `c` onto the keypoint of this keyframe
    /// within [`OdometryParams::snap_radius`] whose descriptor is nearest
    /// its own (the inter-view matching's distance and ratio): a corner found afresh sits where
    /// the scene point is, while KLT's position lags behind a patch that
    /// grows or shrinks with the motion. Returns how many moved.
    fn snap_tracks(&mut self, c: usize) -> usize {
        let r = self.params.snap_radius;
        let Some(hybrid) = self.hybrid.get(c) else {
            return 0;
        };
        if !(r > 0.0) {
            return 0;
        }
        let r2 = r * r;
        let mut moved = 0;
        for t in self
            .tracks
            .iter_mut()
            .filter(|t| usize::from(t.camera) == c)
        {
            let near = self.keypoints.iter().enumerate().filter(|(_, kp)| {
                let (dx, dy) = (kp.x - t.pixel[0], kp.y - t.pixel[1]);
                dx * dx + dy * dy <= r2
            });
            let Some(k) = best_match(
                near.map(|(k, kp)| (k, kp.descriptor.hamming(&t.descriptor))),
                &self.params.interview,
            ) else {
                continue;
            };
            let p = [self.keypoints[k].x, self.keypoints[k].y];
            if let Some(b) = hybrid.pixel_to_bearing(f64::from(p[0]), f64::from(p[1])) {
                t.pixel = p;
                t.bearing = b;
                moved += 1;
            }
        }
        moved
    }

    /// Pose-only BA again from the current pose over the tracked landmarks
    /// (after the keyframe's tracks were snapped to fresh corners).
    fn refine_again(&mut self) {
        self.collect_correspondences();
        if self.correspondences.len() < self.params.min_inliers {
            return;
        }
        self.inliers.clear();
        let _ = self.inliers.resize(self.correspondences.len(), true);
        let params = crate::vo::PoseBaParams {
            start_from_flags: false,
            ..self.params.pose_ba
        };
        if let Ok(r) = refine_rig_pose(
            &self.correspondences,
            &self.T_rig_cam,
            &self.T_world_rig,
            &params,
            &mut self.inliers,
        ) {
            if r.inliers >= self.params.min_inliers {
                self.T_world_rig = r.T_world_rig;
            }
        }
    }

    /// A world ray `(origin, direction)` of track `t` at the current pose.
    fn world_ray(&self, t: &Track) -> (Vector3<f64>, Vector3<f64>) {
        let T_world_cam = self
            .T_world_rig
            .compose(&self.T_rig_cam[usize::from(t.camera)]);
        (
            T_world_cam.transform_point(&Vector3::zeros()),
            T_world_cam.transform_vector(&t.bearing),
        )
    }

    /// Adds a landmark at `point` (world) observed by the tracks `ids`.
    fn add_landmark(&mut self, point: Vector3<f64>, origin: LandmarkOrigin, ids: &[usize]) -> bool {
        let Ok(id) = self.landmarks.insert(point, origin) else {
            return false;
        };
        for &i in ids {
            if let Some(t) = self.tracks.get_mut(i) {
                t.landmark = Some(id);
                t.anchor = None;
                self.landmarks.retain(id);
            }
        }
        true
    }

    /// Landmarks for features without one, where the depth map meets their
    /// ray with enough confidence.
    fn landmarks_from_depth(&mut self, map: &dyn RigDepth) -> u32 {
        let mut made = 0;
        for i in 0..self.tracks.len() {
            let t = self.tracks[i];
            if t.landmark.is_some() {
                continue;
            }
            let c = usize::from(t.camera);
            let Some((p_rig, confidence)) =
                point_from_rig_depth(map, &self.T_rig_cam[c], &t.bearing)
            else {
                continue;
            };
            let far =
                (p_rig - self.T_rig_cam[c].translation).norm() > self.params.max_landmark_depth;
            if confidence < self.params.min_depth_confidence || far {
                continue;
            }
            let point = self.T_world_rig.transform_point(&p_rig);
            made += u32::from(self.add_landmark(point, LandmarkOrigin::Depth, &[i]));
        }
        made
    }

    /// Inter-view matches between each camera and the next: with depth, the
    /// features of the next camera that see a depth landmark join it; without
    /// it (or where depth had none), pairs are triangulated.
    fn landmarks_between_cameras(&mut self, guided: bool) -> u32 {
        let mut made = 0;
        for a in 0..CAMS {
            let b = (a + 1) % CAMS;
            if a == b {
                continue;
            }
            if guided {
                self.join_by_depth(a, b);
                self.join_by_depth(b, a);
            }
            made += self.triangulate_pair(a, b);
        }
        made
    }

    /// Rays (rig frame) of camera `c`'s tracks that pass `select`, with their
    /// track indices, into `dirs` and `index`.
    fn gather(
        tracks: &[Track],
        T_rig_cam: &Se3,
        c: usize,
        select: impl Fn(&Track) -> bool,
        dirs: &mut heapless::Vec<Vector3<f64>, T>,
        index: &mut heapless::Vec<u32, T>,
    ) {
        dirs.clear();
        index.clear();
        for (i, t) in tracks.iter().enumerate() {
            if usize::from(t.camera) == c && select(t) {
                let _ = dirs.push(T_rig_cam.transform_vector(&t.bearing));
                let _ = index.push(i as u32);
            }
        }
    }

    /// Tracks of `b` without a landmark that see a depth landmark of `a`
    /// (near its direction, best descriptor) join it.
    fn join_by_depth(&mut self, a: usize, b: usize) {
        let T_rig_world = self.T_world_rig.inverse();
        self.points_a.clear();
        self.index_a.clear();
        for (i, t) in self.tracks.iter().enumerate() {
            if usize::from(t.camera) != a {
                continue;
            }
            let p = t
                .landmark
                .and_then(|id| self.landmarks.get(id))
                .filter(|l| l.origin == LandmarkOrigin::Depth)
                .map(|l| T_rig_world.transform_point(&l.point));
            let _ = self.points_a.push(p);
            let _ = self.index_a.push(i as u32);
        }
        Self::gather(
            &self.tracks,
            &self.T_rig_cam[b],
            b,
            |t| t.landmark.is_none(),
            &mut self.dirs_b,
            &mut self.index_b,
        );
        self.guided.clear();
        let _ = self.guided.resize(self.points_a.len(), None);
        let rays = ViewRays {
            origin: self.T_rig_cam[b].translation,
            dirs: &self.dirs_b,
        };
        let (tracks, ia, ib) = (&self.tracks, &self.index_a, &self.index_b);
        match_by_point(
            &self.points_a,
            &rays,
            |i, j| {
                tracks[ia[i] as usize]
                    .descriptor
                    .hamming(&tracks[ib[j] as usize].descriptor)
            },
            &self.params.interview,
            &mut self.guided,
        );
        for k in 0..self.guided.len() {
            let Some(j) = self.guided[k] else { continue };
            let (ta, tb) = (self.index_a[k] as usize, self.index_b[j] as usize);
            if self.tracks[tb].landmark.is_some() {
                continue; // joined by an earlier match
            }
            if let Some(id) = self.tracks[ta].landmark {
                self.tracks[tb].landmark = Some(id);
                self.tracks[tb].anchor = None;
                self.landmarks.retain(id);
            }
        }
    }

    /// Triangulates the landmark-less features of cameras `a` and `b`
    /// matched along their epipolar circles.
    fn triangulate_pair(&mut self, a: usize, b: usize) -> u32 {
        Self::gather(
            &self.tracks,
            &self.T_rig_cam[a],
            a,
            |t| t.landmark.is_none(),
            &mut self.dirs_a,
            &mut self.index_a,
        );
        Self::gather(
            &self.tracks,
            &self.T_rig_cam[b],
            b,
            |t| t.landmark.is_none(),
            &mut self.dirs_b,
            &mut self.index_b,
        );
        if self.dirs_a.is_empty() || self.dirs_b.is_empty() {
            return 0;
        }
        self.pairs.clear();
        let _ = self.pairs.resize(self.dirs_a.len(), None);
        let ra = ViewRays {
            origin: self.T_rig_cam[a].translation,
            dirs: &self.dirs_a,
        };
        let rb = ViewRays {
            origin: self.T_rig_cam[b].translation,
            dirs: &self.dirs_b,
        };
        let (tracks, ia, ib) = (&self.tracks, &self.index_a, &self.index_b);
        let mut params = self.params.interview;
        params.max_depth = params.max_depth.min(self.params.max_landmark_depth);
        match_along_epipolar(
            &ra,
            &rb,
            |i, j| {
                tracks[ia[i] as usize]
                    .descriptor
                    .hamming(&tracks[ib[j] as usize].descriptor)
            },
            &params,
            &mut self.pairs,
        );
        let mut made = 0;
        for k in 0..self.pairs.len() {
            let Some((j, tri)) = self.pairs[k] else {
                continue;
            };
            let (ta, tb) = (self.index_a[k] as usize, self.index_b[j] as usize);
            let point = self.T_world_rig.transform_point(&tri.point);
            if self.fits(ta, &point) && self.fits(tb, &point) {
                made += u32::from(self.add_landmark(point, LandmarkOrigin::InterView, &[ta, tb]));
            }
        }
        made
    }

    /// `true` when track `i` sees the world point within the new-landmark error.
    fn fits(&self, i: usize, point: &Vector3<f64>) -> bool {
        let t = &self.tracks[i];
        let T_world_cam = self
            .T_world_rig
            .compose(&self.T_rig_cam[usize::from(t.camera)]);
        angular_error(&T_world_cam, &t.bearing, point) <= self.params.max_new_landmark_error
    }

    /// Landmark-less tracks triangulated between their first sight and now
    /// once the parallax suffices; the others remember this sight.
    fn landmarks_along_tracks(&mut self) -> u32 {
        let mut made = 0;
        for i in 0..self.tracks.len() {
            let t = self.tracks[i];
            if t.landmark.is_some() {
                continue;
            }
            let (o, d) = self.world_ray(&t);
            let Some((o0, d0)) = t.anchor else {
                self.tracks[i].anchor = Some((o, d));
                continue;
            };
            let Some(tri) = crate::vo::triangulate_midpoint(
                &o0,
                &d0,
                &o,
                &d,
                self.params.temporal_min_parallax,
                self.params.max_landmark_depth,
            ) else {
                continue;
            };
            if self.fits(i, &tri.point) {
                made += u32::from(self.add_landmark(tri.point, LandmarkOrigin::Temporal, &[i]));
            }
        }
        made
    }

    /// Adds this frame set as a keyframe (the oldest leaves a full window).
    fn push_keyframe(&mut self) {
        if self.window.is_full() {
            if let Some(old) = self.window.pop_front() {
                for o in &old.observations {
                    self.landmarks.release(o.landmark);
                }
            }
        }
        let mut kf = Keyframe {
            frame: self.frame,
            T_world_rig: self.T_world_rig,
            observations: heapless::Vec::new(),
        };
        for t in &self.tracks {
            let Some(id) = t.landmark else { continue };
            if kf
                .observations
                .push(KeyframeObservation {
                    camera: t.camera,
                    landmark: id,
                    bearing: t.bearing,
                })
                .is_ok()
            {
                self.landmarks.retain(id);
            }
        }
        // Capacity: a full window was emptied by one above.
        let _ = self.window.push_back(kf);
    }

    /// Local BA over the window (the oldest keyframe fixed); the current pose
    /// becomes the refined pose of the newest keyframe.
    fn adjust_window(&mut self, scratch: &mut OdometryScratch<'_>) {
        if self.window.len() < 2 {
            return;
        }
        let mut keyframes = [BaKeyframe {
            T_world_rig: Se3::identity(),
            fixed: true,
        }; K];
        self.local_index.clear();
        let _ = self.local_index.resize(M, NONE);
        let (mut n_lm, mut n_obs) = (0usize, 0usize);
        for (k, kf) in self.window.iter().enumerate() {
            keyframes[k] = BaKeyframe {
                T_world_rig: kf.T_world_rig,
                fixed: k == 0,
            };
            for o in &kf.observations {
                let slot = o.landmark.0 as usize;
                let Some(l) = self.landmarks.get(o.landmark) else {
                    continue;
                };
                if self.local_index[slot] == NONE {
                    let Some(b) = scratch.ba_landmarks.get_mut(n_lm) else {
                        continue;
                    };
                    // A landmark placed by the depth map keeps its place:
                    // the map's depth is better than what a short window
                    // triangulates (ROVO+), and it holds the window's scale.
                    *b = BaLandmark {
                        position_world: l.point,
                        fixed: self.params.fix_depth_landmarks && l.origin == LandmarkOrigin::Depth,
                    };
                    self.local_index[slot] = n_lm as u32;
                    n_lm += 1;
                }
                let Some(obs) = scratch.ba_observations.get_mut(n_obs) else {
                    continue;
                };
                *obs = BaObservation {
                    keyframe: k,
                    camera: usize::from(o.camera),
                    landmark: self.local_index[slot] as usize,
                    bearing: o.bearing,
                };
                n_obs += 1;
            }
        }
        let nk = self.window.len();
        let Some(outliers) = scratch.ba_outliers.get_mut(..n_obs) else {
            return;
        };
        outliers.fill(false);
        let mut problem = LocalBaProblem {
            T_rig_cam: &self.T_rig_cam,
            keyframes: &mut keyframes[..nk],
            landmarks: &mut scratch.ba_landmarks[..n_lm],
            observations: &scratch.ba_observations[..n_obs],
            outliers,
        };
        let options: LocalBaOptions = self.params.local_ba;
        if local_bundle_adjustment(&mut problem, &options, scratch.ba_reals, scratch.ba_indices)
            .is_err()
        {
            return;
        }
        if let Some(refinement) = &self.params.refine_extrinsics {
            // Local BA is done with its scratch; an error leaves the
            // extrinsics as they were (the inputs were checked by local BA
            // already, and the scratch is sized for both).
            let window = ExtrinsicsWindow {
                keyframes: &keyframes[..nk],
                landmarks: &scratch.ba_landmarks[..n_lm],
                observations: &scratch.ba_observations[..n_obs],
                outliers: &scratch.ba_outliers[..n_obs],
            };
            let _ = refine_extrinsics(
                &mut self.T_rig_cam,
                &mut self.extrinsics_information,
                &window,
                scratch.ba_reals,
                scratch.ba_indices,
                refinement,
            );
        }
        for (kf, ba) in self.window.iter_mut().zip(keyframes.iter()) {
            kf.T_world_rig = ba.T_world_rig;
        }
        for (slot, &li) in self.local_index.iter().enumerate() {
            if li == NONE {
                continue;
            }
            if let (Some(l), Some(b)) = (
                self.landmarks.get_mut(LandmarkId(slot as u32)),
                scratch.ba_landmarks.get(li as usize),
            ) {
                l.point = b.position_world;
            }
        }
        if let Some(newest) = self.window.back() {
            self.T_world_rig = newest.T_world_rig;
        }
    }
}
