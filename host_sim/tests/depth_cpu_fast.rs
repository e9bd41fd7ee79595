//! The CPU reference's fast, ray-major composition ([`CpuSweep::estimate`])
//! against the hypothesis-major stage-by-stage one
//! ([`CpuSweep::estimate_staged`], the Vulkan kernels' tensors): the same
//! arithmetic in the same order, so the index and confidence maps must be
//! identical to the bit, for the default parameters and for every option
//! the fast path implements (edge-aware SGM, regression window, no cost
//! window, whole-image normalisation, hypothesis counts that are not a
//! multiple of the SIMD width, a repeated frame on reused buffers).

use omnislam_core::sweep::{SweepGeometry, SweepParams};
use omnislam_sim::dataset::GreyImage;
use omnislam_sim::depth::synthetic::{test_rig, SyntheticWorld};
use omnislam_sim::depth::{frame_of, CpuSweep};

fn render(w: u32, h: u32, seed: u32) -> Vec<GreyImage> {
    let rig = test_rig(w, h, 0.6);
    let world = SyntheticWorld::demo(seed);
    world.render_images(&rig)
}

fn check(geometry: SweepGeometry, params: SweepParams, what: &str) {
    let images = render(192, 180, 3);
    let rig = test_rig(192, 180, 0.6);
    let cpu = CpuSweep::new(&rig, geometry, params).unwrap();
    let frame = frame_of(&images).unwrap();
    let (want, _) = cpu.estimate_staged(&frame).unwrap();
    for run in 0..2 {
        let (got, _) = cpu.estimate(&frame).unwrap();
        let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        let differ = bits(&got.index)
            .iter()
            .zip(bits(&want.index))
            .filter(|(a, b)| **a != *b)
            .count();
        assert_eq!(differ, 0, "{what}, run {run}: {differ} index values differ");
        assert_eq!(
            bits(&got.confidence),
            bits(&want.confidence),
            "{what}, run {run}: confidence differs"
        );
    }
    // Not a constant map: the comparison means something.
    let (m, _) = cpu.estimate(&frame).unwrap();
    let (lo, hi) = m
        .index
        .iter()
        .fold((f32::INFINITY, f32::NEG_INFINITY), |(a, b), &v| {
            (a.min(v), b.max(v))
        });
    assert!(hi - lo > 1.0, "{what}: index range {lo}..{hi}");
}

#[test]
fn fast_path_equals_staged_path_at_defaults() {
    check(
        SweepGeometry::new(96, 24, 24, 0.5),
        SweepParams::default(),
        "defaults",
    );
}

#[test]
fn fast_path_equals_staged_path_with_odd_hypothesis_count() {
    check(
        SweepGeometry::new(90, 19, 13, 0.5),
        SweepParams::default(),
        "N = 13",
    );
}

#[test]
fn fast_path_equals_staged_path_with_options() {
    let geometry = SweepGeometry::new(96, 24, 20, 0.5);
    let mut p = SweepParams::default();
    p.sgm.edge_alpha = 1.5;
    p.regression.window = 3;
    check(geometry, p, "edge-aware SGM, regression window");
    let mut p = SweepParams::default();
    p.cost.radius = 0;
    p.normalize.local_radius = 0;
    p.normalize.prefilter = 0;
    p.sgm.warmup = 200;
    check(
        geometry,
        p,
        "no window, whole-image normalisation, long warm-up",
    );
    let mut p = SweepParams::default();
    p.cost.radius = 3;
    p.sgm.warmup = 0;
    check(geometry, p, "7x7 window, no warm-up");
    let mut p = SweepParams::default();
    p.confidence = p.confidence.disabled();
    check(geometry, p, "no confidence scaling");
    p.confidence = omnislam_core::sweep::ConfidenceParams {
        exclusion: 0,
        floor: 0.3,
        ..Default::default()
    };
    check(geometry, p, "confidence scaling, no exclusion, floor 0.3");
}
