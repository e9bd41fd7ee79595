//! The sweep on both real samples of `../shared/data` (no ground truth):
//! it runs, gives finite maps within the index range, and the maps are
//! plausible — the cameras' views warped through the estimated depth agree
//! photometrically clearly better than through the best constant depth.
//!
//! "Clearly better" is at least 10 % lower error than every one of 24
//! constant-index maps (measured with the default locally normalised
//! images: sunny_single 0.438 vs 0.557, itbt_sample 0.380 vs 0.463; the
//! floor is sensor noise and calibration error).
//!
//! A reduced 160×40×48 sweep (plausibility does not depend on the grid
//! size). Skipped loudly without the samples; a failure under `CI=true`.

use omnislam_core::sweep::{SweepGeometry, SweepParams};
use omnislam_sim::dataset::Dataset;
use omnislam_sim::depth::photometric::consistency;
use omnislam_sim::depth::{cpu, frame_of, CpuSweep};
use omnislam_sim::samples::sample;

fn plausible(name: &str) {
    let Some(dir) = sample(name) else { return };
    let ds = Dataset::open(&dir).unwrap();
    assert!(!ds.is_empty(), "{name}: no frames");
    let rig = ds.config.rig().unwrap();
    let geometry = SweepGeometry::new(160, 40, 48, ds.config.min_depth);
    let sweep = CpuSweep::new(&rig, geometry, SweepParams::default()).unwrap();
    let images = ds.load_frame_set(0).unwrap();
    let frame = frame_of(&images).unwrap();
    let (map, _) = sweep.estimate(&frame).unwrap();
    let max = (geometry.hypotheses.count - 1) as f32;
    assert!(map.index.iter().all(|v| (0.0..=max).contains(v)), "{name}");
    assert!(map.confidence.iter().all(|c| (0.0..=1.0).contains(c)));
    let norm = cpu::normalize_frame(sweep.masks(), &frame, &sweep.params().normalize).unwrap();
    let sizes: Vec<(usize, usize)> = images.iter().map(|i| (i.width, i.height)).collect();
    let c = consistency(&rig, &geometry, &norm, &sizes, &map);
    eprintln!(
        "{name}: photometric error {:.3} (estimate) vs {:.3} (best constant index {:.1}), {} rays",
        c.estimate, c.best_constant, c.best_constant_index, c.rays
    );
    assert!(
        c.rays * 4 > geometry.grid.len(),
        "{name}: only {} rays seen twice",
        c.rays
    );
    assert!(
        c.estimate < 0.9 * c.best_constant,
        "{name}: estimate {:.3} is not clearly better than constant depth {:.3}",
        c.estimate,
        c.best_constant
    );
}

#[test]
fn itbt_sample_is_plausible() {
    plausible("itbt_sample");
}

#[test]
fn sunny_single_is_plausible() {
    plausible("sunny_single");
}
