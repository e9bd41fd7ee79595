//! Semi-global matching on the equirectangular grid (Hirschmüller 2008).
//!
//! Along each path direction `r` the cost is aggregated as
//! `L_r(p, d) = C(p, d) + min(L_r(p−r, d), L_r(p−r, d±1) + P1,
//! min_k L_r(p−r, k) + P2) − min_k L_r(p−r, k)`, and the aggregated volume
//! is the sum over paths, `S(p, d) = Σ_r L_r(p, d)`, in the hypothesis-major
//! layout of [`super::VolumeDims`].
//!
//! Longitude wraps around: every path is a set of independent **lines**.
//! Vertical and diagonal paths have `W` lines of `H` steps (line `l` starts
//! at column `l` of the first row and steps `dx` columns per row, modulo
//! `W`); horizontal paths have `H` circular lines (one per row) that start
//! `warmup` columns before column 0 (or `W−1` going left) and only
//! accumulate once they reach it, so the seam at `λ = ±π` carries no start
//! artefact. The Vulkan kernel runs one invocation per line with the same
//! arithmetic.

use super::volume::{check_len, SweepError, VolumeDims};
use core::ops::Range;

/// Lines processed together by the CPU reference (its SIMD width).
pub const SGM_LANES: usize = 8;

/// SGM penalties and the horizontal warm-up.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SgmParams {
    /// Penalty of a one-hypothesis change between neighbours (cost units).
    pub p1: f32,
    /// Penalty of a larger jump (cost units), `≥ p1`.
    pub p2: f32,
    /// Columns a horizontal path runs before it starts accumulating.
    pub warmup: usize,
}

impl Default for SgmParams {
    /// Defaults tuned on `omnislam sim` frames at 640×160×192 with the
    /// default cost and local normalisation (depth note in
    /// `omnislam_sim::depth`). Mean E on the first frame of urban / indoor /
    /// things: `0.3, 2`: 0.34 / 6.10 / 2.30 %; `0.5, 3`: 0.38 / 4.94 / 2.43;
    /// **`0.5, 4`: 0.39 / 4.17 / 2.65**; `0.7, 5`: 0.45 / 4.10 / 2.95;
    /// `1, 8`: 0.53 / 4.78 / 4.17; `1.5, 16`: 0.89 / 4.18 / 4.26. Weaker
    /// penalties leave textureless walls noisy, stronger ones flatten small
    /// objects into the background.
    fn default() -> Self {
        Self {
            p1: 0.5,
            p2: 4.0,
            warmup: 64,
        }
    }
}

impl SgmParams {
    /// `Err` unless `0 ≤ p1 ≤ p2` and both are finite.
    pub fn check(&self) -> Result<(), SweepError> {
        if !(self.p1 >= 0.0 && self.p2 >= self.p1 && self.p2.is_finite()) {
            return Err(SweepError::BadParameter { what: "sgm p1/p2" });
        }
        Ok(())
    }
}

/// One SGM path direction: `dx` columns and `dy` rows per step.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct SgmPath {
    /// Column step, −1, 0 or 1.
    pub dx: i32,
    /// Row step, −1, 0 or 1 (0 only with `dx ≠ 0`).
    pub dy: i32,
}

/// The eight directions: left→right, right→left, down, up, and the four diagonals.
pub const SGM_PATHS: [SgmPath; 8] = [
    SgmPath { dx: 1, dy: 0 },
    SgmPath { dx: -1, dy: 0 },
    SgmPath { dx: 0, dy: 1 },
    SgmPath { dx: 0, dy: -1 },
    SgmPath { dx: 1, dy: 1 },
    SgmPath { dx: -1, dy: 1 },
    SgmPath { dx: 1, dy: -1 },
    SgmPath { dx: -1, dy: -1 },
];

impl SgmPath {
    /// Number of independent lines of this path.
    pub fn lines(&self, dims: &VolumeDims) -> usize {
        if self.dy == 0 {
            dims.height
        } else {
            dims.width
        }
    }

    /// Steps along one line, warm-up included.
    pub fn steps(&self, dims: &VolumeDims, warmup: usize) -> usize {
        if self.dy == 0 {
            dims.width + warmup.min(dims.width)
        } else {
            dims.height
        }
    }

