//! Matching cost on the warped images: truncated absolute differences of the
//! normalised intensities over all camera pairs, averaged over a window.
//!
//! Two steps, each a kernel on the GPU:
//! 1. [`pointwise_cost`]: for each entry `(n, y, x)` the mean over all pairs
//!    of cameras that see it of `min(|Iₐ − I_b|, truncation)`; entries seen by
//!    fewer than two cameras get the defined low-confidence cost
//!    `invalid_cost` (the same for every hypothesis, so it favours none).
//! 2. [`box_filter_x`] then [`box_filter_y`]: the mean over a
//!    `(2r+1) × (2r+1)` window on the equirectangular grid, wrapping around
//!    in longitude and shrinking at the top and bottom rows.
//!
//! Why this cost: on images normalised over a local window (see
//! [`super::normalize`]) a truncated AD removes the simulator's gain and
//! vignetting differences between cameras at a fraction of the price of
//! census or ZNCC (which were not measured); the figures are in
//! `docs/depth.md`.

use super::volume::{check_len, SweepError, VolumeDims};
use super::warp::sample_bilinear;

/// Parameters of the matching cost.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CostParams {
    /// Truncation of one pair's absolute difference (normalised units).
    pub truncation: f32,
    /// Cost of an entry seen by fewer than two cameras (normalised units).
    pub invalid_cost: f32,
    /// Window radius `r` (window `(2r+1)²` rays).
    pub radius: usize,
    /// `0`: the pointwise cost is the truncated AD ([`pair_cost`]); `1` or
    /// `2`: a census cost over `(2c+1)² − 1` neighbours instead
    /// ([`census_cost_slice`]).
    pub census_radius: usize,
}

impl Default for CostParams {
    /// Defaults measured on the simulator (`docs/depth.md`).
    fn default() -> Self {
        Self {
            truncation: 1.0,
            invalid_cost: 0.6,
            radius: 2,
            census_radius: 0,
        }
    }
}

impl CostParams {
    /// `Err` unless the parameters are finite and positive.
    pub fn check(&self) -> Result<(), SweepError> {
        if !(self.truncation > 0.0 && self.truncation.is_finite()) {
            return Err(SweepError::BadParameter { what: "truncation" });
        }
        if !(self.invalid_cost >= 0.0 && self.invalid_cost.is_finite()) {
            return Err(SweepError::BadParameter {
                what: "invalid_cost",
            });
        }
        if self.census_radius > 2 {
            return Err(SweepError::BadParameter {
                what: "census_radius",
            });
        }
        Ok(())
    }
}

/// Census cost of one hypothesis slice: `views[k]` is camera `k`'s warped
/// `width × height` slice (NaN = not seen). For each ray and camera whose
/// value `v` is not NaN, the census bits compare `v` with its neighbours
/// `(y + dy, x + dx)`, `|dx|, |dy| ≤ c`, `(dx, dy) ≠ 0` (the column wraps
/// around, the row is clamped into the grid): bit = `neighbour < v` (a NaN
/// neighbour gives 0). The cost is the mean over camera pairs of
/// `popcount(bitsₐ ⊕ bits_b) / ((2c+1)² − 1)`; `invalid_cost` with fewer
/// than two cameras. At most 8 cameras, `1 ≤ c ≤ 2`.
pub fn census_cost_slice(
    views: &[&[f32]],
    width: usize,
    height: usize,
    params: &CostParams,
    out: &mut [f32],
) -> Result<(), SweepError> {
    params.check()?;
    let c = params.census_radius;
    if c == 0 || width < 2 * c + 1 || height == 0 {
        return Err(SweepError::BadParameter {
            what: "census_radius",
        });
    }
    if views.len() > 8 {
        return Err(SweepError::BadParameter { what: "cameras" });
    }
    check_len("census slice", out.len(), width * height)?;
    for v in views {
        check_len("warped view", v.len(), out.len())?;
    }
    let nbits = ((2 * c + 1) * (2 * c + 1) - 1) as f32;
    let ci = c as i64;
    for y in 0..height {
        for x in 0..width {
            let i = y * width + x;
            let mut bits = [0u32; 8];
            let mut valid = [false; 8];
            for (k, v) in views.iter().enumerate() {
                let centre = v[i];
                if centre.is_nan() {
                    continue;
                }
                valid[k] = true;
                let mut b = 0u32;
                let mut bit = 0;
                for dy in -ci..=ci {
                    let yy = (y as i64 + dy).clamp(0, height as i64 - 1) as usize;
                    for dx in -ci..=ci {
                        if dx == 0 && dy == 0 {
                            continue;
                        }
                        let xx = (x as i64 + dx).rem_euclid(width as i64) as usize;
                        if v[yy * width + xx] < centre {
                            b |= 1 << bit;
                        }
                        bit += 1;
                    }
                }
                bits[k] = b;
            }
            let (mut sum, mut pairs) = (0f32, 0u32);
            for a in 0..views.len() {
                if !valid[a] {
                    continue;
                }
                for b in a + 1..views.len() {
                    if valid[b] {
                        sum += (bits[a] ^ bits[b]).count_ones() as f32 / nbits;
                        pairs += 1;
                    }
                }
            }
            out[i] = if pairs == 0 {
                params.invalid_cost
            } else {
                sum / pairs as f32
            };
        }
    }
    Ok(())
}

