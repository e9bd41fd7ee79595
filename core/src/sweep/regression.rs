//! Regression of the inverse-depth index and its confidence from the
//! aggregated cost (the paper's disparity regression).
//!
//! For each ray, `pᵢ = softmax(−(Sᵢ − min S)/T)` over the `N` hypotheses;
//! the index is the expectation `Σ i·pᵢ` (a fractional inverse-depth index)
//! and the confidence is `1 − H(p)/ln N` with the entropy
//! `H(p) = −Σ pᵢ ln pᵢ`: 1 for a single peak, 0 for a flat cost.
//!
//! With [`RegressionParams::window`] `w > 0` the expectation is taken over
//! the hypotheses `d* − w ..= d* + w` around the arg-min `d*` only (the
//! lowest index among equal minima, the window clipped to `0..N`), which
//! removes the pull of a flat cost towards the middle index; the confidence
//! stays the entropy over all `N`.

use super::volume::{check_len, SweepError, VolumeDims};

/// Parameters of the regression.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RegressionParams {
    /// Softmax temperature `T`, in aggregated-cost units.
    pub temperature: f32,
    /// Half-width `w` of the window around the arg-min over which the
    /// expectation is taken (hypotheses); `0` = all hypotheses.
    pub window: usize,
}

impl Default for RegressionParams {
    /// Defaults tuned on the simulator (depth note in `omnislam_sim::depth`).
    fn default() -> Self {
        Self {
            temperature: 0.5,
            window: 0,
        }
    }
}

/// Floats of scratch that [`regress_rows`] needs per grid column.
pub const REGRESSION_SCRATCH_PER_COLUMN: usize = 6;

/// Regresses the rows `row0 .. row0 + index.len()/W` of the aggregated
/// volume `agg` (`N × H × W`): `index` and `confidence` receive those rows
/// (`W` floats each, row-major). `scratch` holds at least
/// `REGRESSION_SCRATCH_PER_COLUMN · W` floats. A NaN in `agg` is an error.
pub fn regress_rows(
    agg: &[f32],
    dims: &VolumeDims,
    params: &RegressionParams,
    row0: usize,
    scratch: &mut [f32],
    index: &mut [f32],
    confidence: &mut [f32],
) -> Result<(), SweepError> {
    dims.check()?;
    check_len("aggregated volume", agg.len(), dims.len())?;
    if !(params.temperature > 0.0 && params.temperature.is_finite()) {
        return Err(SweepError::BadParameter {
            what: "temperature",
        });
    }
    let w = dims.width;
    let rows = index.len() / w;
    check_len("index rows", index.len(), rows * w)?;
    check_len("confidence rows", confidence.len(), rows * w)?;
    if row0 + rows > dims.height {
        return Err(SweepError::Range {
            what: "regression rows",
        });
    }
    if scratch.len() < REGRESSION_SCRATCH_PER_COLUMN * w {
        return Err(SweepError::BufferSize {
            what: "regression scratch",
            needed: REGRESSION_SCRATCH_PER_COLUMN * w,
            got: scratch.len(),
        });
    }
    let inv_t = 1.0 / params.temperature;
    let ln_n = libm::logf(dims.count as f32);
    let hw = dims.slice_len();
    let (mins, rest) = scratch.split_at_mut(w);
    let (z, rest) = rest.split_at_mut(w);
    let (wsum, rest) = rest.split_at_mut(w);
    let (esum, rest) = rest.split_at_mut(w);
    let (argmin, rest) = rest.split_at_mut(w);
    let zwin = &mut rest[..w];
    for r in 0..rows {
        let y = row0 + r;
        mins.iter_mut().for_each(|m| *m = f32::INFINITY);
        argmin.iter_mut().for_each(|a| *a = 0.0);
        let mut bad = false;
        for d in 0..dims.count {
            let s = &agg[d * hw + y * w..d * hw + (y + 1) * w];
            let df = d as f32;
            for ((m, a), &v) in mins.iter_mut().zip(argmin.iter_mut()).zip(s) {
                bad |= v.is_nan();
                if v < *m {
                    *m = v;
                    *a = df;
                }
            }
        }
        if bad || mins.iter().any(|m| !m.is_finite()) {
            return Err(SweepError::NonFinite {
                what: "aggregated cost",
            });
        }
        z.iter_mut().for_each(|v| *v = 0.0);
        wsum.iter_mut().for_each(|v| *v = 0.0);
        esum.iter_mut().for_each(|v| *v = 0.0);
        zwin.iter_mut().for_each(|v| *v = 0.0);
        // `z` and `esum` are over all hypotheses (entropy); `zwin` and
        // `wsum` over the window (the expectation).
        let win = params.window as f32;
        for d in 0..dims.count {
            let s = &agg[d * hw + y * w..d * hw + (y + 1) * w];
            let df = d as f32;
            for x in 0..w {
                let a = (s[x] - mins[x]) * inv_t;
                let e = libm::expf(-a);
                z[x] += e;
                esum[x] += a * e;
                if params.window == 0 || (df - argmin[x]).abs() <= win {
                    wsum[x] += df * e;
                    zwin[x] += e;
                }
            }
        }
        let orow = &mut index[r * w..(r + 1) * w];
        let crow = &mut confidence[r * w..(r + 1) * w];
        for x in 0..w {
            let zi = 1.0 / z[x];
            orow[x] = wsum[x] / zwin[x];
            let entropy = libm::logf(z[x]) + esum[x] * zi;
            crow[x] = (1.0 - entropy / ln_n).clamp(0.0, 1.0);
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn peak_flat_and_subindex() {
        // W = 3 columns, H = 2 rows, N = 5.
        let dims = VolumeDims::new(3, 2, 5);
        let mut agg = [0f32; 30];
        for d in 0..5 {
            // column 0: sharp minimum at 1; column 1: flat; column 2: tie 2/3.
            agg[dims.index(d, 0, 0)] = if d == 1 { 0.0 } else { 100.0 };
            agg[dims.index(d, 0, 1)] = 3.0;
            agg[dims.index(d, 0, 2)] = if d == 2 || d == 3 { 0.0 } else { 100.0 };
        }
        let mut p = RegressionParams {
            temperature: 1.0,
            window: 0,
        };
        let mut scratch = [0f32; 18];
        let (mut idx, mut conf) = ([0f32; 6], [0f32; 6]);
        regress_rows(&agg, &dims, &p, 0, &mut scratch, &mut idx, &mut conf).unwrap();
        assert!((idx[0] - 1.0).abs() < 1e-5 && conf[0] > 0.99);
        assert!((idx[1] - 2.0).abs() < 1e-5 && conf[1] < 1e-5);
        assert!((idx[2] - 2.5).abs() < 1e-5);
        assert!((conf[2] - (1.0 - 2f32.ln() / 5f32.ln())).abs() < 1e-5);
        // A window of ±1 around the arg-min: the flat column regresses to its
        // first index's neighbourhood (0..=1), not the middle.
        p.window = 1;
        regress_rows(&agg, &dims, &p, 0, &mut scratch, &mut idx, &mut conf).unwrap();
        assert!((idx[0] - 1.0).abs() < 1e-5);
        assert!((idx[1] - 0.5).abs() < 1e-5 && conf[1] < 1e-5);
        assert!((idx[2] - 2.5).abs() < 1e-5);
        p.window = 0;
        agg[7] = f32::NAN;
        assert!(regress_rows(&agg, &dims, &p, 0, &mut scratch, &mut idx, &mut conf).is_err());
        assert!(regress_rows(&agg, &dims, &p, 1, &mut scratch, &mut idx, &mut conf).is_err());
    }
}
