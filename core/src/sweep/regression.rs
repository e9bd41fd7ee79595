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
    /// Defaults tuned on the simulator (`docs/depth.md`).
    fn default() -> Self {
        Self {
            temperature: 0.5,
            window: 0,
        }
    }
}

/// `e^{−a}` for `a ≥ 0`, the softmax weight of both regressions: Cephes'
/// `expf` polynomial (within 2 ulp of `expf(−a)` over `0 ≤ a ≤ 87`), `0`
/// for `a > 87` (weights below `1.7·10⁻³⁸` next to the arg-min's `1`).
/// Branch-free, so loops over it vectorise (`libm::expf` does not).
#[inline(always)]
pub fn exp_neg(a: f32) -> f32 {
    const LOG2E: f32 = core::f32::consts::LOG2_E;
    const ROUND: f32 = 12_582_912.0; // 1.5·2²³: adding it rounds to an integer
    let x = -a.min(87.0);
    // x = n·ln 2 + r, |r| ≤ ln 2 / 2.
    let n = (x * LOG2E + ROUND) - ROUND;
    let r = x - n * 0.693_359_4 - n * -2.121_944_4e-4;
    let mut p = 1.987_569_1e-4;
    p = p * r + 1.398_199_9e-3;
    p = p * r + 8.333_452e-3;
    p = p * r + 4.166_579_6e-2;
    p = p * r + 0.166_666_65;
    p = p * r + 0.5;
    let e = p * (r * r) + r + 1.0;
    let scale = f32::from_bits((((n as i32) + 127) as u32) << 23);
    if a > 87.0 {
        0.0
    } else {
        e * scale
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
    if row0.checked_add(rows).is_none_or(|end| end > dims.height) {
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
                let e = exp_neg(a);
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

/// Regresses rays of **ray-major** aggregated cost (`N` contiguous floats
/// per ray, see [`super::VolumeDims::ray_index`]): the aggregated cost of
/// ray `i` at hypothesis `d` is the sum `parts[0][i·N + d] + parts[1][…] + …`
/// (left to right), e.g. the two halves of
/// [`super::sgm::aggregate_half_ray_major`]. `index` and `confidence`
/// receive one value per ray (`index.len()` rays; each part holds
/// `index.len()·count` floats); `scratch` holds at least `count` floats.
/// The arithmetic, and its order, is that of [`regress_rows`] on the
/// hypothesis-major volume, so both give the same bits. A NaN is an error.
pub fn regress_rays(
    parts: &[&[f32]],
    count: usize,
    params: &RegressionParams,
    scratch: &mut [f32],
    index: &mut [f32],
    confidence: &mut [f32],
) -> Result<(), SweepError> {
    if count < 2 || parts.is_empty() {
        return Err(SweepError::BadDims);
    }
    if !(params.temperature > 0.0 && params.temperature.is_finite()) {
        return Err(SweepError::BadParameter {
            what: "temperature",
        });
    }
    let rays = index.len();
    check_len("confidence rays", confidence.len(), rays)?;
    for p in parts {
        check_len("aggregated rays", p.len(), rays * count)?;
    }
    if scratch.len() < 2 * count {
        return Err(SweepError::BufferSize {
            what: "regression scratch",
            needed: 2 * count,
            got: scratch.len(),
        });
    }
    let inv_t = 1.0 / params.temperature;
    let ln_n = libm::logf(count as f32);
    let win = params.window as f32;
    let (s, ex) = scratch[..2 * count].split_at_mut(count);
    for (i, (oi, oc)) in index.iter_mut().zip(confidence.iter_mut()).enumerate() {
        s.copy_from_slice(&parts[0][i * count..(i + 1) * count]);
        for p in &parts[1..] {
            s.iter_mut()
                .zip(&p[i * count..(i + 1) * count])
                .for_each(|(a, &b)| *a += b);
        }
        let (mut m, mut arg, mut bad) = (f32::INFINITY, 0f32, false);
        for (d, &v) in s.iter().enumerate() {
            bad |= v.is_nan();
            if v < m {
                m = v;
                arg = d as f32;
            }
        }
        if bad || !m.is_finite() {
            return Err(SweepError::NonFinite {
                what: "aggregated cost",
            });
        }
        // The weights first (vectorised), then the sums in hypothesis order.
        ex.iter_mut()
            .zip(s.iter())
            .for_each(|(e, &v)| *e = exp_neg((v - m) * inv_t));
        let (mut z, mut esum, mut wsum, mut zwin) = (0f32, 0f32, 0f32, 0f32);
        for (d, (&v, &e)) in s.iter().zip(ex.iter()).enumerate() {
            let df = d as f32;
            let a = (v - m) * inv_t;
            z += e;
            esum += a * e;
            if params.window == 0 || (df - arg).abs() <= win {
                wsum += df * e;
                zwin += e;
            }
        }
        let zi = 1.0 / z;
        *oi = wsum / zwin;
        let entropy = libm::logf(z) + esum * zi;
        *oc = (1.0 - entropy / ln_n).clamp(0.0, 1.0);
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A start row so large that `row0 + rows` wraps is a range error, not
    /// a slice past the volume.
    #[test]
    fn rows_past_the_volume_are_an_error_even_when_the_sum_wraps() {
        let dims = VolumeDims::new(4, 2, 2);
        let agg = [0.0f32; 16];
        let mut scratch = [0.0f32; REGRESSION_SCRATCH_PER_COLUMN * 4];
        let (mut index, mut conf) = ([0.0f32; 4], [0.0f32; 4]);
        let p = RegressionParams::default();
        for row0 in [2, usize::MAX] {
            let e = regress_rows(&agg, &dims, &p, row0, &mut scratch, &mut index, &mut conf);
            assert_eq!(
                e,
                Err(SweepError::Range {
                    what: "regression rows"
                })
            );
        }
        assert!(regress_rows(&agg, &dims, &p, 1, &mut scratch, &mut index, &mut conf).is_ok());
        // Shapes whose lengths would overflow are refused by the check.
        assert_eq!(
            VolumeDims::new(usize::MAX / 4, 2, 2).check(),
            Err(SweepError::BadDims)
        );
    }

    #[test]
    fn exp_neg_is_expf_within_two_ulp() {
        let mut a = 0f32;
        while a < 87.0 {
            let (got, want) = (exp_neg(a), libm::expf(-a));
            let ulp = (got.to_bits() as i64 - want.to_bits() as i64).abs();
            assert!(ulp <= 2, "a = {a}: {got} vs {want} ({ulp} ulp)");
            a += 0.0137;
        }
        assert_eq!(exp_neg(0.0), 1.0);
        assert_eq!(exp_neg(87.5), 0.0);
        assert_eq!(exp_neg(f32::INFINITY), 0.0);
    }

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

    #[test]
    fn ray_major_regression_equals_regress_rows() {
        const W: usize = 7;
        const H: usize = 3;
        const N: usize = 11;
        let dims = VolumeDims::new(W, H, N);
        let (mut a, mut b) = ([0f32; W * H * N], [0f32; W * H * N]);
        for i in 0..W * H * N {
            a[i] = ((i * 7919) % 37) as f32 / 3.0;
            b[i] = ((i * 104_729) % 29) as f32 / 5.0;
        }
        // Hypothesis-major sum of the ray-major parts, in the same order.
        let mut agg = [0f32; W * H * N];
        for n in 0..N {
            for y in 0..H {
                for x in 0..W {
                    let r = dims.ray_index(n, y, x);
                    agg[dims.index(n, y, x)] = a[r] + b[r];
                }
            }
        }
        for window in [0, 2] {
            let p = RegressionParams {
                temperature: 0.7,
                window,
            };
            let mut scratch = [0f32; REGRESSION_SCRATCH_PER_COLUMN * W];
            let (mut wi, mut wc) = ([0f32; W * H], [0f32; W * H]);
            regress_rows(&agg, &dims, &p, 0, &mut scratch, &mut wi, &mut wc).unwrap();
            let mut s2 = [0f32; 2 * N];
            let (mut gi, mut gc) = ([0f32; W * H], [0f32; W * H]);
            regress_rays(&[&a, &b], N, &p, &mut s2, &mut gi, &mut gc).unwrap();
            for i in 0..W * H {
                assert_eq!(gi[i].to_bits(), wi[i].to_bits(), "index {i}");
                assert_eq!(gc[i].to_bits(), wc[i].to_bits(), "confidence {i}");
            }
            assert!(regress_rays(&[&a, &b], N, &p, &mut s2[..N], &mut gi, &mut gc).is_err());
        }
        a[5] = f32::NAN;
        let mut s2 = [0f32; 2 * N];
        let (mut gi, mut gc) = ([0f32; W * H], [0f32; W * H]);
        let p = RegressionParams::default();
        assert!(regress_rays(&[&a], N, &p, &mut s2, &mut gi, &mut gc).is_err());
    }
}
