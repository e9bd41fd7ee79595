//! The pipeline's rules on a rig that sees nothing (flat images: every
//! frame set is an initialising keyframe at the start pose), with an
//! estimator and an integrator that record what they are asked.

use super::*;
use crate::image::{ImageView, Pyramid};
use crate::math::Se3;
use crate::sweep::{EquirectGrid, InverseDepthHypotheses};
use crate::tsdf::DepthEncoding;
use crate::vo::hybrid::{HybridParams, HybridProjection};
use crate::vo::local_ba::{BaLandmark, BaObservation};
use crate::vo::odometry::{CameraFrame, Odometry, OdometryParams, OdometryScratch};
use crate::vo::orb::scratch_len as orb_scratch_len;
use nalgebra::Vector3;

const CAMS: usize = 2;
const W: usize = 96;
const H: usize = 64;
type Odo = Odometry<CAMS, 64, 256, 2, 64>;
const NEED: crate::vo::odometry::ScratchLengths = OdometryScratch::required(CAMS, 256, 2, 64);
const GRID: EquirectGrid = EquirectGrid {
    width: 8,
    height: 4,
    max_latitude: core::f64::consts::FRAC_PI_4,
};

/// Records requests; fails on the frame set `fail_on`.
struct Recorder {
    requested: heapless::Vec<u32, 16>,
    outstanding: Option<u32>,
    values: [f32; 32],
    fail_on: Option<u32>,
}

#[derive(Debug, PartialEq)]
enum MockError {
    Failed(u32),
    NotRequested(u32),
}

impl DepthEstimator<CAMS> for Recorder {
    type Error = MockError;
    fn request(&mut self, frame: u32, _: &[ImageView<'_>; CAMS]) -> Result<(), MockError> {
        if self.fail_on == Some(frame) {
            return Err(MockError::Failed(frame));
        }
        let _ = self.requested.push(frame);
        self.outstanding = Some(frame);
        Ok(())
    }
    fn receive(&mut self, frame: u32) -> Result<DepthMapRef<'_>, MockError> {
        if self.outstanding.take() != Some(frame) {
            return Err(MockError::NotRequested(frame));
        }
        Ok(DepthMapRef {
            grid: GRID,
            values: &self.values,
            encoding: DepthEncoding::InverseDepthIndex(InverseDepthHypotheses::from_min_depth(
                8, 0.5,
            )),
            confidence: None,
        })
    }
}

#[derive(Default)]
struct Fused {
    frames: heapless::Vec<u32, 16>,
}

impl MapIntegrator for Fused {
    type Error = ();
    fn integrate(&mut self, frame: u32, d: &DepthMapRef<'_>, _: &Se3) -> Result<(), ()> {
        assert_eq!(d.values.len(), d.grid.len());
        let _ = self.frames.push(frame);
        Ok(())
    }
    fn stats(&self) -> MapStats {
        MapStats {
            frames: self.frames.len() as u32,
            ..MapStats::default()
        }
    }
}

fn odometry() -> Odo {
    let hybrid = HybridProjection::new(HybridParams::centred(W as u32, H as u32, 30.0, 0.5))
        .expect("hybrid");
    let rig = [
        Se3::identity(),
        Se3::from_axis_angle_translation(
            &Vector3::new(0.0, core::f64::consts::PI, 0.0),
            &Vector3::new(0.0, 0.0, -0.2),
        ),
    ];
    Odometry::new(
        OdometryParams::default(),
        [hybrid; CAMS],
        rig,
        Se3::identity(),
        1,
    )
    .expect("odometry")
}