/// The pointwise cost of one entry from the cameras' warped values (NaN =
/// not seen).
#[inline]
pub fn pair_cost(values: &[f32], params: &CostParams) -> f32 {
    let (mut sum, mut pairs) = (0f32, 0u32);
    for (a, &va) in values.iter().enumerate() {
        if va.is_nan() {
            continue;
        }
        for &vb in &values[a + 1..] {
            if !vb.is_nan() {
                sum += (va - vb).abs().min(params.truncation);
                pairs += 1;
            }
        }
    }
    if pairs == 0 {
        params.invalid_cost
    } else {
        sum / pairs as f32
    }
}

/// Pointwise cost of every entry: `views[k][i]` is camera `k`'s warped value
/// of entry `i` (NaN = not seen); `out[i]` receives the cost. Every view must
/// have `out.len()` entries; at most 8 cameras.
pub fn pointwise_cost(
    views: &[&[f32]],
    params: &CostParams,
    out: &mut [f32],
) -> Result<(), SweepError> {
    params.check()?;
    if views.len() > 8 {
        return Err(SweepError::BadParameter { what: "cameras" });
    }
    for v in views {
        check_len("warped view", v.len(), out.len())?;
    }
    let mut vals = [f32::NAN; 8];
    let k = views.len();
    for (i, o) in out.iter_mut().enumerate() {
        for (c, v) in views.iter().enumerate() {
            vals[c] = v[i];
        }
        *o = pair_cost(&vals[..k], params);
    }
    Ok(())
}

/// Horizontal box mean of radius `radius` over rows of `width` entries,
/// wrapping around (longitude is periodic). `input` and `out` hold the same
/// whole number of rows.
pub fn box_filter_x(
    input: &[f32],
    width: usize,
    radius: usize,
    out: &mut [f32],
) -> Result<(), SweepError> {
    if width == 0 || 2 * radius + 1 > width {
        return Err(SweepError::BadParameter { what: "radius" });
    }
    check_len("box filter output", out.len(), input.len())?;
    check_len("box filter rows", input.len(), input.len() / width * width)?;
    let inv = 1.0 / (2 * radius + 1) as f32;
    for (row, orow) in input.chunks_exact(width).zip(out.chunks_exact_mut(width)) {
        box_row(row, radius, inv, orow);
    }
    Ok(())
}

