//! Per-ray confidence scaling of the windowed cost volume, between the
//! cost window and SGM.
//!
//! For each ray, with `m` its lowest cost over the hypotheses (at `a`, the
//! lowest index among equal minima) and `c₂` its lowest cost more than
//! [`ConfidenceParams::exclusion`] hypotheses away from `a`, every cost of
//! the ray is multiplied by
//!
//! ```text
//! f = clamp((poor − m) / (poor − good), floor, 1)
//!     · (1 + peak_boost · max(0, 1 − m / c₂))      (second factor only when c₂ is finite and > 0)
//! ```
//!
//! The first factor weakens rays whose best match is poor, so that SGM's
//! smoothness fills them from their neighbours; the second strengthens rays
//! with one distinct minimum against SGM's penalties. Scaling a ray by a
//! positive factor keeps its arg-min (the edge guide is unchanged).
//!
//! Two layouts: [`scale_rays`] over a ray-major slice (whole rays of `N`
//! contiguous costs, as the CPU's fused path holds them; minima taken in
//! vector lanes, the same values), and
//! [`factors_row`] over a hypothesis-major volume (the factors of one grid
//! row; the caller multiplies).

use super::volume::{check_len, SweepError, VolumeDims};

/// Parameters of the confidence scaling. Costs are in the cost volume's
/// units (the window mean of the truncated pair differences, normalised
/// grey units, `CostParams`).
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct ConfidenceParams {
    /// `false`: the cost volume goes to SGM unscaled.
    pub enabled: bool,
    /// A ray whose lowest cost is at or below this keeps factor 1 from the
    /// first term (cost units; `< poor`).
    pub good: f32,
    /// A ray whose lowest cost is at or above this gets factor `floor` from
    /// the first term; linear in between (cost units).
    pub poor: f32,
    /// The smallest factor of the first term, `(0, 1]`.
    pub floor: f32,
    /// Weight of the distinct-minimum boost `max(0, 1 − m/c₂)` (`≥ 0`;
    /// 0 = no boost).
    pub peak_boost: f32,
    /// Radius in hypotheses around the arg-min excluded from the second
    /// minimum `c₂` (its neighbours belong to the same minimum).
    pub exclusion: usize,
}

impl Default for ConfidenceParams {
    /// On, with `good` 0.2, `poor` 0.35, `floor` 0.1, `peak_boost` 2 and
    /// `exclusion` 3 hypotheses.
    ///
    /// Why: on the simulator's `things` scene the error splits between
    /// background rays beside near objects taken as near ("fattened": one of
    /// their two cameras sees the object in front, so their best match is
    /// poor, and SGM's prior from the object side wins) and small near
    /// objects taken as background ("lost": a distinct raw minimum at the
    /// true index that P2 carries the background over). Weakening poor
    /// rays and boosting distinct minima addresses both. Measured on the
    /// CPU reference (`omnislam sim --frames 3`, mean E %, urban also the
    /// share of rays with E > 3 %), without → with:
    ///
    /// | data | urban | indoor | things |
    /// |---|---|---|---|
    /// | seed 1 | 0.416 / 2.90 → 0.384 / 2.74 | 1.771 → 1.808 | 2.387 → 2.145 |
    /// | seed 2 | 0.324 / 1.05 → 0.293 / 0.99 | 1.603 → 1.637 | 2.178 → 1.714 |
    fn default() -> Self {
        Self {
            enabled: true,
            good: 0.2,
            poor: 0.35,
            floor: 0.1,
            peak_boost: 2.0,
            exclusion: 3,
        }
    }
}

impl ConfidenceParams {
    /// The same parameters, switched off.
    pub const fn disabled(self) -> Self {
        Self {
            enabled: false,
            ..self
        }
    }