/// Runs `frames` flat frame sets through a pipeline of `schedule`.
fn run(
    schedule: DepthSchedule,
    frames: u32,
    depth: &mut Recorder,
    map: &mut Fused,
) -> Result<PipelineStatus, PipelineError<MockError, ()>> {
    let mut pipeline = Pipeline::new(odometry(), schedule);
    let image = [128u8; W * H];
    let view = ImageView::packed(&image, W, H).expect("view");
    let mut storage = [0u8; 4096];
    let pyramid: Pyramid<'_, 4> = Pyramid::build(view, 2.0, 3, &mut storage).expect("pyramid");
    let frame = || {
        Some(CameraFrame {
            pyramid: pyramid.clone(),
            mask: None,
        })
    };
    let (prev, cur) = ([frame(), frame()], [frame(), frame()]);
    let params = OdometryParams::default();
    let mut orb = [0u8; 1 << 16];
    let orb_len = orb_scratch_len(W, H, &params.orb).expect("orb scratch");
    assert!(orb_len <= orb.len());
    let mut ba_landmarks = [BaLandmark {
        position_world: Vector3::zeros(),
        fixed: true,
    }; NEED.ba_landmarks];
    let mut ba_observations = [BaObservation {
        keyframe: 0,
        camera: 0,
        landmark: 0,
        bearing: Vector3::z(),
    }; NEED.ba_observations];
    let mut ba_outliers = [false; NEED.ba_observations];
    let mut ba_reals = [0.0; NEED.ba_reals];
    let mut ba_indices = [0usize; NEED.ba_indices];
    let mut scratch = OdometryScratch {
        orb: &mut orb[..orb_len],
        ba_landmarks: &mut ba_landmarks,
        ba_observations: &mut ba_observations,
        ba_outliers: &mut ba_outliers,
        ba_reals: &mut ba_reals,
        ba_indices: &mut ba_indices,
    };
    for f in 0..frames {
        let out = pipeline.process(f, &[view, view], &prev, &cur, depth, map, &mut scratch)?;
        assert_eq!(out.depth, depth.requested.last() == Some(&f));
        assert_eq!(out.fused, out.depth, "the start pose is trusted");
    }
    Ok(*pipeline.status())
}

fn recorder() -> Recorder {
    Recorder {
        requested: heapless::Vec::new(),
        outstanding: None,
        values: [3.0; 32],
        fail_on: None,
    }
}

#[test]
fn every_k_asks_depth_of_every_kth_frame_set_and_fuses_it() {
    let (mut depth, mut map) = (recorder(), Fused::default());
    let status = run(DepthSchedule::Every(3), 7, &mut depth, &mut map).expect("run");
    assert_eq!(depth.requested.as_slice(), &[0, 3, 6]);
    assert_eq!(map.frames.as_slice(), &[0, 3, 6]);
    assert_eq!((status.frames, status.depth_maps, status.fused), (7, 3, 3));
    assert_eq!(
        status.map.frames, 3,
        "the integrator's figures are read back"
    );
}

#[test]
fn keyframes_ask_depth_of_each_keyframe_only() {
    // A blind rig never gets landmarks, so every frame set is a keyframe.
    let (mut depth, mut map) = (recorder(), Fused::default());
    let status = run(DepthSchedule::Keyframes, 4, &mut depth, &mut map).expect("run");
    assert_eq!(status.keyframes, 4);
    assert_eq!(depth.requested.as_slice(), &[0, 1, 2, 3]);
    assert_eq!(map.frames.as_slice(), &[0, 1, 2, 3]);
}

#[test]
fn estimator_errors_stop_the_frame_set_with_the_estimators_error() {
    let (mut depth, mut map) = (recorder(), Fused::default());
    depth.fail_on = Some(2);
    let err = run(DepthSchedule::Every(1), 4, &mut depth, &mut map).expect_err("fails");
    assert_eq!(err, PipelineError::Depth(MockError::Failed(2)));
    assert_eq!(map.frames.as_slice(), &[0, 1]);
}

#[test]
fn a_map_that_does_not_fit_its_grid_is_an_error() {
    struct Short;
    impl DepthEstimator<CAMS> for Short {
        type Error = ();
        fn request(&mut self, _: u32, _: &[ImageView<'_>; CAMS]) -> Result<(), ()> {
            Ok(())
        }
        fn receive(&mut self, _: u32) -> Result<DepthMapRef<'_>, ()> {
            Ok(DepthMapRef {
                grid: GRID,
                values: &[1.0; 5],
                encoding: DepthEncoding::InverseDepth,
                confidence: None,
            })
        }
    }
    let mut pipeline = Pipeline::new(odometry(), DepthSchedule::Every(1));
    let image = [0u8; W * H];
    let view = ImageView::packed(&image, W, H).expect("view");
    let none: [Option<CameraFrame<'_, 4>>; CAMS] = [None, None];
    let mut empty = OdometryScratch {
        orb: &mut [],
        ba_landmarks: &mut [],
        ba_observations: &mut [],
        ba_outliers: &mut [],
        ba_reals: &mut [],
        ba_indices: &mut [],
    };
    let err = pipeline
        .process(
            0,
            &[view, view],
            &none,
            &none,
            &mut Short,
            &mut Fused::default(),
            &mut empty,
        )
        .expect_err("short map");
    assert!(matches!(err, PipelineError::DepthMap(_)), "{err:?}");
}