/// One row of [`box_filter_x`]: `out[x] = (Σ_{d=0}^{2r} row[(x + d − r) mod W])·inv`,
/// summed from `d = 0` upwards (the wrap only at the row's ends). Needs
/// `2r + 1 ≤ W`.
#[inline]
fn box_row(row: &[f32], radius: usize, inv: f32, out: &mut [f32]) {
    let width = row.len();
    let edge = |x: usize| {
        let mut s = 0f32;
        for d in 0..=2 * radius {
            s += row[(x + width + d - radius) % width];
        }
        s * inv
    };
    let lo = radius.min(width);
    let hi = width.saturating_sub(radius).max(lo);
    for (x, o) in out.iter_mut().enumerate().take(lo) {
        *o = edge(x);
    }
    // Interior: tap by tap over the columns (vectorises), same order of sums.
    let inner = &mut out[lo..hi];
    inner.iter_mut().for_each(|o| *o = 0.0);
    for d in 0..=2 * radius {
        let src = &row[lo + d - radius..hi + d - radius];
        inner.iter_mut().zip(src).for_each(|(o, &v)| *o += v);
    }
    inner.iter_mut().for_each(|o| *o *= inv);
    for (x, o) in out.iter_mut().enumerate().skip(hi) {
        *o = edge(x);
    }
}

/// Vertical box mean of radius `radius` over whole `width × height` slices;
/// near the top and bottom rows the window shrinks to the rows that exist.
pub fn box_filter_y(
    input: &[f32],
    width: usize,
    height: usize,
    radius: usize,
    out: &mut [f32],
) -> Result<(), SweepError> {
    if width == 0 || height == 0 {
        return Err(SweepError::BadDims);
    }
    let slice = width * height;
    check_len("box filter output", out.len(), input.len())?;
    check_len(
        "box filter slices",
        input.len(),
        input.len() / slice * slice,
    )?;
    for (s, o) in input.chunks_exact(slice).zip(out.chunks_exact_mut(slice)) {
        for y in 0..height {
            let y0 = y.saturating_sub(radius);
            let y1 = (y + radius).min(height - 1);
            let inv = 1.0 / (y1 - y0 + 1) as f32;
            let orow = &mut o[y * width..(y + 1) * width];
            // Row by row over the columns (vectorises), the same order of sums.
            orow.iter_mut().for_each(|v| *v = 0.0);
            for yy in y0..=y1 {
                let src = &s[yy * width..(yy + 1) * width];
                orow.iter_mut().zip(src).for_each(|(v, &a)| *v += a);
            }
            orow.iter_mut().for_each(|v| *v *= inv);
        }
    }
    Ok(())
}

/// One camera as [`cost_rows_ray_major`] reads it.
#[derive(Clone, Copy, Debug)]
pub struct WarpSource<'a> {
    /// The normalised image, `width × height`, row-major.
    pub image: &'a [f32],
    /// Image columns.
    pub width: usize,
    /// Image rows.
    pub height: usize,
    /// The camera's lookup table, `N × H × W × 2` floats in the
    /// hypothesis-major layout of [`super::lookup`] (pixels, NaN = unseen).
    pub lut: &'a [f32],
}

/// Hypotheses handled together by [`cost_rows_ray_major`] (the block of its
/// in-cache transpose).
const COST_BLOCK: usize = 8;

/// Floats of scratch [`cost_rows_ray_major`] needs for `cameras` cameras:
/// `(2r + 1)·W·N` for the box-filtered rows around the output row plus
/// `(cameras + 11)·W`.
pub const fn ray_cost_scratch_len(dims: &VolumeDims, radius: usize, cameras: usize) -> usize {
    (2 * radius + 1) * dims.width * dims.count + (cameras + 3 + COST_BLOCK) * dims.width
}