    /// Grid position `(x, y)` of `step` on `line`, and whether that step
    /// accumulates (is past the warm-up).
    #[inline]
    pub fn position(
        &self,
        dims: &VolumeDims,
        warmup: usize,
        line: usize,
        step: usize,
    ) -> (usize, usize, bool) {
        let w = dims.width as i64;
        if self.dy == 0 {
            let warm = warmup.min(dims.width) as i64;
            let s = step as i64 - warm;
            let x = if self.dx > 0 { s } else { w - 1 - s };
            (x.rem_euclid(w) as usize, line, s >= 0)
        } else {
            let y = if self.dy > 0 {
                step
            } else {
                dims.height - 1 - step
            };
            let x = (line as i64 + i64::from(self.dx) * step as i64).rem_euclid(w);
            (x as usize, y, true)
        }
    }

    fn check(&self) -> Result<(), SweepError> {
        let ok = (-1..=1).contains(&self.dx)
            && (-1..=1).contains(&self.dy)
            && (self.dx != 0 || self.dy != 0);
        if !ok {
            return Err(SweepError::BadParameter { what: "sgm path" });
        }
        Ok(())
    }
}

/// Aggregates `cost` (`N × H × W`) along `path` for the lines `lines` and
/// adds `L_r` into `accum` (same shape). `scratch` holds at least
/// `N · SGM_LANES` floats. Lines of one path cover disjoint rays.
pub fn aggregate_path(
    cost: &[f32],
    dims: &VolumeDims,
    params: &SgmParams,
    path: SgmPath,
    lines: Range<usize>,
    scratch: &mut [f32],
    accum: &mut [f32],
) -> Result<(), SweepError> {
    dims.check()?;
    params.check()?;
    path.check()?;
    check_len("cost volume", cost.len(), dims.len())?;
    check_len("aggregated volume", accum.len(), dims.len())?;
    let n = dims.count;
    if scratch.len() < n * SGM_LANES {
        return Err(SweepError::BufferSize {
            what: "sgm scratch",
            needed: n * SGM_LANES,
            got: scratch.len(),
        });
    }
    if lines.end > path.lines(dims) || lines.start > lines.end {
        return Err(SweepError::Range { what: "sgm lines" });
    }
    let hw = dims.slice_len();
    let steps = path.steps(dims, params.warmup);
    let l = &mut scratch[..n * SGM_LANES];
    let (p1, p2) = (params.p1, params.p2);
    let mut l0 = lines.start;
    while l0 < lines.end {
        let nl = SGM_LANES.min(lines.end - l0);
        let mut minp = [0f32; SGM_LANES];
        for step in 0..steps {
            let mut idx = [0usize; SGM_LANES];
            let mut acc = false;
            for (j, id) in idx.iter_mut().enumerate() {
                // Padded lanes repeat the first line and are never written back.
                let line = if j < nl { l0 + j } else { l0 };
                let (x, y, a) = path.position(dims, params.warmup, line, step);
                *id = y * dims.width + x;
                acc = a;
            }
            let mut newmin = [f32::INFINITY; SGM_LANES];
            // `L_r` is added into `accum` in the same pass that computes it,
            // while the hypothesis' cost row is in cache.
            if step == 0 {
                for d in 0..n {
                    let c = &cost[d * hw..(d + 1) * hw];
                    let a = &mut accum[d * hw..(d + 1) * hw];
                    let ld = &mut l[d * SGM_LANES..(d + 1) * SGM_LANES];
                    for j in 0..SGM_LANES {
                        let v = c[idx[j]];
                        ld[j] = v;
                        newmin[j] = newmin[j].min(v);
                        if acc && j < nl {
                            a[idx[j]] += v;
                        }
                    }
                }
            } else {
                let mut prev = [f32::INFINITY; SGM_LANES];
                for d in 0..n {
                    let c = &cost[d * hw..(d + 1) * hw];
                    let a = &mut accum[d * hw..(d + 1) * hw];
                    for j in 0..SGM_LANES {
                        let old = l[d * SGM_LANES + j];
                        let up = if d + 1 < n {
                            l[(d + 1) * SGM_LANES + j]
                        } else {
                            f32::INFINITY
                        };
                        let m = minp[j];
                        let best = old.min(prev[j].min(up) + p1).min(m + p2);
                        let v = c[idx[j]] + best - m;
                        prev[j] = old;
                        l[d * SGM_LANES + j] = v;
                        newmin[j] = newmin[j].min(v);
                        if acc && j < nl {
                            a[idx[j]] += v;
                        }
                    }
                }
            }
            minp = newmin;
        }
        l0 += nl;
    }
    Ok(())
}

