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
pub const SGM_LINE_BATCH: usize = 8;

/// SGM penalties and the horizontal warm-up.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SgmParams {
    /// Penalty of a one-hypothesis change between neighbours (cost units).
    pub p1: f32,
    /// Penalty of a larger jump (cost units), `≥ p1`.
    pub p2: f32,
    /// Columns a horizontal path runs before it starts accumulating.
    pub warmup: usize,
    /// Edge awareness `α` (1 / normalised grey units): with a guide image
    /// `G` ([`edge_guide`]) the jump penalty of the step `q → p` is
    /// `max(p1, p2 / (1 + α·|G(p) − G(q)|))`; `0` = a constant `p2`.
    pub edge_alpha: f32,
}

impl Default for SgmParams {
    /// Defaults tuned on `omnislam sim` frames at 640×160×192 with the
    /// default cost and local normalisation (`docs/depth.md`). Mean E on the first frame of urban / indoor /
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
            edge_alpha: 0.0,
        }
    }
}

impl SgmParams {
    /// `Err` unless `0 ≤ p1 ≤ p2`, both finite, and `edge_alpha ≥ 0` finite.
    pub fn check(&self) -> Result<(), SweepError> {
        if !(self.p1 >= 0.0 && self.p2 >= self.p1 && self.p2.is_finite()) {
            return Err(SweepError::BadParameter { what: "sgm p1/p2" });
        }
        if !(self.edge_alpha >= 0.0 && self.edge_alpha.is_finite()) {
            return Err(SweepError::BadParameter {
                what: "sgm edge_alpha",
            });
        }
        Ok(())
    }