/// The matching cost of rows `row0 .. row0 + out.len()/(W·N)` straight from
/// the cameras' normalised images and lookup tables, written **ray-major**
/// (entry `(n, y, x)` at `((y − row0)·W + x)·N + n`, see
/// [`VolumeDims::ray_index`]).
///
/// Per entry it is exactly [`super::warp::warp`] of every camera, then
/// [`pointwise_cost`], [`box_filter_x`] and [`box_filter_y`] with the same
/// arithmetic in the same order (the same bits as those stages on the
/// hypothesis-major volumes), but the warped values never leave the cache:
/// each grid row is warped, costed and filtered along `x` for all
/// hypotheses into a ring of `2r + 1` rows, from which the vertical mean
/// of an output row is taken. Rows within `r` of the range are computed
/// too (a caller splitting the rows over threads recomputes those).
/// Only the truncated-AD cost (`census_radius = 0`); at most 8 cameras.
/// `scratch` holds [`ray_cost_scratch_len`] floats.
pub fn cost_rows_ray_major(
    cams: &[WarpSource<'_>],
    dims: &VolumeDims,
    params: &CostParams,
    row0: usize,
    scratch: &mut [f32],
    out: &mut [f32],
) -> Result<(), SweepError> {
    dims.check()?;
    params.check()?;
    if params.census_radius != 0 {
        return Err(SweepError::BadParameter {
            what: "census_radius",
        });
    }
    let (w, h, n) = (dims.width, dims.height, dims.count);
    let r = params.radius;
    if cams.len() > 8 {
        return Err(SweepError::BadParameter { what: "cameras" });
    }
    if r > 0 && 2 * r + 1 > w {
        return Err(SweepError::BadParameter { what: "radius" });
    }
    let rs = w * n;
    let rows = out.len() / rs;
    check_len("cost rows", out.len(), rows * rs)?;
    if row0.checked_add(rows).is_none_or(|end| end > h) {
        return Err(SweepError::Range { what: "cost rows" });
    }
    for c in cams {
        if c.width == 0 || c.height == 0 {
            return Err(SweepError::BadDims);
        }
        check_len("image", c.image.len(), c.width * c.height)?;
        check_len("lookup table", c.lut.len(), 2 * dims.len())?;
    }
    let need = ray_cost_scratch_len(dims, r, cams.len());
    if scratch.len() < need {
        return Err(SweepError::BufferSize {
            what: "cost scratch",
            needed: need,
            got: scratch.len(),
        });
    }
    let slots = 2 * r + 1;
    let (ring, rest) = scratch[..need].split_at_mut(slots * rs);
    let (block, rest) = rest.split_at_mut(COST_BLOCK * w);
    let (warped, rest) = rest.split_at_mut(cams.len() * w);
    let (point, rest) = rest.split_at_mut(w);
    let (sum, cnt) = rest.split_at_mut(w);
    let cnt = &mut cnt[..w];
    let hw = dims.slice_len();
    let inv_x = 1.0 / slots as f32;
    let trunc = params.truncation;
    let mut next_src = row0.saturating_sub(r);
    for y in row0..row0 + rows {
        let y0 = y.saturating_sub(r);
        let y1 = (y + r).min(h - 1);
        // Box-filtered rows up to `y1` into the ring.
        while next_src <= y1 {
            let yy = next_src;
            let dst = &mut ring[(yy % slots) * rs..(yy % slots + 1) * rs];
            let mut n0 = 0;
            while n0 < n {
                let nb = COST_BLOCK.min(n - n0);
                for b in 0..nb {
                    let e0 = (n0 + b) * hw + yy * w;
                    for (c, wrow) in cams.iter().zip(warped.chunks_exact_mut(w)) {
                        let lut = &c.lut[2 * e0..2 * (e0 + w)];
                        for (o, p) in wrow.iter_mut().zip(lut.chunks_exact(2)) {
                            *o = sample_bilinear(c.image, c.width, c.height, p[0], p[1]);
                        }
                    }
                    // `pair_cost` over the cameras, column-parallel: pairs in
                    // the same order, unseen pairs adding +0.
                    sum.iter_mut().for_each(|v| *v = 0.0);
                    cnt.iter_mut().for_each(|v| *v = 0.0);
                    for a in 0..cams.len() {
                        for bb in a + 1..cams.len() {
                            let (wa, wb) =
                                (&warped[a * w..(a + 1) * w], &warped[bb * w..(bb + 1) * w]);
                            for x in 0..w {
                                let (va, vb) = (wa[x], wb[x]);
                                // `t` is finite even for NaN (`min` drops it);
                                // `t·0 = +0` leaves the sum's bits alone.
                                let ok = f32::from(u8::from(!(va.is_nan() || vb.is_nan())));
                                let t = (va - vb).abs().min(trunc);
                                sum[x] += t * ok;
                                cnt[x] += ok;
                            }
                        }
                    }
                    for x in 0..w {
                        point[x] = if cnt[x] == 0.0 {
                            params.invalid_cost
                        } else {
                            sum[x] / cnt[x]
                        };
                    }
                    let brow = &mut block[b * w..(b + 1) * w];
                    if r == 0 {
                        brow.copy_from_slice(point);
                    } else {
                        box_row(point, r, inv_x, brow);
                    }
                }
                // Transpose the block into the ray-major row.
                for x in 0..w {
                    let o = &mut dst[x * n + n0..x * n + n0 + nb];
                    for (b, ov) in o.iter_mut().enumerate() {
                        *ov = block[b * w + x];
                    }
                }
                n0 += nb;
            }
            next_src += 1;
        }
        // Vertical mean of rows `y0 ..= y1` (the window shrinks at the edges).
        let orow = &mut out[(y - row0) * rs..(y - row0 + 1) * rs];
        orow.iter_mut().for_each(|v| *v = 0.0);
        for yy in y0..=y1 {
            let src = &ring[(yy % slots) * rs..(yy % slots + 1) * rs];
            orow.iter_mut().zip(src).for_each(|(o, &v)| *o += v);
        }
        if r > 0 {
            let inv_y = 1.0 / (y1 - y0 + 1) as f32;
            orow.iter_mut().for_each(|v| *v *= inv_y);
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pairs_truncation_and_invalid() {
        let p = CostParams {
            truncation: 1.0,
            invalid_cost: 0.7,
            radius: 1,
            census_radius: 0,
        };
        assert_eq!(pair_cost(&[0.0, 0.5, f32::NAN], &p), 0.5);
        assert_eq!(pair_cost(&[0.0, 3.0], &p), 1.0);
        assert_eq!(pair_cost(&[0.0, 0.2, 0.6], &p), (0.2 + 0.6 + 0.4) / 3.0);
        assert_eq!(pair_cost(&[0.0, f32::NAN, f32::NAN], &p), 0.7);
        let a = [0.0, 1.0, f32::NAN];
        let b = [0.5, f32::NAN, f32::NAN];
        let mut out = [0f32; 3];
        pointwise_cost(&[&a, &b], &p, &mut out).unwrap();
        assert_eq!(out, [0.5, 0.7, 0.7]);
        assert!(pointwise_cost(&[&a, &b[..2]], &p, &mut out).is_err());
    }

    #[test]
    fn census_counts_differing_bits() {
        // 3 × 3 slices, census radius 1 (8 bits) at the centre ray.
        let p = CostParams {
            census_radius: 1,
            ..CostParams::default()
        };
        let a = [0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0];
        let mut b = a;
        b[0] = 5.0; // one neighbour no longer below the centre
        let n = [f32::NAN; 9];
        let mut out = [0f32; 9];
        census_cost_slice(&[&a, &b, &n], 3, 3, &p, &mut out).unwrap();
        // The centre: neighbour (0, 0) is seen at offsets (-1, -1) only.
        assert!((out[4] - 1.0 / 8.0).abs() < 1e-6);
        census_cost_slice(&[&a, &n, &n], 3, 3, &p, &mut out).unwrap();
        assert!(out.iter().all(|&c| c == p.invalid_cost));
        let q = CostParams {
            census_radius: 3,
            ..p
        };
        assert!(census_cost_slice(&[&a, &b], 3, 3, &q, &mut out).is_err());
    }

    #[test]
    fn box_filters_wrap_and_shrink() {
        let row = [1.0, 0.0, 0.0, 0.0, 0.0, 2.0];
        let mut out = [0f32; 6];
        box_filter_x(&row, 6, 1, &mut out).unwrap();
        assert!((out[0] - 1.0).abs() < 1e-6); // 2 + 1 + 0 wraps
        assert!((out[5] - 1.0).abs() < 1e-6);
        assert!((out[2] - 0.0).abs() < 1e-6);
        let col = [3.0, 0.0, 6.0]; // width 1, height 3
        let mut o = [0f32; 3];
        box_filter_y(&col, 1, 3, 1, &mut o).unwrap();
        assert_eq!(o, [1.5, 3.0, 3.0]);
        assert!(box_filter_x(&row, 6, 3, &mut out).is_err());
    }

    #[test]
    fn fused_ray_major_cost_equals_the_staged_stages() {
        const W: usize = 8;
        const H: usize = 4;
        const N: usize = 3;
        const IW: usize = 6;
        const IH: usize = 5;
        let dims = VolumeDims::new(W, H, N);
        let imgs: [[f32; IW * IH]; 3] = core::array::from_fn(|k| {
            core::array::from_fn(|i| (((i + 3 * k) * 37) % 17) as f32 / 4.0 - 2.0)
        });
        let luts: [[f32; 2 * W * H * N]; 3] = core::array::from_fn(|k| {
            core::array::from_fn(|i| {
                let e = i / 2;
                if (e + k) % 7 == 0 {
                    f32::NAN
                } else if i % 2 == 0 {
                    ((e * 13 + k * 5) % 67) as f32 / 10.0 - 0.5
                } else {
                    ((e * 29 + k * 3) % 53) as f32 / 10.0 - 0.5
                }
            })
        });
        for radius in [0, 1] {
            let p = CostParams {
                radius,
                ..CostParams::default()
            };
            // Staged: warp, pointwise cost, box x, box y (hypothesis-major).
            let mut warped = [[0f32; W * H * N]; 3];
            for k in 0..3 {
                crate::sweep::warp::warp(&imgs[k], IW, IH, &luts[k], &mut warped[k]).unwrap();
            }
            let mut want = [0f32; W * H * N];
            pointwise_cost(&[&warped[0], &warped[1], &warped[2]], &p, &mut want).unwrap();
            if radius > 0 {
                let mut tmp = [0f32; W * H * N];
                box_filter_x(&want, W, radius, &mut tmp).unwrap();
                box_filter_y(&tmp, W, H, radius, &mut want).unwrap();
            }
            let cams: [WarpSource<'_>; 3] = core::array::from_fn(|k| WarpSource {
                image: &imgs[k],
                width: IW,
                height: IH,
                lut: &luts[k],
            });
            let mut scratch = [0f32; 3 * W * H * N + 14 * W];
            assert!(scratch.len() >= ray_cost_scratch_len(&dims, radius, 3));
            // All rows at once, and rows 1..3 alone.
            let mut got = [0f32; W * H * N];
            cost_rows_ray_major(&cams, &dims, &p, 0, &mut scratch, &mut got).unwrap();
            let mut part = [0f32; 2 * W * N];
            cost_rows_ray_major(&cams, &dims, &p, 1, &mut scratch, &mut part).unwrap();
            for n in 0..N {
                for y in 0..H {
                    for x in 0..W {
                        let w = want[dims.index(n, y, x)];
                        let g = got[dims.ray_index(n, y, x)];
                        assert_eq!(g.to_bits(), w.to_bits(), "r {radius} ({n}, {y}, {x})");
                        if (1..3).contains(&y) {
                            let g = part[dims.ray_index(n, y - 1, x)];
                            assert_eq!(g.to_bits(), w.to_bits(), "rows 1..3 ({n}, {y}, {x})");
                        }
                    }
                }
            }
        }
        let cams = [WarpSource {
            image: &imgs[0],
            width: IW,
            height: IH,
            lut: &luts[0][..10],
        }];
        let mut scratch = [0f32; 3 * W * H * N + 14 * W];
        let mut got = [0f32; W * H * N];
        let p = CostParams::default();
        assert!(cost_rows_ray_major(&cams, &dims, &p, 0, &mut scratch, &mut got).is_err());
        let census = CostParams {
            census_radius: 1,
            ..p
        };
        assert!(cost_rows_ray_major(&[], &dims, &census, 0, &mut scratch, &mut got).is_err());
    }
}