    /// `Err` unless `0 ≤ good < poor` (finite), `0 < floor ≤ 1` and
    /// `peak_boost` is finite and `≥ 0` (checked also when disabled).
    pub fn check(&self) -> Result<(), SweepError> {
        if !(self.good >= 0.0 && self.good.is_finite()) {
            return Err(SweepError::BadParameter {
                what: "confidence.good",
            });
        }
        if !(self.poor > self.good && self.poor.is_finite()) {
            return Err(SweepError::BadParameter {
                what: "confidence.poor",
            });
        }
        if !(self.floor > 0.0 && self.floor <= 1.0) {
            return Err(SweepError::BadParameter {
                what: "confidence.floor",
            });
        }
        if !(self.peak_boost >= 0.0 && self.peak_boost.is_finite()) {
            return Err(SweepError::BadParameter {
                what: "confidence.peak_boost",
            });
        }
        Ok(())
    }

    /// The factor of one ray whose `n` costs are `cost(0)`, …, `cost(n−1)`
    /// (the arithmetic the Vulkan kernel repeats, in the same order).
    #[inline]
    pub fn factor(&self, n: usize, cost: impl Fn(usize) -> f32) -> f32 {
        let (mut m, mut arg) = (f32::INFINITY, 0usize);
        for d in 0..n {
            let v = cost(d);
            if v < m {
                m = v;
                arg = d;
            }
        }
        let mut c2 = f32::INFINITY;
        for d in 0..n {
            if d.abs_diff(arg) > self.exclusion {
                c2 = c2.min(cost(d));
            }
        }
        self.combine(m, c2)
    }

    /// The factor of a ray of contiguous costs: [`Self::factor`]'s value
    /// (minima are exact in any order), its minima taken 8 lanes at a time.
    #[inline]
    pub fn factor_of_ray(&self, ray: &[f32]) -> f32 {
        let m = min_of(ray);
        // The first arg-min, as `factor`'s scan finds it (0 when no entry
        // is below +inf).
        let arg = if m < f32::INFINITY {
            first_equal(ray, m)
        } else {
            0
        };
        let lo = arg.saturating_sub(self.exclusion);
        let hi = arg.saturating_add(self.exclusion).saturating_add(1);
        let mut c2 = min_of(&ray[..lo.min(ray.len())]);
        if hi < ray.len() {
            c2 = c2.min(min_of(&ray[hi..]));
        }
        self.combine(m, c2)
    }

    /// The factor from a ray's minimum `m` and second minimum `c2`.
    #[inline]
    fn combine(&self, m: f32, c2: f32) -> f32 {
        let mut f = ((self.poor - m) / (self.poor - self.good)).clamp(self.floor, 1.0);
        if c2.is_finite() && c2 > 0.0 {
            f *= 1.0 + self.peak_boost * (1.0 - m / c2).max(0.0);
        }
        f
    }
}

/// The index of the first entry of `v` equal to `m` (0 when none): a
/// vector compare per 8 entries, then a scan of the 8 that hold it.
#[inline]
fn first_equal(v: &[f32], m: f32) -> usize {
    let mut base = 0;
    for c in v.chunks_exact(8) {
        if c.iter().fold(false, |hit, &x| hit | (x == m)) {
            break;
        }
        base += 8;
    }
    v[base..]
        .iter()
        .position(|&x| x == m)
        .map_or(0, |i| base + i)
}

/// The lowest entry of `v` (NaN entries skipped; +inf when empty), in 8
/// independent lanes so that it vectorises.
#[inline]
fn min_of(v: &[f32]) -> f32 {
    let mut acc = [f32::INFINITY; 8];
    let mut chunks = v.chunks_exact(8);
    for c in &mut chunks {
        for (a, &x) in acc.iter_mut().zip(c) {
            *a = if x < *a { x } else { *a };
        }
    }
    let mut m = f32::INFINITY;
    for &x in acc.iter().chain(chunks.remainder()) {
        if x < m {
            m = x;
        }
    }
    m
}

