//! Plausibility of a depth map without ground truth: photometric
//! consistency of the cameras' views warped through it.
//!
//! For every ray the estimated inverse depth gives a 3D point; each camera
//! that sees it samples its normalised image there, and the ray's error is
//! the mean truncated absolute difference over camera pairs (the sweep's
//! pointwise cost, without the window). The map's score is the mean over
//! rays seen by at least two cameras. A plausible map must beat every
//! constant-depth map (the same score with one index everywhere) clearly.

use super::{DepthMap, CAMERAS};
use omnislam_core::camera::Rig;
use omnislam_core::sweep::cost::{pair_cost, CostParams};
use omnislam_core::sweep::warp::sample_bilinear;
use omnislam_core::sweep::SweepGeometry;
use rayon::prelude::*;

/// Scores of a map and of the best constant-depth baseline.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Consistency {
    /// Mean photometric error of the estimated map (normalised units).
    pub estimate: f64,
    /// The lowest mean error of a constant-index map.
    pub best_constant: f64,
    /// The index of that constant map.
    pub best_constant_index: f64,
    /// Rays scored (seen by ≥ 2 cameras at the estimate).
    pub rays: usize,
}

/// Mean photometric error of an index map (`index`, `H × W` row-major).
/// `norm[k]` is camera `k`'s normalised image with its size in `sizes[k]`.
pub fn photometric_error(
    rig: &Rig<CAMERAS>,
    geometry: &SweepGeometry,
    norm: &[Vec<f32>],
    sizes: &[(usize, usize)],
    index: impl Fn(usize) -> f64 + Sync,
) -> (f64, usize) {
    let g = &geometry.grid;
    let params = CostParams {
        truncation: 1.0,
        invalid_cost: 0.0,
        radius: 0,
        census_radius: 0,
    };
    let (sum, n) = (0..g.height)
        .into_par_iter()
        .map(|y| {
            let (mut s, mut n) = (0f64, 0usize);
            for x in 0..g.width {
                let inv = geometry.hypotheses.inverse_depth(index(y * g.width + x));
                let ray = g.ray(x as f64, y as f64);
                let mut vals = [f32::NAN; CAMERAS];
                let mut seen = 0;
                for (k, v) in vals.iter_mut().enumerate() {
                    let pose = &rig.poses()[k];
                    let dir = ray - pose.translation * inv;
                    let p_rig = pose.translation + dir;
                    if let Some(px) = rig.project(k, &p_rig) {
                        let (w, h) = sizes[k];
                        *v = sample_bilinear(&norm[k], w, h, px.x as f32, px.y as f32);
                        seen += usize::from(!v.is_nan());
                    }
                }
                if seen >= 2 {
                    s += f64::from(pair_cost(&vals, &params));
                    n += 1;
                }
            }
            (s, n)
        })
        .reduce(|| (0.0, 0), |a, b| (a.0 + b.0, a.1 + b.1));
    (sum / n.max(1) as f64, n)
}

/// Scores `map` against constant maps at 24 indices spread over `0 … N−1`.
pub fn consistency(
    rig: &Rig<CAMERAS>,
    geometry: &SweepGeometry,
    norm: &[Vec<f32>],
    sizes: &[(usize, usize)],
    map: &DepthMap,
) -> Consistency {
    let (estimate, rays) =
        photometric_error(rig, geometry, norm, sizes, |i| f64::from(map.index[i]));
    let max = (geometry.hypotheses.count - 1) as f64;
    let mut best = (f64::INFINITY, 0.0);
    for c in 0..24 {
        let idx = max * c as f64 / 23.0;
        let (e, _) = photometric_error(rig, geometry, norm, sizes, |_| idx);
        if e < best.0 {
            best = (e, idx);
        }
    }
    Consistency {
        estimate,
        best_constant: best.0,
        best_constant_index: best.1,
        rays,
    }
}