    /// The jump penalty of a step between rays whose guide values are `gq`
    /// and `gp`: `max(p1, p2 / (1 + α·|gp − gq|))`.
    #[inline]
    pub fn edge_p2(&self, gq: f32, gp: f32) -> f32 {
        (self.p2 / (1.0 + self.edge_alpha * (gp - gq).abs())).max(self.p1)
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

/// The guide image of edge-aware SGM, rows `row0 .. row0 + out.len()/W`:
/// for each ray `p`, `d̂` = the arg-min over hypotheses of `cost` (the
/// lowest index among equal minima) and `G(p)` = the mean of the cameras'
/// warped values `views[k][(d̂, p)]` that are not NaN (`0` when none is).
/// `views` are the `N × H × W` warped volumes of [`super::warp`].
pub fn edge_guide(
    cost: &[f32],
    views: &[&[f32]],
    dims: &VolumeDims,
    row0: usize,
    out: &mut [f32],
) -> Result<(), SweepError> {
    dims.check()?;
    check_len("cost volume", cost.len(), dims.len())?;
    for v in views {
        check_len("warped view", v.len(), dims.len())?;
    }
    let w = dims.width;
    let rows = out.len() / w;
    check_len("guide rows", out.len(), rows * w)?;
    if row0.checked_add(rows).is_none_or(|end| end > dims.height) {
        return Err(SweepError::Range { what: "guide rows" });
    }
    let hw = dims.slice_len();
    for (i, o) in out.iter_mut().enumerate() {
        let ray = row0 * w + i;
        let (mut best, mut arg) = (f32::INFINITY, 0usize);
        for d in 0..dims.count {
            let c = cost[d * hw + ray];
            if c < best {
                best = c;
                arg = d;
            }
        }
        let (mut sum, mut k) = (0f32, 0u32);
        for v in views {
            let x = v[arg * hw + ray];
            if !x.is_nan() {
                sum += x;
                k += 1;
            }
        }
        *o = if k == 0 { 0.0 } else { sum / k as f32 };
    }
    Ok(())
}

/// Aggregates `cost` (`N × H × W`) along `path` for the lines `lines` and
/// adds `L_r` into `accum` (same shape). `scratch` holds at least
/// `N · SGM_LINE_BATCH` floats. Lines of one path cover disjoint rays. The jump
/// penalty is the constant `p2` (see [`aggregate_path_guided`]).
pub fn aggregate_path(
    cost: &[f32],
    dims: &VolumeDims,
    params: &SgmParams,
    path: SgmPath,
    lines: Range<usize>,
    scratch: &mut [f32],
    accum: &mut [f32],
) -> Result<(), SweepError> {
    aggregate_path_guided(cost, None, dims, params, path, lines, scratch, accum)
}

/// [`aggregate_path`] with an optional `H × W` guide image ([`edge_guide`]):
/// with a guide and `edge_alpha > 0`, the jump penalty of the step from
/// ray `q` to ray `p` is [`SgmParams::edge_p2`]`(G(q), G(p))`.
#[allow(clippy::too_many_arguments)]
pub fn aggregate_path_guided(
    cost: &[f32],
    guide: Option<&[f32]>,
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
    if let Some(g) = guide {
        check_len("sgm guide", g.len(), dims.slice_len())?;
    }
    let guide = guide.filter(|_| params.edge_alpha > 0.0);
    check_len("aggregated volume", accum.len(), dims.len())?;
    let n = dims.count;
    if scratch.len() < n * SGM_LINE_BATCH {
        return Err(SweepError::BufferSize {
            what: "sgm scratch",
            needed: n * SGM_LINE_BATCH,
            got: scratch.len(),
        });
    }
    if lines.end > path.lines(dims) || lines.start > lines.end {
        return Err(SweepError::Range { what: "sgm lines" });
    }
    let hw = dims.slice_len();
    let steps = path.steps(dims, params.warmup);
    let l = &mut scratch[..n * SGM_LINE_BATCH];
    let (p1, p2) = (params.p1, params.p2);
    let mut l0 = lines.start;
    while l0 < lines.end {
        let nl = SGM_LINE_BATCH.min(lines.end - l0);
        let mut minp = [0f32; SGM_LINE_BATCH];
        let mut previdx = [0usize; SGM_LINE_BATCH];
        for step in 0..steps {
            let mut idx = [0usize; SGM_LINE_BATCH];
            let mut acc = false;
            for (j, id) in idx.iter_mut().enumerate() {
                // Padded lanes repeat the first line and are never written back.
                let line = if j < nl { l0 + j } else { l0 };
                let (x, y, a) = path.position(dims, params.warmup, line, step);
                *id = y * dims.width + x;
                acc = a;
            }
            let mut newmin = [f32::INFINITY; SGM_LINE_BATCH];
            // `L_r` is added into `accum` in the same pass that computes it,
            // while the hypothesis' cost row is in cache.
            if step == 0 {
                for d in 0..n {
                    let c = &cost[d * hw..(d + 1) * hw];
                    let a = &mut accum[d * hw..(d + 1) * hw];
                    let ld = &mut l[d * SGM_LINE_BATCH..(d + 1) * SGM_LINE_BATCH];
                    for j in 0..SGM_LINE_BATCH {
                        let v = c[idx[j]];
                        ld[j] = v;
                        newmin[j] = newmin[j].min(v);
                        if acc && j < nl {
                            a[idx[j]] += v;
                        }
                    }
                }
            } else {
                let mut p2v = [p2; SGM_LINE_BATCH];
                if let Some(g) = guide {
                    for j in 0..SGM_LINE_BATCH {
                        p2v[j] = params.edge_p2(g[previdx[j]], g[idx[j]]);
                    }
                }
                let mut prev = [f32::INFINITY; SGM_LINE_BATCH];
                for d in 0..n {
                    let c = &cost[d * hw..(d + 1) * hw];
                    let a = &mut accum[d * hw..(d + 1) * hw];
                    for j in 0..SGM_LINE_BATCH {
                        let old = l[d * SGM_LINE_BATCH + j];
                        let up = if d + 1 < n {
                            l[(d + 1) * SGM_LINE_BATCH + j]
                        } else {
                            f32::INFINITY
                        };
                        let m = minp[j];
                        let best = old.min(prev[j].min(up) + p1).min(m + p2v[j]);
                        let v = c[idx[j]] + best - m;
                        prev[j] = old;
                        l[d * SGM_LINE_BATCH + j] = v;
                        newmin[j] = newmin[j].min(v);
                        if acc && j < nl {
                            a[idx[j]] += v;
                        }
                    }
                }
            }
            minp = newmin;
            previdx = idx;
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

/// Which half of the eight paths [`aggregate_half_ray_major`] sums.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SgmHalf {
    /// Left→right and the three downward paths, [`SGM_PATHS`]`[0, 2, 4, 5]`,
    /// swept from row 0 to row `H − 1`.
    Down,
    /// Right→left and the three upward paths, [`SGM_PATHS`]`[1, 3, 6, 7]`,
    /// swept from row `H − 1` to row 0.
    Up,
}

impl SgmHalf {
    /// The half's paths in the order their `L_r` are summed: horizontal,
    /// vertical, then the diagonals with `dx = +1` and `dx = −1`.
    pub const fn paths(&self) -> [SgmPath; 4] {
        match self {
            Self::Down => [SGM_PATHS[0], SGM_PATHS[2], SGM_PATHS[4], SGM_PATHS[5]],
            Self::Up => [SGM_PATHS[1], SGM_PATHS[3], SGM_PATHS[6], SGM_PATHS[7]],
        }
    }
}

/// Floats per path state of one ray in the ray-major SGM: `+∞`, the `N`
/// values `L_r(p, ·)`, `+∞`, and their minimum.
const fn state_stride(n: usize) -> usize {
    n + 3
}

/// Floats of scratch [`aggregate_half_ray_major`] needs: `(5·W + 3)·(N + 3)`.
pub const fn half_ray_major_scratch_len(dims: &VolumeDims) -> usize {
    (5 * dims.width + 3) * state_stride(dims.count)
}

#[inline(always)]
fn fmin(a: f32, b: f32) -> f32 {
    // `a < b ? a : b`: one `minps`; equal to `f32::min` without NaN.
    if a < b {
        a
    } else {
        b
    }
}

/// How a path's new `L_r` enters the sum.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Acc {
    /// Warm-up step: not summed.
    Skip,
    /// The half's first path: the sum starts with it.
    Set,
    /// Added to the sum.
    Add,
}

/// The first step of a line: `L_r(p, ·) = C(p, ·)`.
#[inline(always)]
fn first_step(cost: &[f32], out: &mut [f32], acc: &mut [f32], mode: Acc) {
    let n = cost.len();
    let mut mins = [f32::INFINITY; 8];
    let o = &mut out[1..n + 1];
    let mut i = 0;
    while i + 8 <= n {
        for j in 0..8 {
            let c = cost[i + j];
            o[i + j] = c;
            mins[j] = fmin(mins[j], c);
        }
        i += 8;
    }
    for (j, &c) in cost.iter().enumerate().skip(i) {
        o[j] = c;
        mins[0] = fmin(mins[0], c);
    }
    accumulate(o, acc, mode);
    out[0] = f32::INFINITY;
    out[n + 1] = f32::INFINITY;
    out[n + 2] = mins.iter().fold(f32::INFINITY, |m, &v| fmin(m, v));
}

#[inline(always)]
fn accumulate(l: &[f32], acc: &mut [f32], mode: Acc) {
    match mode {
        Acc::Skip => {}
        // `0 + L = L` exactly (L ≥ 0): the hypothesis-major sum starts at 0.
        Acc::Set => acc.copy_from_slice(l),
        Acc::Add => acc.iter_mut().zip(l).for_each(|(a, &v)| *a += v),
    }
}

/// One step of the recursion from the state `prev` (see [`state_stride`])
/// to `out`, with the cost `cost` of the new ray: the same arithmetic, in
/// the same order, as [`aggregate_path_guided`].
// Not inlined: its slices keep their no-alias guarantee, so the loops vectorise.
#[inline(never)]
fn step(prev: &[f32], cost: &[f32], p1: f32, p2: f32, out: &mut [f32], acc: &mut [f32], mode: Acc) {
    let n = cost.len();
    let m = prev[n + 2];
    let mp2 = m + p2;
    let lo = &prev[..n];
    let mid = &prev[1..n + 1];
    let hi = &prev[2..n + 2];
    let o = &mut out[1..n + 1];
    for ((o, &c), ((&l, &md), &h)) in o.iter_mut().zip(cost).zip(lo.iter().zip(mid).zip(hi)) {
        let best = fmin(fmin(md, fmin(l, h) + p1), mp2);
        *o = c + best - m;
    }
    let mn = min8(o);
    accumulate(o, acc, mode);
    out[0] = f32::INFINITY;
    out[n + 1] = f32::INFINITY;
    out[n + 2] = mn;
}

/// The minimum of `v` (no NaN) with 8 running minima (vectorises).
#[inline(always)]
fn min8(v: &[f32]) -> f32 {
    let mut mins = [f32::INFINITY; 8];
    let mut chunks = v.chunks_exact(8);
    for c in &mut chunks {
        for j in 0..8 {
            mins[j] = fmin(mins[j], c[j]);
        }
    }
    for &x in chunks.remainder() {
        mins[0] = fmin(mins[0], x);
    }
    mins.iter().fold(f32::INFINITY, |m, &x| fmin(m, x))
}

/// Four of the eight SGM paths over a **ray-major** cost volume.
///
/// `cost` and `out` are `H × W × N` volumes in the ray-major layout
/// (entry `(n, y, x)` at `(y·W + x)·N + n`, hypotheses contiguous, see
/// [`super::VolumeDims::ray_index`]); `out` is overwritten with
/// `((L_h + L_v) + L_{dx=+1}) + L_{dx=−1}` of the half's paths
/// ([`SgmHalf::paths`]). Each `L_r` is bit-for-bit the value
/// [`aggregate_path_guided`] computes on the hypothesis-major volume, and
/// the sums are taken in the order a hypothesis-major accumulator that
/// starts at zero and adds the four paths in that order would take them, so
/// `Down + Up` equals the two-accumulator sum of the CPU host exactly.
///
/// One sweep over the rows carries the vertical and diagonal paths of the
/// whole row and runs the row's horizontal path (with its warm-up) in
/// place: every step reads and writes `N` contiguous floats. `scratch`
/// holds [`half_ray_major_scratch_len`] floats; `guide` is the optional
/// `H × W` edge guide ([`edge_guide`]) used when `edge_alpha > 0`.
#[allow(clippy::too_many_arguments)]
pub fn aggregate_half_ray_major(
    cost: &[f32],
    guide: Option<&[f32]>,
    dims: &VolumeDims,
    params: &SgmParams,
    half: SgmHalf,
    scratch: &mut [f32],
    out: &mut [f32],
) -> Result<(), SweepError> {
    dims.check()?;
    params.check()?;
    check_len("cost volume", cost.len(), dims.len())?;
    check_len("aggregated volume", out.len(), dims.len())?;
    if let Some(g) = guide {
        check_len("sgm guide", g.len(), dims.slice_len())?;
    }
    let guide = guide.filter(|_| params.edge_alpha > 0.0);
    let need = half_ray_major_scratch_len(dims);
    if scratch.len() < need {
        return Err(SweepError::BufferSize {
            what: "sgm scratch",
            needed: need,
            got: scratch.len(),
        });
    }
    let (w, h, n) = (dims.width, dims.height, dims.count);
    let s = state_stride(n);
    let rs = w * n;
    let (p1, p2) = (params.p1, params.p2);
    let p2_of = |q: usize, p: usize| match guide {
        Some(g) => params.edge_p2(g[q], g[p]),
        None => p2,
    };
    let (hstate, rest) = scratch[..need].split_at_mut(2 * s);
    let (vtmp, rest) = rest.split_at_mut(s);
    let (vert, rest) = rest.split_at_mut(w * s);
    let (diag_a, diag_b) = rest.split_at_mut(2 * w * s);
    let [ph, pv, pa, pb] = half.paths();
    debug_assert!(ph.dy == 0 && pv.dx == 0 && pa.dx == 1 && pb.dx == -1);
    let warm = params.warmup.min(w);
    for r in 0..h {
        let y = if half == SgmHalf::Down { r } else { h - 1 - r };
        let crow = &cost[y * rs..(y + 1) * rs];
        let orow = &mut out[y * rs..(y + 1) * rs];
        // Horizontal path along row `y` (first in the sum).
        let (h0, h1) = hstate.split_at_mut(s);
        let mut cur: &mut [f32] = h0;
        let mut nxt: &mut [f32] = h1;
        let mut prev_x = 0;
        for st in 0..w + warm {
            let (x, _, a) = ph.position(dims, params.warmup, y, st);
            let mode = if a { Acc::Set } else { Acc::Skip };
            let c = &crow[x * n..(x + 1) * n];
            let acc = &mut orow[x * n..(x + 1) * n];
            if st == 0 {
                first_step(c, nxt, acc, mode);
            } else {
                let p2v = p2_of(y * w + prev_x, y * w + x);
                step(cur, c, p1, p2v, nxt, acc, mode);
            }
            core::mem::swap(&mut cur, &mut nxt);
            prev_x = x;
        }
        // Vertical and diagonal paths: the previous row's states.
        let (a_old, a_new) = diag_a.split_at_mut(w * s);
        let (b_old, b_new) = diag_b.split_at_mut(w * s);
        let (a_prev, a_cur, b_prev, b_cur): (&[f32], &mut [f32], &[f32], &mut [f32]) = if r % 2 == 0
        {
            (a_old, a_new, b_old, b_new)
        } else {
            (a_new, a_old, b_new, b_old)
        };
        let yq = if half == SgmHalf::Down {
            y.wrapping_sub(1)
        } else {
            y + 1
        };
        for x in 0..w {
            let c = &crow[x * n..(x + 1) * n];
            let acc = &mut orow[x * n..(x + 1) * n];
            let vs = &mut vert[x * s..(x + 1) * s];
            let ac = &mut a_cur[x * s..(x + 1) * s];
            let bc = &mut b_cur[x * s..(x + 1) * s];
            if r == 0 {
                first_step(c, vs, acc, Acc::Add);
                first_step(c, ac, acc, Acc::Add);
                first_step(c, bc, acc, Acc::Add);
                continue;
            }
            let p = y * w + x;
            // Vertical: from (x, yq), in place through a copy.
            let xa = if x == 0 { w - 1 } else { x - 1 };
            let xb = if x + 1 == w { 0 } else { x + 1 };
            vtmp.copy_from_slice(vs);
            step(vtmp, c, p1, p2_of(yq * w + x, p), vs, acc, Acc::Add);
            step(
                &a_prev[xa * s..(xa + 1) * s],
                c,
                p1,
                p2_of(yq * w + xa, p),
                ac,
                acc,
                Acc::Add,
            );
            step(
                &b_prev[xb * s..(xb + 1) * s],
                c,
                p1,
                p2_of(yq * w + xb, p),
                bc,
                acc,
                Acc::Add,
            );
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Plain per-pixel SGM recursion along one line, for reference.
    fn naive_line(costs: &[[f32; 4]], p1: f32, p2: f32) -> [f32; 4] {
        naive_line_p2(costs, p1, &[p2; 8])
    }

    /// The naive recursion with the jump penalty `p2s[s]` at step `s`.
    fn naive_line_p2(costs: &[[f32; 4]], p1: f32, p2s: &[f32]) -> [f32; 4] {
        let mut l = costs[0];
        for (s, c) in costs.iter().enumerate().skip(1) {
            let p2 = p2s[s];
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
            edge_alpha: 0.0,
        };
        let mut scratch = [0f32; 4 * SGM_LINE_BATCH];
        for path in SGM_PATHS {
            // Visiting counts: with zero cost and a single hypothesis change
            // nothing, so count visits via a cost of ones at p1 = p2 = 0.
            let ones = [1f32; 12 * 5 * 4];
            let mut acc = [0f32; 12 * 5 * 4];
            let flat = SgmParams {
                p1: 0.0,
                p2: 0.0,
                warmup: 12,
                edge_alpha: 0.0,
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
    fn edge_aware_penalty_and_guide() {
        let dims = VolumeDims::new(12, 5, 4);
        let mut cost = [0f32; 12 * 5 * 4];
        for (i, c) in cost.iter_mut().enumerate() {
            *c = ((i * 7919) % 23) as f32 / 10.0;
        }
        // Guide: a value per ray that changes from row to row.
        let guide: [f32; 60] = core::array::from_fn(|i| ((i * 13) % 7) as f32 * 0.3);
        let params = SgmParams {
            p1: 0.1,
            p2: 0.9,
            warmup: 12,
            edge_alpha: 2.0,
        };
        assert_eq!(params.edge_p2(0.0, 0.0), 0.9);
        assert!((params.edge_p2(1.0, 0.0) - 0.3).abs() < 1e-6);
        assert_eq!(params.edge_p2(0.0, 100.0), 0.1);
        let mut scratch = [0f32; 4 * SGM_LINE_BATCH];
        for path in [SGM_PATHS[2], SGM_PATHS[5]] {
            let mut acc = [0f32; 12 * 5 * 4];
            aggregate_path_guided(
                &cost,
                Some(&guide),
                &dims,
                &params,
                path,
                3..4,
                &mut scratch,
                &mut acc,
            )
            .unwrap();
            let mut seq = [[0f32; 4]; 5];
            let mut p2s = [0f32; 5];
            for (s, item) in seq.iter_mut().enumerate() {
                let (x, y, _) = path.position(&dims, 12, 3, s);
                for d in 0..4 {
                    item[d] = cost[dims.index(d, y, x)];
                }
                if s > 0 {
                    let (qx, qy, _) = path.position(&dims, 12, 3, s - 1);
                    p2s[s] = params.edge_p2(guide[qy * 12 + qx], guide[y * 12 + x]);
                }
            }
            let want = naive_line_p2(&seq, 0.1, &p2s);
            let (x, y, _) = path.position(&dims, 12, 3, 4);
            for d in 0..4 {
                assert!((acc[dims.index(d, y, x)] - want[d]).abs() < 1e-5);
            }
        }
        // The guide: warped values at the cost's arg-min, NaN skipped.
        let dims = VolumeDims::new(1, 2, 3);
        let cost = [0.5, 0.2, 0.1, 0.2, 0.3, 0.9];
        let a = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0];
        let b = [f32::NAN, f32::NAN, 1.0, f32::NAN, 0.0, 0.0];
        let mut g = [0f32; 2];
        edge_guide(&cost, &[&a, &b], &dims, 0, &mut g).unwrap();
        assert_eq!(g, [2.0, 2.0]);
        assert!(edge_guide(&cost, &[&a[..4]], &dims, 0, &mut g).is_err());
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
        let mut scratch = [0f32; 4 * SGM_LINE_BATCH];
        let p = SgmParams {
            p1: 0.1,
            p2: 0.5,
            warmup: 16,
            edge_alpha: 0.0,
        };
        aggregate(&cost, &dims, &p, &SGM_PATHS[..2], &mut scratch, &mut acc).unwrap();
        for d in 0..4 {
            let v0 = acc[dims.index(d, 0, 0)];
            for x in 0..16 {
                assert!((acc[dims.index(d, 1, x)] - v0).abs() < 1e-5);
            }
        }
    }

    #[test]
    fn ray_major_halves_equal_the_hypothesis_major_paths() {
        const W: usize = 12;
        const H: usize = 5;
        const N: usize = 6;
        let dims = VolumeDims::new(W, H, N);
        let mut cost = [0f32; W * H * N];
        for (i, c) in cost.iter_mut().enumerate() {
            *c = ((i * 7919) % 23) as f32 / 10.0;
        }
        let mut rm = [0f32; W * H * N];
        for n in 0..N {
            for y in 0..H {
                for x in 0..W {
                    rm[dims.ray_index(n, y, x)] = cost[dims.index(n, y, x)];
                }
            }
        }
        let guide: [f32; W * H] = core::array::from_fn(|i| ((i * 13) % 7) as f32 * 0.3);
        let mut scratch = [0f32; N * SGM_LINE_BATCH];
        let mut hs = [0f32; (5 * W + 3) * (N + 3)];
        assert_eq!(hs.len(), half_ray_major_scratch_len(&dims));
        for (alpha, warmup) in [(0.0, 5), (1.5, 12), (0.0, 0)] {
            let params = SgmParams {
                p1: 0.2,
                p2: 0.9,
                warmup,
                edge_alpha: alpha,
            };
            for half in [SgmHalf::Down, SgmHalf::Up] {
                let mut want = [0f32; W * H * N];
                for p in half.paths() {
                    aggregate_path_guided(
                        &cost,
                        Some(&guide),
                        &dims,
                        &params,
                        p,
                        0..p.lines(&dims),
                        &mut scratch,
                        &mut want,
                    )
                    .unwrap();
                }
                let mut got = [0f32; W * H * N];
                aggregate_half_ray_major(
                    &rm,
                    Some(&guide),
                    &dims,
                    &params,
                    half,
                    &mut hs,
                    &mut got,
                )
                .unwrap();
                for n in 0..N {
                    for y in 0..H {
                        for x in 0..W {
                            let (g, w) = (got[dims.ray_index(n, y, x)], want[dims.index(n, y, x)]);
                            assert_eq!(
                                g.to_bits(),
                                w.to_bits(),
                                "{half:?} ({n}, {y}, {x}): {g} vs {w}"
                            );
                        }
                    }
                }
            }
        }
        let mut short = [0f32; 10];
        let mut got = [0f32; W * H * N];
        let p = SgmParams::default();
        assert!(
            aggregate_half_ray_major(&rm, None, &dims, &p, SgmHalf::Up, &mut short, &mut got)
                .is_err()
        );
    }
}