/// Scales every ray of `costs` (ray-major: whole rays of `n` contiguous
/// costs) by its factor ([`ConfidenceParams::factor`]); nothing when
/// disabled.
pub fn scale_rays(
    costs: &mut [f32],
    n: usize,
    params: &ConfidenceParams,
) -> Result<(), SweepError> {
    params.check()?;
    if n == 0 || costs.len() % n != 0 {
        return Err(SweepError::BufferSize {
            what: "ray-major cost",
            needed: costs.len().next_multiple_of(n.max(1)),
            got: costs.len(),
        });
    }
    if !params.enabled {
        return Ok(());
    }
    for ray in costs.chunks_exact_mut(n) {
        let f = params.factor_of_ray(ray);
        ray.iter_mut().for_each(|v| *v *= f);
    }
    Ok(())
}

/// The factors of grid row `y` (`out`: `W` entries) of the hypothesis-major
/// cost volume `cost` (`N × H × W`); all 1 when disabled. Multiplying entry
/// `(n, y, x)` by `out[x]` gives what [`scale_rays`] gives in the ray-major
/// layout.
pub fn factors_row(
    cost: &[f32],
    dims: &VolumeDims,
    params: &ConfidenceParams,
    y: usize,
    out: &mut [f32],
) -> Result<(), SweepError> {
    params.check()?;
    check_len("cost", cost.len(), dims.len())?;
    check_len("factors", out.len(), dims.width)?;
    if y >= dims.height {
        return Err(SweepError::Range { what: "row" });
    }
    let hw = dims.slice_len();
    for (x, o) in out.iter_mut().enumerate() {
        let p = y * dims.width + x;
        *o = if params.enabled {
            params.factor(dims.count, |d| cost[d * hw + p])
        } else {
            1.0
        };
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    const N: usize = 16;

    fn scaled(ray: [f32; N], p: &ConfidenceParams) -> [f32; N] {
        let mut r = ray;
        scale_rays(&mut r, N, p).unwrap();
        r
    }

    /// The factor that scaled `ray` into `out` (all entries the same).
    fn factor_of(ray: &[f32; N], out: &[f32; N]) -> f32 {
        let f = out[0] / ray[0];
        for (a, b) in ray.iter().zip(out) {
            assert!((b - a * f).abs() <= 1e-6 * b.abs().max(1.0), "{a} -> {b}");
        }
        f
    }

    #[test]
    fn a_poor_minimum_is_scaled_by_the_floor() {
        let p = ConfidenceParams::default();
        let mut ray = [0.5; N];
        ray[7] = 0.4; // best match worse than `poor`; c₂ = 0.5: boost 1 + 2·0.2
        let out = scaled(ray, &p);
        let f = factor_of(&ray, &out);
        assert!(
            (f - 0.1 * (1.0 + 2.0 * (1.0 - 0.4 / 0.5))).abs() < 1e-6,
            "{f}"
        );
        // Without the boost the factor is the floor itself.
        let no_boost = ConfidenceParams {
            peak_boost: 0.0,
            ..p
        };
        let out = scaled(ray, &no_boost);
        assert!((factor_of(&ray, &out) - 0.1).abs() < 1e-7);
        // Half-way between good and poor: 0.5.
        let mid = [0.275; N];
        let out = scaled(mid, &no_boost);
        assert!((factor_of(&mid, &out) - 0.5).abs() < 1e-5);
    }

    #[test]
    fn a_distinct_minimum_is_boosted() {
        let p = ConfidenceParams::default();
        let mut ray = [0.6; N];
        ray[9] = 0.1;
        ray[8] = 0.15; // within the exclusion radius: not the second minimum
        ray[12] = 0.15;
        let out = scaled(ray, &p);
        let f = factor_of(&ray, &out);
        // m = 0.1 below `good`, c₂ = 0.6 (entries 6…12 excluded).
        assert!((f - (1.0 + 2.0 * (1.0 - 0.1 / 0.6))).abs() < 1e-6, "{f}");
        // A second minimum just outside the radius counts.
        ray[13] = 0.2;
        let f = factor_of(&ray, &scaled(ray, &p));
        assert!((f - (1.0 + 2.0 * (1.0 - 0.1 / 0.2))).abs() < 1e-6, "{f}");
    }

    #[test]
    fn a_flat_good_curve_is_untouched() {
        let p = ConfidenceParams::default();
        let ray = [0.15; N];
        assert_eq!(scaled(ray, &p), ray);
        // Disabled: any curve untouched.
        let mut r = ray;
        r[2] = 0.9;
        assert_eq!(scaled(r, &p.disabled()), r);
    }

    #[test]
    fn padding_and_ties() {
        let p = ConfidenceParams::default();
        // +inf entries stay +inf; the lowest index wins ties.
        let mut ray = [f32::INFINITY; N];
        ray[0] = 0.1;
        ray[5] = 0.1;
        let out = scaled(ray, &p);
        assert!(out[1].is_infinite() && out[1] > 0.0);
        // arg = 0, so entry 5 is outside the radius: c₂ = m, no boost.
        assert_eq!(out[0], 0.1);
    }

    #[test]
    fn hypothesis_major_factors_match_ray_major() {
        let p = ConfidenceParams::default();
        let dims = VolumeDims::new(5, 3, N);
        let hw = dims.slice_len();
        let val = |d: usize, q: usize| 0.05 + ((d * 7 + q * 13) % 23) as f32 * 0.02;
        let hyp: [f32; 5 * 3 * N] = core::array::from_fn(|i| val(i / hw, i % hw));
        let mut ray: [f32; 5 * 3 * N] = core::array::from_fn(|i| val(i % N, i / N));
        scale_rays(&mut ray, N, &p).unwrap();
        let mut f = [0f32; 5];
        for y in 0..dims.height {
            factors_row(&hyp, &dims, &p, y, &mut f).unwrap();
            for (x, &fx) in f.iter().enumerate() {
                for d in 0..N {
                    let got = hyp[dims.index(d, y, x)] * fx;
                    assert_eq!(got, ray[dims.ray_index(d, y, x)]);
                }
            }
        }
    }

    #[test]
    fn the_lane_minima_give_the_scan_factor() {
        let base = ConfidenceParams::default();
        let mut seed = 12345u32;
        let mut next = move || {
            seed = seed.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
            (seed >> 8) as f32 / (1u32 << 24) as f32
        };
        for n in [1usize, 2, 7, 8, 9, 23, 64, 192] {
            for exclusion in [0usize, 1, 3, 300] {
                let p = ConfidenceParams { exclusion, ..base };
                for trial in 0..40 {
                    let mut ray = [0f32; 192];
                    for v in ray[..n].iter_mut() {
                        // Coarse values: ties; some +inf (padding), some 0.
                        *v = match trial % 4 {
                            0 => (next() * 8.0).floor() * 0.1,
                            1 => next() * 0.6,
                            2 if next() < 0.3 => f32::INFINITY,
                            _ => next() * 0.3,
                        };
                    }
                    let r = &ray[..n];
                    let want = p.factor(n, |d| r[d]);
                    assert_eq!(p.factor_of_ray(r).to_bits(), want.to_bits(), "{r:?}");
                }
                let inf = [f32::INFINITY; 192];
                let r = &inf[..n];
                assert_eq!(p.factor_of_ray(r), p.factor(n, |d| r[d]));
            }
        }
    }

    #[test]
    fn invalid_parameters_are_rejected() {
        let d = ConfidenceParams::default();
        let bad = [
            ConfidenceParams { good: -0.1, ..d },
            ConfidenceParams { poor: 0.2, ..d },
            ConfidenceParams {
                poor: f32::INFINITY,
                ..d
            },
            ConfidenceParams { floor: 0.0, ..d },
            ConfidenceParams { floor: 1.5, ..d },
            ConfidenceParams {
                floor: f32::NAN,
                ..d
            },
            ConfidenceParams {
                peak_boost: -1.0,
                ..d
            },
            ConfidenceParams {
                peak_boost: f32::NAN,
                ..d
            },
        ];
        for p in bad {
            assert!(p.check().is_err(), "{p:?}");
            assert!(p.disabled().check().is_err(), "{p:?}");
            let mut r = [0.3; N];
            assert!(scale_rays(&mut r, N, &p).is_err());
        }
        assert!(d.check().is_ok());
        let mut r = [0.3; N];
        assert!(scale_rays(&mut r, N - 1, &d).is_err());
    }
}
