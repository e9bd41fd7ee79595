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
//! census or ZNCC (which were not measured); the figures are in the depth
//! note (`omnislam_sim::depth`, module documentation).

use super::volume::{check_len, SweepError};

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
    /// Defaults measured on the simulator (depth note in `omnislam_sim::depth`).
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
        for (x, o) in orow.iter_mut().enumerate() {
            let mut s = 0f32;
            for d in 0..=2 * radius {
                s += row[(x + width + d - radius) % width];
            }
            *o = s * inv;
        }
    }
    Ok(())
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
            for (x, ov) in orow.iter_mut().enumerate() {
                let mut acc = 0f32;
                for yy in y0..=y1 {
                    acc += s[yy * width + x];
                }
                *ov = acc * inv;
            }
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
}