/// Aggregates `cost` along all of `paths` (all lines) into `accum`, which is
/// overwritten with their sum.
pub fn aggregate(
    cost: &[f32],
    dims: &VolumeDims,
    params: &SgmParams,
    paths: &[SgmPath],
    scratch: &mut [f32],
    accum: &mut [f32],
) -> Result<(), SweepError> {
    check_len("aggregated volume", accum.len(), dims.len())?;
    accum.iter_mut().for_each(|a| *a = 0.0);
    for &p in paths {
        aggregate_path(cost, dims, params, p, 0..p.lines(dims), scratch, accum)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Plain per-pixel SGM recursion along one line, for reference.
    fn naive_line(costs: &[[f32; 4]], p1: f32, p2: f32) -> [f32; 4] {
        let mut l = costs[0];
        for c in &costs[1..] {
            let m = l.iter().cloned().fold(f32::INFINITY, f32::min);
            let mut nl = [0f32; 4];
            for d in 0..4 {
                let mut best = l[d].min(m + p2);
                if d > 0 {
                    best = best.min(l[d - 1] + p1);
                }
                if d < 3 {
                    best = best.min(l[d + 1] + p1);
                }
                nl[d] = c[d] + best - m;
            }
            l = nl;
        }
        l
    }

    #[test]
    fn every_ray_once_per_path_and_matches_naive_recursion() {
        let dims = VolumeDims::new(12, 5, 4);
        let mut cost = [0f32; 12 * 5 * 4];
        for (i, c) in cost.iter_mut().enumerate() {
            *c = ((i * 7919) % 23) as f32 / 10.0;
        }
        let params = SgmParams {
            p1: 0.1,
            p2: 0.5,
            warmup: 12,
        };
        let mut scratch = [0f32; 4 * SGM_LANES];
        for path in SGM_PATHS {
            // Visiting counts: with zero cost and a single hypothesis change
            // nothing, so count visits via a cost of ones at p1 = p2 = 0.
            let ones = [1f32; 12 * 5 * 4];
            let mut acc = [0f32; 12 * 5 * 4];
            let flat = SgmParams {
                p1: 0.0,
                p2: 0.0,
                warmup: 12,
            };
            aggregate_path(
                &ones,
                &dims,
                &flat,
                path,
                0..path.lines(&dims),
                &mut scratch,
                &mut acc,
            )
            .unwrap();
            assert!(acc.iter().all(|&a| (a - 1.0).abs() < 1e-6), "{path:?}");

            // Value at the end of a vertical/diagonal line against the naive recursion.
            if path.dy != 0 {
                let mut acc = [0f32; 12 * 5 * 4];
                aggregate_path(&cost, &dims, &params, path, 3..4, &mut scratch, &mut acc).unwrap();
                let mut seq = [[0f32; 4]; 5];
                for (s, item) in seq.iter_mut().enumerate() {
                    let (x, y, _) = path.position(&dims, 12, 3, s);
                    for d in 0..4 {
                        item[d] = cost[dims.index(d, y, x)];
                    }
                }
                let want = naive_line(&seq, 0.1, 0.5);
                let (x, y, _) = path.position(&dims, 12, 3, 4);
                for d in 0..4 {
                    assert!((acc[dims.index(d, y, x)] - want[d]).abs() < 1e-5);
                }
            }
        }
    }

    #[test]
    fn horizontal_paths_wrap_without_a_seam() {
        // A constant cost with its minimum at d = 2 stays a constant
        // aggregated cost along the wrapped rows.
        let dims = VolumeDims::new(16, 2, 4);
        let mut cost = [1f32; 16 * 2 * 4];
        for y in 0..2 {
            for x in 0..16 {
                cost[dims.index(2, y, x)] = 0.0;
            }
        }
        let mut acc = [0f32; 16 * 2 * 4];
        let mut scratch = [0f32; 4 * SGM_LANES];
        let p = SgmParams {
            p1: 0.1,
            p2: 0.5,
            warmup: 16,
        };
        aggregate(&cost, &dims, &p, &SGM_PATHS[..2], &mut scratch, &mut acc).unwrap();
        for d in 0..4 {
            let v0 = acc[dims.index(d, 0, 0)];
            for x in 0..16 {
                assert!((acc[dims.index(d, 1, x)] - v0).abs() < 1e-5);
            }
        }
    }
}
